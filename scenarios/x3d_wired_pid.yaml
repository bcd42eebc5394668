name: x3d_wired_pid
description: >
  The paper's PID cascade (x3d.pid, Shakeel et al. 2022, Table 3 gains) in place of the emulated autopilot's
  flight control, on the same ports: the X3D's wiring (scenarios/fragments/x3d.yaml) with the x3d FMU taking
  its body rates and thrust from the controller instead of from the `mavlink.autopilot` node, which still
  reads the plant's state, while the `mavlink.server` node serves MAVLink telemetry to the driver. The
  controller works in the FMU's ENU/FLU frames (frame: enu): it takes off to 1 m, then steps 1 m east (x) and
  1 m north (y).
seed: 11
duration: 30s
include: fragments/x3d.yaml
rig:
  nodes:
    - {name: fc, type: mavlink.vehicle, period: 10ms, params: {device: x3d}}
    - {name: ctl, type: x3d.pid, period: 10ms, offset: 1ms, params: {frame: enu}}
wiring:
  # the plant's state into the controller (the fragment feeds the autopilot and the server)
  - plant/x -> ctl/x
  - plant/y -> ctl/y
  - plant/z -> ctl/z
  - plant/vx -> ctl/vx
  - plant/vy -> ctl/vy
  - plant/vz -> ctl/vz
  - plant/roll -> ctl/roll
  - plant/pitch -> ctl/pitch
  - plant/yaw -> ctl/yaw
  - timeline/x_ref -> ctl/x_ref
  - timeline/y_ref -> ctl/y_ref
  - timeline/z_ref -> ctl/z_ref
  - timeline/yaw_ref -> ctl/yaw_ref
  # the controller's commands where the autopilot's (autopilot/thrust, autopilot/p_cmd ...) go in the
  # fragment: these wires feed the same inputs, so they replace the fragment's
  - ctl/thrust -> plant/thrust_cmd
  - ctl/thrust -> x3d/thrust
  - ctl/p_cmd -> plant/p_cmd
  - ctl/q_cmd -> plant/q_cmd
  - ctl/r_cmd -> plant/r_cmd
signals:
  x_ref: {initial: 0.0, unit: m}     # ENU, like the plant's outputs
  y_ref: {initial: 0.0, unit: m}
  z_ref: {initial: 1.0, unit: m}
  yaw_ref: {initial: 0.0, unit: rad}   # the FMU's initial heading (east)
timeline_period: 10ms
timeline:
  - {at: 10s, set: {x_ref: 1.0}}
  - {at: 20s, set: {y_ref: 1.0}}
checks:
  - {name: link up, kind: bounds, signal: fc/link_ok, min: 1}
  - {name: climbs to 1 m, kind: within, signal: plant/z, target: 1.0, tolerance: 0.1, by: 8s, window: [0s, 10s]}
  - {name: x within 10 % 8 s after its step, kind: within, signal: plant/x, target: 1.0, tolerance: 0.1, by: 18s, window: [10s, 20s]}
  - {name: y within 10 % 8 s after its step, kind: within, signal: plant/y, target: 1.0, tolerance: 0.1, by: 28s, window: [20s, 30s]}
  - {name: the telemetry sees it (NED x is north), kind: within, signal: fc/x, target: 1.0, tolerance: 0.1, by: 28s, window: [20s, 30s]}
  - {name: the autopilot stays disarmed, kind: bounds, signal: autopilot/armed, max: 0}
outputs:
  plots: [plant/x, plant/y, plant/z, ctl/thrust]
