name: x3d_wired
description: >
  x3d_hover with the X3D as a wiring of nodes (scenarios/fragments/x3d.yaml): the plant is the x3d FMU in an
  `fmu` node, the emulated PX4 autopilot (modes, failsafes, missions, flight control) a `mavlink.autopilot`
  node reading the plant's state and commanding its body rates and thrust, and its MAVLink server
  (parameters, commands, missions, streams) a `mavlink.server` node over the `x3d` device. The MAVLink driver
  arms it, takes off to 1 m and holds 1 m in offboard mode with velocity setpoints from a position controller
  on the bus, as in x3d_hover.
seed: 1
duration: 10s
include: fragments/x3d.yaml
rig:
  nodes:
    - name: fc
      type: mavlink.vehicle
      period: 10ms
      params: {device: x3d, takeoff_altitude: 1.0, fail_on_command_error: true}
    - {name: pos, type: "position", period: 20ms, params: {kp_xy: 1.0, kp_z: 1.5}}
wiring:
  # the ground station side, as in x3d_hover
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
  - {name: took off to 1 m, kind: within, signal: plant/z, target: 1.0, tolerance: 0.05, by: 4.5s}
  - {name: holds 1 m in offboard, kind: bounds, signal: plant/z, window: [5s, 10s], min: 0.95, max: 1.05}
  - {name: holds x, kind: bounds, signal: plant/x, window: [1s, 10s], min: -0.05, max: 0.05}
  - {name: holds y, kind: bounds, signal: plant/y, window: [1s, 10s], min: -0.05, max: 0.05}
  - {name: armed, kind: bounds, signal: fc/armed, window: [1.5s, 10s], min: 1}
  - {name: telemetry altitude, kind: within, signal: fc/altitude, target: 1.0, tolerance: 0.05, by: 9s}
outputs:
  plots: [plant/z, fc/altitude, pos/vz_sp]
