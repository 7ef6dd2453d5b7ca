# The cell under docker compose: one container per executable, all of one image (docker/Dockerfile).
#
#   cd deploy
#   docker-compose build                         # binpick:fastdds (BINPICK_DDS=cyclonedds: the other)
#   docker-compose --profile sim up -d           # the simulated cell (binpick-sim as controller)
#   docker-compose up -d                         # a real cell: the robot controller of cell.yaml
#   docker-compose ps                            # health: binpick health <service> per container
#   docker-compose run --rm camera binpick cell start   # operator verbs, from any container
#
# Before the first run, the preparatory stage writes the cell data folder (calibration, parts):
# `binpick cell prepare --data DIR` (deploy/cell demo makes ../build/demo-cell-data).
#
# Variables (a .env file beside this one, or the environment):
#   BINPICK_DDS        fastdds (default) or cyclonedds: the image's flavour
#   BINPICK_BASE       base image of the build (default debian:bookworm)
#   BINPICK_CELL_DIR   the cell folder: cell.yaml and any other file of config/ that this cell
#                      overrides (qos.yaml, parts/*.yaml); default ../config, the reference cell
#   BINPICK_CELL_DATA  the cell data folder of `binpick cell prepare` (calibration/, parts/);
#                      default ../build/demo-cell-data
#   BINPICK_DOMAIN     DDS domain (default 0)
#   BINPICK_PARTITION  DDS partition of every writer and reader (default: the default one);
#                      cells sharing a domain each take their own (deploy/two-cells)
#   BINPICK_PEERS      unicast discovery peers, comma-separated (default: multicast discovery);
#                      see deploy/discovery.md for a cell over several hosts
#   BINPICK_CONTROLLER the gateway's TCP controller (default 127.0.0.1:30700: binpick-sim)
#   BINPICK_SIM_PORT   binpick-sim's port (default 30700; two simulated cells on one host need two)
#   BINPICK_SIM_PART, BINPICK_SIM_PARTS, BINPICK_SIM_SEED   the sim's pile (wheel_hub, 20, 1)
#   BINPICK_CAMERA_BACKEND  sim (default), files or v4l2 (then add devices: to camera)
#
# Networking (DESIGN §5). Default: host networking with `ipc: host`, as below.
#  - The host needs net.core.rmem_max >= 4 MiB (and wmem_max) for the shipped transport settings
#    (config/qos.yaml socket_buffer_mib: 4): it is not a namespaced sysctl, a container cannot
#    set it. `deploy/cell deps` raises it on the host; or
#    `sysctl -w net.core.rmem_max=8388608 net.core.wmem_max=8388608` (+ /etc/sysctl.d/ to keep).
#    Below it, the services shrink their buffers with a warning and large frames get slow.
#  - Fast DDS's shared-memory transport (off in config/qos.yaml; BINPICK_SHM=1 turns it on)
#    between containers needs one IPC namespace and one
#    /dev/shm: `ipc: host` gives both (a container's own /dev/shm is 64 MB by default; with
#    ipc: host shm_size does not apply). A SIGKILLed Fast DDS process leaves
#    /dev/shm/fastrtps_* behind; a restart loop fills /dev/shm. `fastdds shm clean` on the host
#    (package fastdds-tools) removes them; deploy/chaos does it after its run.
#  - Participants in different containers need distinct ids. GUIDs: Fast DDS 2.9 mixes a random
#    value into its GUID prefix and Cyclone's are random, so PID 1 in every container does not
#    collide. Ports: with host networking every container shares the host's port space, and
#    each participant takes the next free participant index; with unicast peers a peer is
#    probed up to transport.max_participants_per_host (32) indices, which must cover the
#    services, their health checks and the operator's verbs on that host.
#  - The bridge variant (docker-compose.bridge.yml, layered on this file): own network
#    namespaces, UDP only (BINPICK_SHM=0), multicast discovery on the bridge.
#  - binpick-sim serves the robot protocol on 127.0.0.1 only: it shares the gateway's network.

x-binpick: &binpick
  image: binpick:${BINPICK_DDS:-fastdds}
  build:
    context: ..
    dockerfile: docker/Dockerfile
    args:
      DDS: ${BINPICK_DDS:-fastdds}
      BASE: ${BINPICK_BASE:-debian:bookworm}
  restart: unless-stopped
  network_mode: host
  ipc: host
  init: true  # reaps and forwards SIGTERM: the services stop cleanly on `docker-compose stop`
  stop_grace_period: 10s
  environment:
    BINPICK_PEERS: ${BINPICK_PEERS:-}
    BINPICK_INTERFACES: ${BINPICK_INTERFACES:-}
    BINPICK_PARTITION: ${BINPICK_PARTITION:-}
  volumes:
    - ${BINPICK_CELL_DIR:-../config}:/etc/binpick:ro
    - ${BINPICK_CELL_DATA:-../build/demo-cell-data}/calibration:/var/lib/binpick/calibration:ro
    - ${BINPICK_CELL_DATA:-../build/demo-cell-data}/parts:/var/lib/binpick/parts:ro

# A service is healthy when `binpick health <service>` sees its Heartbeat and a READY
# ServiceStatus within 5 s (it exits 0, else 1); the check's own timeout is longer so that
# docker never kills it mid-way (a killed Fast DDS check would leave /dev/shm files).
x-health: &health
  interval: 15s
  timeout: 10s
  retries: 3
  start_period: 30s

services:
  robot-gateway:
    <<: *binpick
    command: [binpick-robot-gateway, --cell, /etc/binpick/cell.yaml, --data, /var/lib/binpick,
              --domain, "${BINPICK_DOMAIN:-0}", --controller, "${BINPICK_CONTROLLER:-127.0.0.1:30700}",
              --journal, /var/lib/binpick/gateway/robot-gateway.journal]
    volumes:
      - ${BINPICK_CELL_DIR:-../config}:/etc/binpick:ro
      - gateway-journal:/var/lib/binpick/gateway
    healthcheck:
      <<: *health
      test: [CMD, binpick, health, robot-gateway, --domain, "${BINPICK_DOMAIN:-0}", --timeout, "5"]

  camera:
    <<: *binpick
    command: [binpick-camera, --cell, /etc/binpick/cell.yaml, --data, /var/lib/binpick,
              --domain, "${BINPICK_DOMAIN:-0}", --backend, "${BINPICK_CAMERA_BACKEND:-sim}"]
    healthcheck:
      <<: *health
      test: [CMD, binpick, health, camera, --domain, "${BINPICK_DOMAIN:-0}", --timeout, "5"]

  detector:
    <<: *binpick
    command: [binpick-detector, --cell, /etc/binpick/cell.yaml, --data, /var/lib/binpick,
              --domain, "${BINPICK_DOMAIN:-0}"]
    healthcheck:
      <<: *health
      test: [CMD, binpick, health, detector, --domain, "${BINPICK_DOMAIN:-0}", --timeout, "5"]

  pose-estimator:
    <<: *binpick
    command: [binpick-pose-estimator, --cell, /etc/binpick/cell.yaml, --data, /var/lib/binpick,
              --domain, "${BINPICK_DOMAIN:-0}"]
    healthcheck:
      <<: *health
      test: [CMD, binpick, health, pose-estimator, --domain, "${BINPICK_DOMAIN:-0}", --timeout, "5"]

  grasp-planner:
    <<: *binpick
    command: [binpick-grasp-planner, --cell, /etc/binpick/cell.yaml, --data, /var/lib/binpick,
              --domain, "${BINPICK_DOMAIN:-0}"]
    healthcheck:
      <<: *health
      test: [CMD, binpick, health, grasp-planner, --domain, "${BINPICK_DOMAIN:-0}", --timeout, "5"]

  # The strategy; its pick journal (<data>/journal/) lives in a named volume, so that a
  # restarted or recreated sequencer continues the pick it was in (DESIGN §6).
  sequencer:
    <<: *binpick
    command: [binpick-sequencer, --cell, /etc/binpick/cell.yaml, --data, /var/lib/binpick,
              --domain, "${BINPICK_DOMAIN:-0}"]
    volumes:
      - ${BINPICK_CELL_DIR:-../config}:/etc/binpick:ro
      - ${BINPICK_CELL_DATA:-../build/demo-cell-data}/calibration:/var/lib/binpick/calibration:ro
      - ${BINPICK_CELL_DATA:-../build/demo-cell-data}/parts:/var/lib/binpick/parts:ro
      - sequencer-journal:/var/lib/binpick/journal
    # Started once the gateway is healthy, i.e. READY: connected to its controller (it is
    # DEGRADED while the controller is unreachable), so that the first run finds a robot.
    depends_on:
      robot-gateway: {condition: service_healthy}
    healthcheck:
      <<: *health
      test: [CMD, binpick, health, sequencer, --domain, "${BINPICK_DOMAIN:-0}", --timeout, "5"]

  # The robot controller's twin: only with `--profile sim`; a real cell runs without it.
  sim:
    <<: *binpick
    profiles: [sim]
    network_mode: service:robot-gateway
    command: [binpick-sim, --cell, /etc/binpick/cell.yaml, --domain, "${BINPICK_DOMAIN:-0}",
              --port, "${BINPICK_SIM_PORT:-30700}", --part, "${BINPICK_SIM_PART:-wheel_hub}",
              --parts, "${BINPICK_SIM_PARTS:-20}", --seed, "${BINPICK_SIM_SEED:-1}"]
    volumes:
      - ${BINPICK_CELL_DIR:-../config}:/etc/binpick:ro
    healthcheck:
      <<: *health
      test: [CMD, binpick, health, sim, --domain, "${BINPICK_DOMAIN:-0}", --timeout, "5"]

volumes:
  sequencer-journal:
  gateway-journal:
