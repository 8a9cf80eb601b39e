# Offboard defaults (reference: docs/configuration.md). Every key is validated on load
# (offboard/config.py and the modules named below); an unknown key or an out-of-range value is an
# error naming this file, the key and the allowed range.
highlevel:
  path: {spacing: 0.1}               # offboard/paths.py
  window: {n: 5, advance_distance: 0.08}  # offboard/path_manager.py
  observation: {integral: true}      # offboard/observation.py
  # lateral_weight 8: y terms of eq. 7 weigh 8x (1 = the paper), so a 2 cm offset is worth
  # resolving for the critic (docs/training.md).
  reward: {k1: 1.0, decay: 0.7, lateral_weight: 8.0}  # offboard/reward.py
controllers:                         # offboard/controllers/<name>.py
  # PI tuned on the straight path (settles from a 0.2 m offset without overshoot), then used
  # unchanged on every path, as the paper does with its baseline.
  pi: {kp: 1.0, kh: 0.5, ki: 0.05, turn_max: 0.16}
loop:
  control_period_s: 0.1
  seconds_max: 600.0
offboard:
  supervisor:                        # offboard/supervisor.py
    corridor_m: 0.5                  # the one corridor: eval, training and the service
# The simulated runs (eval, training, demo) also read sim_mocap (offboard/simulated_config.py):
# rate_hz 100, noise_m, noise_rad, latency_s, dropout_prob 0 by default; and sim_start: stand_s 2
# (a lockstep run's robot stands this long, mocap streaming, before the first step, as the robot
# does while the planner starts and arms it).
