# Calibration of one robot, written by `salamander calibrate` (docs/calibration.md).
# Edit only by re-running the procedure; the previous version is kept as <name>.prev.
robot_id: salamander
date: '2026-12-13T04:27:22+00:00'
tool_version: 0.1.0
schema_version: 1
joints:
  procedure: 'joints: jig reference pose + step per joint (sim)'
  date: '2026-12-13T03:36:58+00:00'
  joints:
    spine_1: {offset_rad: 0.0, direction: 1}
    spine_2: {offset_rad: 0.0, direction: 1}
    spine_3: {offset_rad: 0.0, direction: 1}
    LF_yaw: {offset_rad: 0.0, direction: 1}
    LF_roll: {offset_rad: 0.0, direction: 1}
    LF_twist: {offset_rad: 0.0, direction: 1}
    LF_knee: {offset_rad: 2.22044605e-16, direction: 1}
    RF_yaw: {offset_rad: 0.0, direction: 1}
    RF_roll: {offset_rad: 0.0, direction: 1}
    RF_twist: {offset_rad: 0.0, direction: 1}
    RF_knee: {offset_rad: 2.22044605e-16, direction: 1}
    LH_yaw: {offset_rad: 0.0, direction: 1}
    LH_roll: {offset_rad: 0.0, direction: 1}
    LH_twist: {offset_rad: 0.0, direction: 1}
    LH_knee: {offset_rad: 2.22044605e-16, direction: 1}
    RH_yaw: {offset_rad: 0.0, direction: 1}
    RH_roll: {offset_rad: 0.0, direction: 1}
    RH_twist: {offset_rad: 0.0, direction: 1}
    RH_knee: {offset_rad: 2.22044605e-16, direction: 1}
  max_residual_rad: 2.22044605e-16
mocap:
  procedure: 'mocap: reference marker + straight walk (sim)'
  date: '2026-12-13T03:36:59+00:00'
  translation: [0.000163931154, -0.000172748962, 6.78516271e-05]
  yaw_rad: 0.00111963061
  quaternion: [0.999999843, 0.0, 0.0, 0.000559815276]
  yaw_spread_rad: 0.00632134021
  walk_distance_m: 0.765328718
turning:
  procedure: 'turning: circles per command, circle fit (sim)'
  date: '2026-12-13T04:27:03+00:00'
  rows:
  - {left_m: 0.07, right_m: 0.05, spine_rad: 0.0, curvature_per_m: -0.369564595, radius_m: 2.70588691,
    yaw_rate_rad_s: -0.0242935356, speed_mps: 0.0652843045, fit_rms_m: 0.000291704562,
    seconds: 24.975}
  - {left_m: 0.08, right_m: 0.03, spine_rad: 0.0, curvature_per_m: -0.984914685, radius_m: 1.01531637,
    yaw_rate_rad_s: -0.0601244906, speed_mps: 0.0610673181, fit_rms_m: 0.000175912779,
    seconds: 24.975}
  - {left_m: 0.06, right_m: 0.06, spine_rad: 0.15, curvature_per_m: -0.121554582,
    radius_m: 8.2267569, yaw_rate_rad_s: -0.00796405853, speed_mps: 0.0655183735,
    fit_rms_m: 0.0, seconds: 24.975}
  - {left_m: 0.06, right_m: 0.06, spine_rad: 0.25, curvature_per_m: -0.233827922,
    radius_m: 4.27664922, yaw_rate_rad_s: -0.0160337931, speed_mps: 0.0685709088,
    fit_rms_m: 0.0, seconds: 24.975}
  - {left_m: 0.05, right_m: 0.07, spine_rad: 0.0, curvature_per_m: 0.376673564, radius_m: 2.65481864,
    yaw_rate_rad_s: 0.0244203361, speed_mps: 0.0653836657, fit_rms_m: 0.000137624524,
    seconds: 24.975}
  - {left_m: 0.06, right_m: 0.06, spine_rad: -0.2, curvature_per_m: 0.176592423, radius_m: 5.66275712,
    yaw_rate_rad_s: 0.0119056078, speed_mps: 0.0674185651, fit_rms_m: 0.0, seconds: 24.975}
  model: {curvature0: -0.00103641792, per_stride_difference: -19.429902, per_spine: -0.894410951,
    mean_stride_m: 0.0591666667, max_relative_error: 0.100914747}
