# A standard Linux gamepad as the kernel's xpad / hid driver reports it (Xbox-style layout:
# Xbox, 8BitDo and Logitech pads in X mode). Keys and ranges: offboard/gamepad/mapping.py.
# Axis ranges are the fallback for devices that do not report theirs (the device's own win).
axes:
  stride: {code: ABS_Y, min: -32768, max: 32767, invert: true, deadzone: 0.12}   # left stick up/down
  turn: {code: ABS_X, min: -32768, max: 32767, deadzone: 0.12, scale: 0.5}       # left stick left/right
  spine: {code: ABS_RX, min: -32768, max: 32767, deadzone: 0.12}                 # right stick left/right
buttons:
  deadman: BTN_TL     # left shoulder: hold to walk; released -> STOP
  estop: BTN_EAST     # B: emergency stop (latched until reset)
  arm: BTN_START      # start: arm the robot
  reset: BTN_SELECT   # back/select: reset an e-stop (the robot stays disarmed)
