name: x3d_step_lqr
description: >
  LQR hover control of the X3D over MAVLink: takeoff to 1 m, then offboard with an LQR node on the bus
  (designed with python-control from the linearised hover model) sending body rates and thrust through
  SET_ATTITUDE_TARGET; 1 m steps on x (north), y (east) and z (up), all in the driver's NED frame.
seed: 2
duration: 20s
rig:
  devices:
    x3d: {mavlink: emulated}
  nodes:
    - {name: x3d, type: mavlink.x3d, emulates: x3d, period: 5ms, params: {device: x3d}}
    - name: fc
      type: mavlink.vehicle
      period: 10ms
      params: {device: x3d, takeoff_altitude: 1.0, fail_on_command_error: true, setpoint_period: 10ms}
    - name: lqr
      type: lqr
      period: 10ms
      params: {frame: ned, q: [4, 4, 4, 1, 1, 1, 1, 1, 1], r: [1, 1, 1, 1]}
wiring:
  - fc/x -> lqr/x
  - fc/y -> lqr/y
  - fc/z -> lqr/z
  - fc/vx -> lqr/vx
  - fc/vy -> lqr/vy
  - fc/vz -> lqr/vz
  - fc/roll -> lqr/roll
  - fc/pitch -> lqr/pitch
  - fc/yaw -> lqr/yaw
  - timeline/x_ref -> lqr/x_ref
  - timeline/y_ref -> lqr/y_ref
  - timeline/z_ref -> lqr/z_ref
  - timeline/yaw_ref -> lqr/yaw_ref
  - lqr/p_cmd -> fc/p_sp
  - lqr/q_cmd -> fc/q_sp
  - lqr/r_cmd -> fc/r_sp
  - lqr/thrust_norm -> fc/thrust_sp
signals:
  x_ref: {initial: 0.0, unit: m}
  y_ref: {initial: 0.0, unit: m}
  z_ref: {initial: -1.0, unit: m}
  yaw_ref: {initial: 1.5707963267948966, unit: rad}   # NED yaw of the FMU's initial heading (east)
timeline_period: 10ms
timeline:
  - {at: 0.5s, param: {fc.arm: true}}
  - {at: 0.6s, param: {fc.takeoff: true}}
  - {at: 4s, param: {fc.mode: offboard}}
  - {at: 5s, set: {x_ref: 1.0}}
  - {at: 10s, set: {y_ref: 1.0}}
  - {at: 15s, set: {z_ref: -2.0}}
checks:
  - {name: link up, kind: bounds, signal: fc/link_ok, min: 1}
  - {kind: settling_time, signal: fc/x, ref: timeline/x_ref, window: [5s, 10s], tolerance: "5%", max: 4s}
  - {kind: overshoot, signal: fc/x, target: 1.0, window: [5s, 10s], max: "10%"}
  - {kind: settling_time, signal: fc/y, ref: timeline/y_ref, window: [10s, 15s], tolerance: "5%", max: 4s}
  - {kind: overshoot, signal: fc/y, target: 1.0, window: [10s, 15s], max: "10%"}
  - {kind: settling_time, signal: fc/z, ref: timeline/z_ref, window: [15s, 20s], tolerance: "5%", max: 4s}
  - {kind: overshoot, signal: fc/z, target: -2.0, window: [15s, 20s], max: "10%"}
  - {name: true altitude, kind: within, signal: x3d/z_enu, target: 2.0, tolerance: 0.05, by: 19s}
outputs:
  plots: [fc/x, fc/y, fc/z, lqr/thrust]
