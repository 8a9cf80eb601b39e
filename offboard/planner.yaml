# Offboard planner defaults. Every key is validated on load (offboard/planner_config.py and the
# modules named below); an unknown key or an out-of-range value is an error naming this file.
highlevel:            # offboard/highlevel_config.py
  path: {spacing: 0.1}
  window: {n: 5, advance_distance: 0.08}
  observation: {integral: true}
  # lateral_weight 8: y terms of eq. 7 weigh 8x (1 = the paper), so a 2 cm offset is worth
  # resolving for the critic (docs/training.md).
  reward: {k1: 1.0, decay: 0.7, lateral_weight: 8.0}
  # PI tuned on the straight path (settles from a 0.2 m offset without overshoot), then used
  # unchanged on every path, as the paper does with its baseline.
  pi: {kp: 1.0, kh: 0.5, ki: 0.05, turn_max: 0.16}
loop:
  control_period_s: 0.1
  seconds_max: 600.0
  corridor_m: 0.5
sim_mocap:
  noise_m: 0.0
  noise_rad: 0.0
  latency_s: 0.0
  rate_hz: 100.0
  dropout_prob: 0.0
