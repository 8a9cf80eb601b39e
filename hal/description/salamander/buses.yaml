# Bus configuration of the salamander: which motor model sits on which joint and bus.
# Bus ids are NOT repeated here: each joint's CAN id / Dynamixel id is its servo_id in robot.yaml.
# Loaded and validated by hal/drivers/can.py and hal/drivers/dynamixel.py (docs/drivers.md).

can:
  # Any python-can interface: socketcan, pcan, kvaser, slcan, gs_usb, virtual (tests), ...
  interface: socketcan
  bitrate: 1000000
  # Per tick every motor gets one command and must answer within this time (s).
  reply_timeout: 0.003
  # Default gains of the MIT position loop (kp N*m/rad, kd N*m*s/rad); per-joint kp/kd override.
  kp: 30.0
  kd: 0.8
  # 19 motors at 200 Hz need ~95 % of one 1 Mbit/s bus in the worst case (docs/drivers.md), so
  # the hind legs are on a second channel: can0 carries 11 motors (55 %), can1 8 (40 %).
  joints:
    spine_1:   {model: AK80-6_V2,  channel: can0}
    spine_2:   {model: AK80-6_V2,  channel: can0}
    spine_3:   {model: AK80-6_V2,  channel: can0}
    LF_yaw:    {model: AK80-6_V2,  channel: can0}
    LF_roll:   {model: AK80-9_V2,  channel: can0}
    LF_twist:  {model: AK80-6_V2,  channel: can0}
    LF_knee:   {model: AK80-9_V2,  channel: can0}
    RF_yaw:    {model: AK80-6_V2,  channel: can0}
    RF_roll:   {model: AK80-9_V2,  channel: can0}
    RF_twist:  {model: AK80-6_V2,  channel: can0}
    RF_knee:   {model: AK80-9_V2,  channel: can0}
    LH_yaw:    {model: AK80-6_V2,  channel: can1}
    LH_roll:   {model: AK80-9_V2,  channel: can1}
    LH_twist:  {model: AK80-6_V2,  channel: can1}
    LH_knee:   {model: AK80-9_V2,  channel: can1}
    RH_yaw:    {model: AK80-6_V2,  channel: can1}
    RH_roll:   {model: AK80-9_V2,  channel: can1}
    RH_twist:  {model: AK80-6_V2,  channel: can1}
    RH_knee:   {model: AK80-9_V2,  channel: can1}

dynamixel:
  port: /dev/ttyUSB0
  # 19 servos per 5 ms tick need 503 bytes on the wire: 5.0 ms at 1 Mbaud, 1.26 ms at 4 Mbaud.
  # Set every servo to 4 Mbaud (Dynamixel Wizard) before the first run; see docs/drivers.md.
  baudrate: 4000000
  # FTDI latency timer of the U2D2 (ms); set the same value in
  # /sys/bus/usb-serial/devices/ttyUSB0/latency_timer. It sizes the SDK's reply timeout.
  latency_timer_ms: 16
