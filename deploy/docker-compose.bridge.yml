# The bridge variant, layered on docker-compose.yml:
#
#   docker-compose -f docker-compose.yml -f docker-compose.bridge.yml --profile sim up -d
#
# Every container gets its own network namespace on Docker's default bridge (docker0) and its
# own IPC namespace. DDS then runs UDP only: BINPICK_SHM=0 switches off Fast DDS's
# shared-memory transport (transport.shared_memory of config/qos.yaml; the environment
# override is the UDP-only profile, the QoS policies stay the shipped ones). Cyclone DDS of
# Debian 12 has no shared-memory transport: it is UDP either way. Discovery is multicast on
# the bridge (container addresses change with every start, so unicast peer lists do not fit
# here). Frames cross the bridge's veth pairs: a few times slower than shared memory
# (DESIGN §5), and the host's net.core.rmem_max >= 4 MiB matters as much as with host
# networking.
#
# binpick-sim listens on 127.0.0.1 only and so joins the gateway's network namespace
# (network_mode: service:robot-gateway, from docker-compose.yml). When the gateway's
# container is recreated, recreate the sim too (`docker-compose up -d sim`): it keeps the
# old namespace otherwise.

x-bridge: &bridge
  network_mode: bridge
  ipc: private
  environment:
    BINPICK_SHM: "0"
    BINPICK_PEERS: ""
    BINPICK_INTERFACES: ""

services:
  robot-gateway: *bridge
  camera: *bridge
  detector: *bridge
  pose-estimator: *bridge
  grasp-planner: *bridge
  sequencer: *bridge
  sim:
    ipc: private
    environment:
      BINPICK_SHM: "0"
