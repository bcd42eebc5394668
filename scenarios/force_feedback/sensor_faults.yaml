name: force_feedback_sensor_faults
description: >
  The flange force sensor of the teleoperation rig (can.force_sensor, 1 ms sample clock, decoded by the
  CAN bridge) under the faults a scenario sets from its timeline: a stuck gauge, a drift, a lowered full
  scale (saturation) and dropped frames. The dual_arms plant squeezes the stick with 2 N in force mode
  (as in scenarios/plants/dual_arms_open_loop.yaml), so the true force is known.
seed: 3
duration: 4.5s
rig:
  devices:
    can0: {can: emulated, bitrate: 1000000}
  nodes:
    - {name: arms, type: fmu, period: 1ms, params: {fmu: dual_arms, parameters: {Kp1: 0, Kp2: 0}}}
    - {name: ft, type: can.force_sensor, emulates: can0, period: 1ms, params: {device: can0}}
    - {name: bridge, type: can.bridge, period: 1ms, offset: 0.5ms,
       params: {device: can0, dbc: force_torque, node: RobotController, rx: [FT_Force, FT_Status]}}
wiring:
  - timeline/F1 -> arms/F1_cmd
  - timeline/F2 -> arms/F2_cmd
  - arms/F_sensor -> ft/fy
  - timeline/tare -> bridge/FT_Command.TareRequest
signals:
  F1: {initial: 0, unit: N}
  F2: {initial: 0, unit: N}
  tare: {initial: 0}
timeline:
  - {at: 0.05s, set: {tare: 1}}                            # zero the sensor's offset before any force
  - {at: 0.1s, set: {F1: 2.0, F2: -2.0}}                   # squeeze: the flange reads 2 N
  - {at: 2.0s, param: {ft.stuck: true}}                    # the gauge sticks ...
  - {at: 2.5s, param: {ft.stuck: false}}
  - {at: 2.5s, param: {ft.drift: [0, 2.0, 0]}}             # ... then drifts 2 N/s for 0.5 s
  - {at: 3.0s, param: {ft.drift: [0, 0, 0]}}
  - {at: 3.2s, param: {ft.full_scale_force: 2.5}}          # 2 N + 1 N of drift beyond a 2.5 N full scale
  - {at: 3.5s, param: {ft.full_scale_force: 200}}
  - {at: 3.5s, param: {ft.drop_probability: 0.5}}          # half the samples' frames lost
  - {at: 4.0s, param: {ft.drop_probability: 0.0}}
checks:
  - {name: reads the squeeze, kind: within, signal: bridge/FT_Force.Fy, target: 2.0, tolerance: 0.25, by: 1.9s, window: [0.1s, 2.0s]}
  - {name: stuck gauge reported, kind: bounds, signal: bridge/FT_Force.Fault, min: 1, window: [2.06s, 2.5s]}
  - {name: working again, kind: bounds, signal: bridge/FT_Force.Fault, max: 0, window: [2.51s, 4.5s]}
  - {name: drift stays until a tare, kind: within, signal: bridge/FT_Force.Fy, target: 3.0, tolerance: 0.25, by: 3.01s, window: [3.0s, 3.2s]}
  - {name: clipped at the lowered full scale, kind: within, signal: bridge/FT_Force.Fy, target: 2.5, tolerance: 0.001, by: 3.21s, window: [3.2s, 3.5s]}
  - {name: saturation reported, kind: bounds, signal: bridge/FT_Force.Saturated, min: 1, window: [3.21s, 3.5s]}
  - {name: frames dropped, kind: bounds, signal: ft/stats.fields.dropped, min: 180, max: 320, window: [4.0s, 4.5s]}
