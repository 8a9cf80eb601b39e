# Salamander-like quadruped: the robot's identity, joint table and gait defaults.
# Kinematics, masses and actuator models are in model.xml; this file is the single source of joint
# names, servo ids, limits and the locomotion defaults. Joint names are checked against model.xml
# when loaded. Order here is the order of every joint vector in the stack.
robot_id: salamander
model: model.xml
scene: scene.xml
trunk_body: trunk
trunk_site: trunk
keyframe: home

# Joints: servo id on the bus, limits (rad), max speed (rad/s) for the HAL rate clamp.
# XM430-W350 no-load speed is 4.8 rad/s at 12 V; 4.0 rad/s leaves margin under load.
joints:
  - {name: spine_1,  servo_id: 1,  lower: -0.60, upper: 0.60, max_speed: 7.5}
  - {name: spine_2,  servo_id: 2,  lower: -0.60, upper: 0.60, max_speed: 7.5}
  - {name: spine_3,  servo_id: 3,  lower: -0.60, upper: 0.60, max_speed: 7.5}
  - {name: LF_yaw,   servo_id: 10, lower: -0.90, upper: 0.90, max_speed: 7.5}
  - {name: LF_roll,  servo_id: 11, lower: -0.70, upper: 1.20, max_speed: 7.5}
  - {name: LF_twist, servo_id: 12, lower: -0.90, upper: 0.90, max_speed: 7.5}
  - {name: LF_knee,  servo_id: 13, lower: 0.00,  upper: 2.30, max_speed: 7.5}
  - {name: RF_yaw,   servo_id: 20, lower: -0.90, upper: 0.90, max_speed: 7.5}
  - {name: RF_roll,  servo_id: 21, lower: -0.70, upper: 1.20, max_speed: 7.5}
  - {name: RF_twist, servo_id: 22, lower: -0.90, upper: 0.90, max_speed: 7.5}
  - {name: RF_knee,  servo_id: 23, lower: 0.00,  upper: 2.30, max_speed: 7.5}
  - {name: LH_yaw,   servo_id: 30, lower: -0.90, upper: 0.90, max_speed: 7.5}
  - {name: LH_roll,  servo_id: 31, lower: -0.70, upper: 1.20, max_speed: 7.5}
  - {name: LH_twist, servo_id: 32, lower: -0.90, upper: 0.90, max_speed: 7.5}
  - {name: LH_knee,  servo_id: 33, lower: 0.00,  upper: 2.30, max_speed: 7.5}
  - {name: RH_yaw,   servo_id: 40, lower: -0.90, upper: 0.90, max_speed: 7.5}
  - {name: RH_roll,  servo_id: 41, lower: -0.70, upper: 1.20, max_speed: 7.5}
  - {name: RH_twist, servo_id: 42, lower: -0.90, upper: 0.90, max_speed: 7.5}
  - {name: RH_knee,  servo_id: 43, lower: 0.00,  upper: 2.30, max_speed: 7.5}

spine: [spine_1, spine_2, spine_3]

# Legs: the four joints from girdle outwards (yaw, roll, twist, knee), the foot site, the
# shoulder site whose frame the foot trajectory is expressed in, and the side.
legs:
  LF: {joints: [LF_yaw, LF_roll, LF_twist, LF_knee], foot_site: LF_foot, base_site: LF_shoulder, side: left}
  RF: {joints: [RF_yaw, RF_roll, RF_twist, RF_knee], foot_site: RF_foot, base_site: RF_shoulder, side: right}
  LH: {joints: [LH_yaw, LH_roll, LH_twist, LH_knee], foot_site: LH_foot, base_site: LH_shoulder, side: left}
  RH: {joints: [RH_yaw, RH_roll, RH_twist, RH_knee], foot_site: RH_foot, base_site: RH_shoulder, side: right}

# Locomotion defaults (onboard/locomotion/config.py documents every key and its range).
# Tuned on the MuJoCo model with `salamander walk` (see README.md beside this file).
locomotion:
  default_stride_m: 0.06
  gait:
    frequency_hz: 0.7
    duty_factor: 0.85
    lift_height_m: 0.025
    phase_offsets: {RF: 0.0, LH: 0.25, LF: 0.5, RH: 0.75}
    body_shift_m: 0.025
    body_shift_lead: 0.05
    turn_sweep: 0.5
  spine:
    amplitudes_rad: [0.1, 0.1, 0.1]
    phases_rad: [0.0, 3.141592653589793, 0.0]
    offset_weights: [1.0, 1.0, 1.0]
    phase_lag_rad: -1.5708
  limits:
    stride_min: -0.08
    stride_max: 0.08
    spine_max: 0.3
