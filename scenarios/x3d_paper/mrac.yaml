name: x3d_paper_mrac
description: >
  Shakeel et al. 2022 (Appl. Sci. 12, 9254), the model-reference adaptive PID (MIT rule) with the Table 5 reference model (as intended: ζ = 0.707), gains starting at Table 3: the X3D on
  the paper's Table 2 parameters takes off to 1 m over MAVLink, then in offboard mode the controller on
  the bus steps 1 m on x (north), then y (east), then z (up), each held for 20 s, commanding body rates
  and thrust (SET_ATTITUDE_TARGET). `hil report x3d` puts the metrics beside the paper's Tables 6-8.
seed: 11
duration: 65s
rig:
  devices:
    x3d: {mavlink: emulated}
  nodes:
    - name: x3d
      type: mavlink.x3d
      emulates: x3d
      period: 5ms
      params:
        device: x3d
        rates: {ATTITUDE: 100, LOCAL_POSITION_NED: 100}
        # Table 2 (profile 0, the paper's rate-command model: only m and g enter it)
        fmu_params: {mass: 0.54, g: 9.807, arm_length: 0.225, Ixx: 0.022, Iyy: 0.022, Izz: 0.0018}
    - name: fc
      type: mavlink.vehicle
      period: 10ms
      params: {device: x3d, takeoff_altitude: 1.0, fail_on_command_error: true, setpoint_period: 10ms}
    - {name: ctl, type: x3d.mrac, period: 10ms, params: {adapt: false, gamma: [1.0, 0.1, 1.0]}}
wiring:
  - fc/x -> ctl/x
  - fc/y -> ctl/y
  - fc/z -> ctl/z
  - fc/vx -> ctl/vx
  - fc/vy -> ctl/vy
  - fc/vz -> ctl/vz
  - fc/roll -> ctl/roll
  - fc/pitch -> ctl/pitch
  - fc/yaw -> ctl/yaw
  - timeline/x_ref -> ctl/x_ref
  - timeline/y_ref -> ctl/y_ref
  - timeline/z_ref -> ctl/z_ref
  - timeline/yaw_ref -> ctl/yaw_ref
  - ctl/p_cmd -> fc/p_sp
  - ctl/q_cmd -> fc/q_sp
  - ctl/r_cmd -> fc/r_sp
  - ctl/thrust_norm -> fc/thrust_sp
signals:
  x_ref: {initial: 0.0, unit: m}
  y_ref: {initial: 0.0, unit: m}
  z_ref: {initial: -1.0, unit: m}
  yaw_ref: {initial: 1.5707963267948966, unit: rad}   # NED yaw of the initial heading (east)
timeline_period: 10ms
timeline:
  - {at: 0.5s, param: {fc.arm: true}}
  - {at: 0.6s, param: {fc.takeoff: true}}
  - {at: 4s, param: {fc.mode: offboard}}
  - {at: 4s, param: {ctl.adapt: true}}
  - {at: 5s, set: {x_ref: 1.0}}
  - {at: 25s, set: {y_ref: 1.0}}
  - {at: 45s, set: {z_ref: -2.0}}
checks:
  - {name: link up, kind: bounds, signal: fc/link_ok, min: 1}
  - {name: x within 10 % 15 s after its step, kind: within, signal: fc/x, target: 1.0, tolerance: 0.1, by: 20s, window: [5s, 25s]}
  - {kind: overshoot, signal: fc/x, target: 1.0, window: [5s, 25s], max: "50%"}
  - {name: y within 10 % 15 s after its step, kind: within, signal: fc/y, target: 1.0, tolerance: 0.1, by: 40s, window: [25s, 45s]}
  - {kind: overshoot, signal: fc/y, target: 1.0, window: [25s, 45s], max: "50%"}
  - {name: z within 10 % 15 s after its step, kind: within, signal: fc/z, target: -2.0, tolerance: 0.1, by: 60s, window: [45s, 65s]}
  - {kind: overshoot, signal: fc/z, target: -2.0, window: [45s, 65s], max: "50%"}
outputs:
  plots: [fc/x, fc/y, fc/z, ctl/thrust]
