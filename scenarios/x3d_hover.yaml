name: x3d_hover
description: >
  The X3D takes off to 1 m over MAVLink (arm, takeoff) and then holds 1 m in offboard mode, flown by a
  position controller on the bus that streams velocity setpoints through the MAVLink driver.
seed: 1
duration: 10s
rig:
  devices:
    x3d: {mavlink: emulated}      # or "udpin:0.0.0.0:14540" for a PX4 SITL / a real vehicle
  nodes:
    - {name: x3d, type: mavlink.x3d, emulates: x3d, period: 5ms, params: {device: x3d}}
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
  x_ref: {initial: 0.0, unit: m}     # NED, like the driver's outputs
  y_ref: {initial: 0.0, unit: m}
  z_ref: {initial: -1.0, unit: m}    # 1 m up
timeline_period: 20ms
timeline:
  - {at: 0.5s, param: {fc.arm: true}}
  - {at: 0.6s, param: {fc.takeoff: true}}
  - {at: 5s, param: {fc.mode: offboard}}
checks:
  - {name: link up, kind: bounds, signal: fc/link_ok, min: 1}
  - {name: took off to 1 m, kind: within, signal: x3d/z_enu, target: 1.0, tolerance: 0.05, by: 4.5s}
  - {name: holds 1 m in offboard, kind: bounds, signal: x3d/z_enu, window: [5s, 10s], min: 0.95, max: 1.05}
  - {name: holds x, kind: bounds, signal: x3d/x_enu, window: [1s, 10s], min: -0.05, max: 0.05}
  - {name: holds y, kind: bounds, signal: x3d/y_enu, window: [1s, 10s], min: -0.05, max: 0.05}
  - {name: armed, kind: bounds, signal: fc/armed, window: [1.5s, 10s], min: 1}
  - {name: telemetry altitude, kind: within, signal: fc/altitude, target: 1.0, tolerance: 0.05, by: 9s}
outputs:
  plots: [x3d/z_enu, fc/altitude, pos/vz_sp]
