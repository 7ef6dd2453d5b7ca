# QoS profiles (DESIGN §5). Profile names are the contract; values are tunable.
# Both DDS backends apply every policy below explicitly; nothing falls back to vendor
# defaults (which differ: Fast DDS writers default to transient_local, Cyclone to volatile).
#
# Per profile:
#   reliability: reliable | best_effort
#   history: keep_last | keep_all        depth: samples kept per instance (keep_last)
#   durability: volatile | transient_local
#   deadline_ms: expected period between samples (0: none)
#   liveliness_lease_ms: automatic liveliness lease (0: infinite)
#   ownership: shared | exclusive (exclusive = hot standby: the strongest live writer wins)
#   max_sample_bytes: largest sample expected, sizes vendor buffers
profiles:
  image:      # StereoFrame
    reliability: reliable
    history: keep_last
    depth: 2
    durability: volatile
    max_sample_bytes: 9300000   # 1920x1200 mono stereo pair + header
  command:    # CaptureRequest, RobotCommand
    reliability: reliable
    history: keep_last
    depth: 16
    durability: volatile
  result:     # Candidates, PoseEstimate, GraspPlan, RobotCommandResult
    reliability: reliable
    history: keep_last
    depth: 16
    durability: volatile
    # Hot standby (a second detector or pose-estimator, --instance <service>-2) runs shared:
    # both answer, the first reply of a request id is used, a death costs nothing. Exclusive
    # (liveliness_lease_ms: 1000, ownership_strength per writer) drops the standby's reply to
    # the request in flight, and Fast DDS 2.9 readers hand over only at the dead participant's
    # lease, 10-20 s (tests/bus/ownership_test.cpp).
    ownership: shared
  state:      # RobotState, ServiceStatus (keyed: one sample per instance)
    reliability: reliable
    history: keep_last
    depth: 1
    durability: transient_local
    deadline_ms: 0
  heartbeat:  # Heartbeat (keyed); death is seen one lease after a crash
    reliability: best_effort
    history: keep_last
    depth: 1
    durability: volatile
    liveliness_lease_ms: 1000
  event:      # CycleEvent, PickRecord
    reliability: reliable
    history: keep_last
    depth: 64
    durability: transient_local
  world:      # sim/World: the latest truth for a late-joining camera or evaluator
    reliability: reliable
    history: keep_last
    depth: 1
    durability: transient_local

# Transport tuning: large frames fast within and across vendors (DESIGN §5 measurements).
# Environment overrides: BINPICK_INTERFACES, BINPICK_PEERS (comma-separated), BINPICK_SHM.
transport:
  interfaces: []              # addresses to bind, e.g. [127.0.0.1]; empty: all
  peers: []                   # unicast discovery peers; empty: multicast discovery
  max_participants_per_host: 32
  # Fast DDS shm transport between processes of one host: off. Fast DDS 2.9 (Debian 12) lets
  # a restarted process reopen the shm port of the one it replaces after a SIGKILL while its
  # peers keep writing into the old segment: the new process never hears them (seen here: a
  # restarted robot gateway got no RobotCommand for 90 s; eProsima/Fast-DDS#2811, #5053).
  # Over loopback UDP with these buffers frames are as fast (bench transport, 2 cores:
  # 614,400 B median 0.67-0.79 ms without, 0.68 ms with; 4,608,000 B 6.3-6.8 vs 6.8-7.1 ms).
  shared_memory: false
  shm_segment_mib: 32
  socket_buffer_mib: 4        # needs net.core.rmem_max >= this (deploy/cell deps raises it)
  max_message_bytes: 65500
  fragment_bytes: 16000       # Cyclone DDSI fragment size
  writer_high_watermark_mib: 8  # Cyclone writer history cache high watermark
  partition: ""               # of every writer and reader: cells on one domain keep apart
  writer_heartbeat_ms: 100    # Fast DDS reliable writers; a Cyclone volatile reader syncs
                              # on the first heartbeat and drops a frame in flight then
