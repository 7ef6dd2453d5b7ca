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
  shared_memory: true         # Fast DDS shm transport between processes of one host
  shm_segment_mib: 32
  socket_buffer_mib: 4        # needs net.core.rmem_max >= this (deploy/cell deps raises it)
  max_message_bytes: 65500
  fragment_bytes: 16000       # Cyclone DDSI fragment size
  writer_high_watermark_mib: 8  # Cyclone writer history cache high watermark
  partition: ""               # of every writer and reader: cells on one domain keep apart
  writer_heartbeat_ms: 100    # Fast DDS reliable writers; a Cyclone volatile reader syncs
                              # on the first heartbeat and drops a frame in flight then
