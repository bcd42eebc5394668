name: x3d_wired
description: >
  x3d_hover with the X3D as a wiring of nodes: the plant is the x3d FMU in an `fmu` node, the emulated PX4
  autopilot (MAVLink server, modes, failsafes, flight control) a `mavlink.autopilot` node reading the plant's
  state and commanding its body rates and thrust. The MAVLink driver arms it, takes off to 1 m and holds 1 m
  in offboard mode with velocity setpoints from a position controller on the bus, as in x3d_hover.
seed: 1
duration: 10s
rig:
  devices:
    x3d: {mavlink: emulated}
  nodes:
    - name: plant
      type: fmu
      period: 5ms
      params:
        fmu: x3d
        inputs: [thrust_cmd, p_cmd, q_cmd, r_cmd]
        outputs: [x, y, z, vx, vy, vz, roll, pitch, yaw, qw, qx, qy, qz, p, q, r, ax, ay, az, gx, gy, gz, on_ground]
    # 1 ms after the plant: each step sees the plant's state of the same period (its command reaches the
    # plant at the plant's next step: one period of loop delay, which the in-process mavlink.x3d has not)
    - {name: x3d, type: mavlink.autopilot, emulates: x3d, period: 5ms, offset: 1ms, params: {device: x3d}}
    - name: fc
      type: mavlink.vehicle
      period: 10ms
      params: {device: x3d, takeoff_altitude: 1.0, fail_on_command_error: true}
    - {name: pos, type: "position", period: 20ms, params: {kp_xy: 1.0, kp_z: 1.5}}
wiring:
  # the plant's state into the autopilot, its commands back
  - plant/x -> x3d/x
  - plant/y -> x3d/y
  - plant/z -> x3d/z
  - plant/vx -> x3d/vx
  - plant/vy -> x3d/vy
  - plant/vz -> x3d/vz
  - plant/roll -> x3d/roll
  - plant/pitch -> x3d/pitch
  - plant/yaw -> x3d/yaw
  - plant/qw -> x3d/qw
  - plant/qx -> x3d/qx
  - plant/qy -> x3d/qy
  - plant/qz -> x3d/qz
  - plant/p -> x3d/p
  - plant/q -> x3d/q
  - plant/r -> x3d/r
  - plant/ax -> x3d/ax
  - plant/ay -> x3d/ay
  - plant/az -> x3d/az
  - plant/gx -> x3d/gx
  - plant/gy -> x3d/gy
  - plant/gz -> x3d/gz
  - plant/on_ground -> x3d/on_ground
  - x3d/thrust -> plant/thrust_cmd
  - x3d/p_cmd -> plant/p_cmd
  - x3d/q_cmd -> plant/q_cmd
  - x3d/r_cmd -> plant/r_cmd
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
