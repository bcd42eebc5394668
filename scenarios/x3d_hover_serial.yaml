# x3d_hover over a serial line, in real time: hil's MAVLink driver on one end of a tty, the emulated X3D on
# the other, as with a USB autopilot (serial:/dev/ttyACM0:921600). Without hardware, join two pseudo-terminals:
#   socat -d -d pty,raw,echo=0 pty,raw,echo=0        # prints two paths, e.g. /dev/pts/3 and /dev/pts/4
#   hil run scenarios/x3d_hover_serial.yaml --set 'rig.devices.sim.serve=serial:/dev/pts/3:921600' \
#       --set 'rig.devices.x3d.mavlink=serial:/dev/pts/4:921600'
# For a real autopilot: set x3d's line to its port and remove the `sim` device and the `x3d` node.
name: x3d_hover_serial
description: >
  The X3D takes off to 1 m and holds it in offboard, flown by hil's MAVLink driver over a serial line
  (a pseudo-terminal pair) to the emulated X3D, in real time.
seed: 1
duration: 8s
clock: realtime
rig:
  devices:
    x3d: {mavlink: "serial:/dev/pts/4:921600"}                  # the driver's line, as to real hardware
    sim: {mavlink: emulated, serve: "serial:/dev/pts/3:921600"}  # the emulated X3D on the other end
  nodes:
    - {name: x3d, type: mavlink.x3d, emulates: sim, period: 5ms, params: {device: sim}}
    - name: fc
      type: mavlink.vehicle
      period: 10ms
      params: {device: x3d, takeoff_altitude: 1.0, fail_on_command_error: true}
    - {name: pos, type: "position", period: 20ms, params: {kp_xy: 1.0, kp_z: 1.5}}
wiring:
  - fc/x -> pos/x
  - fc/y -> pos/y
  - fc/z -> pos/z
  - timeline/x_ref -> pos/x_ref
  - timeline/y_ref -> pos/y_ref
  - timeline/z_ref -> pos/z_ref
  - pos/vx_sp -> fc/vx_sp
  - pos/vy_sp -> fc/vy_sp
  - pos/vz_sp -> fc/vz_sp
signals:
  x_ref: {initial: 0.0, unit: m}
  y_ref: {initial: 0.0, unit: m}
  z_ref: {initial: -1.0, unit: m}
timeline_period: 20ms
timeline:
  - {at: 0.5s, param: {fc.arm: true}}
  - {at: 0.6s, param: {fc.takeoff: true}}
  - {at: 5s, param: {fc.mode: offboard}}
checks:
  - {name: link up, kind: bounds, signal: fc/link_ok, window: [0.5s, 8s], min: 1}
  - {name: took off to 1 m, kind: within, signal: x3d/z_enu, target: 1.0, tolerance: 0.1, by: 4.5s}
  - {name: holds 1 m in offboard, kind: bounds, signal: x3d/z_enu, window: [5.5s, 8s], min: 0.9, max: 1.1}
  - {name: armed, kind: bounds, signal: fc/armed, window: [1.5s, 8s], min: 1}
  - {name: telemetry altitude, kind: within, signal: fc/altitude, target: 1.0, tolerance: 0.1, by: 7.5s}
outputs:
  plots: [x3d/z_enu, fc/altitude, pos/vz_sp]
