# A rig file for real hardware: the default CAN slice (motor_speed_pid.yaml) against a real motor ECU on a
# SocketCAN interface instead of the emulated motor. Only the device line changes; the emulated motor node
# (emulates: can0) then stays out of the run:
#
#   hil run motor_speed_pid.yaml --rig rigs/bench-socketcan.yaml --clock realtime
#
# Any python-can interface works the same way ({can: pcan, channel: PCAN_USBBUS1}, {can: kvaser, channel: 0}).
devices:
  can0: {can: socketcan, channel: can0, bitrate: 500000}
