name: dual_arms_open_loop
description: >
  The dual_arms plant FMU alone, open loop: a squeeze in force mode (servo stiffness 0, equal and opposite
  feed-forward forces), then the servos switched on from the timeline (tunable Kp) with a position squeeze.
seed: 0
duration: 4.0s
rig:
  nodes:
    - name: arms
      type: fmu
      period: 1ms
      params:
        fmu: dual_arms
        parameters: {Kp1: 0, Kp2: 0}     # force mode to start with
wiring:
  - timeline/F1 -> arms/F1_cmd
  - timeline/F2 -> arms/F2_cmd
  - timeline/y1 -> arms/y1_cmd
  - timeline/y2 -> arms/y2_cmd
signals:
  F1: {initial: 0, unit: N}
  F2: {initial: 0, unit: N}
  y1: {initial: 0, unit: m}
  y2: {initial: 0, unit: m}
# Force mode (Kp = 0), F1_cmd = -F2_cmd = S = 2 N: the object rests and F_squeeze = S = 2 N, the flange sensor
#   reads F_sensor = -F_2 = 2 N; each grip (k = 1000 N/m) is compressed by S / k = 2 mm. The approach is
#   slow (only the servo dampers Kd = 200 N.s/m resist it): within 1 mN after about 1.6 s.
# Position mode from 2.0 s (Kp1 = Kp2 = 5000 N/m, feed-forward 0), y1_cmd = +1 mm, y2_cmd = -1 mm:
#   squeeze = (y1_cmd - y2_cmd) / (1/Kp1 + 1/k1 + 1/k2 + 1/Kp2) = 0.002 / (0.0002 + 0.001 + 0.001 + 0.0002)
#   = 0.002 / 0.0024 = 0.833333 N.
timeline:
  - {at: 0.1s, set: {F1: 2.0, F2: -2.0}}
  - {at: 2.0s, param: {arms.parameters: {Kp1: 5000, Kp2: 5000}}}
  - {at: 2.0s, set: {F1: 0.0, F2: 0.0, y1: 0.001, y2: -0.001}}
checks:
  - {name: force-mode squeeze, kind: within, signal: arms/F_squeeze, target: 2.0, tolerance: 0.001, by: 1.9s, window: [0.1s, 2.0s]}
  - {name: force-mode flange sensor, kind: within, signal: arms/F_sensor, target: 2.0, tolerance: 0.001, by: 1.9s, window: [0.1s, 2.0s]}
  - {name: object at rest, kind: bounds, signal: arms/y_o, min: -1.0e-9, max: 1.0e-9}
  - {name: position-mode squeeze, kind: within, signal: arms/F_squeeze, target: 0.833333, tolerance: 0.001, by: 3.5s, window: [2.0s, 4.0s]}
