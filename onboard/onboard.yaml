# Onboard service configuration (the shipped default). Reference: docs/onboard.md.
# Every key is validated when loaded: unknown keys, wrong types and out-of-range values are errors.

robot: salamander          # robot description name (hal/description/<name>) or path to robot.yaml
robot_id: null             # zenoh keys live under salamander/<robot_id>/...; null: robot.yaml's
calibration: null          # bus drivers' joint offsets (docs/calibration.md); null: the file
                           # calibration/robots/<robot.yaml robot_id>.yaml when it exists

loop:
  rate_hz: 200.0           # control loop, absolute deadlines [10, 1000]
  state_rate_hz: 50.0      # State messages [1, rate_hz]
  heartbeat_rate_hz: 20.0  # onboard Heartbeat messages [1, rate_hz]
  link_timeout_s: 0.5      # offboard heartbeat older than this (once heard) -> SAFE_STOP, link lost
  stats_window: 1000       # loop periods in the p50/p99/max window

modes:
  cmd_timeout: 0.25        # watchdog: no valid command for this long -> SAFE_STOP [0.01, 5] s
  estop_torque_off: false  # e-stop holds the last targets with torque on (true: torque off)
  history: 64
  recovery:                # leaving SAFE_STOP per cause: auto (fresh commands walk) | arm (needs an arm)
    command_stale: auto
    link_lost: auto
    stop_command: auto
    command_not_finite: auto

stand:
  ramp_s: 2.0              # after enable: measured pose -> stand pose in at least this time, no
                           # gait command taken before; stretched to the joint rate limits [0, 60]

validator:
  max_age_s: 0.1           # commands older than this (sender stamp) are refused as stale
  max_future_s: 0.05       # allowed clock skew ahead
  lease_timeout_s: 0.5     # a second offboard may take over after the holder is silent this long
  max_sessions: 64
  max_seq_jump: 1000000    # a message more than this far ahead of its session's seq: seq_jump

clock:                     # peer clock estimates from the heartbeat exchange (docs/protocol.md, Clocks)
  window: 8                # exchanges kept per peer; the minimum-delay one is the estimate [1, 1024]
  max_jump_s: 0.05         # an estimate moving further than this is a reported clock jump
  max_rtt_s: 0.5           # slower exchanges are not used
  max_peers: 64

link:
  mode: peer
  listen: [tcp/127.0.0.1:7447]
  connect: []
  multicast_scouting: false

# sim_mocap:               # `salamander onboard --driver mujoco` only: the simulated trunk pose
#   enabled: true           # as a mocap stream (simulation/mocap_stream.py; docs/onboard.md
#   body: trunk             # lists its keys). Read by that component, not by the robot's service.
#   rate_hz: 100.0

telemetry:
  log_dir: null            # a directory: one MCAP file per run; null: no log
  queue_size: 4096         # records waiting for the writer thread; a full queue drops and counts
  flush_s: 0.2             # the file is flushed this often: a crash loses at most this much

driver:
  name: mujoco             # mujoco | can | dynamixel (the --driver flag overrides)
  kwargs: {}               # constructor arguments, e.g. {latency: 0.01} or {port: /dev/ttyUSB0}
