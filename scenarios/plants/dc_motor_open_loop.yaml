name: dc_motor_open_loop
description: >
  The dc_motor plant FMU alone, open loop: a 12 V armature step at 0.1 s, a 0.5 N.m load torque at 1.0 s,
  then a tunable friction change (b x 10) at 1.5 s from the timeline. Checks the closed-form steady states.
seed: 0
duration: 2.0s
rig:
  nodes:
    - name: motor
      type: fmu
      period: 1ms
      params: {fmu: dc_motor}
wiring:
  - timeline/V -> motor/V
  - timeline/tau_load -> motor/tau_load
signals:
  V: {initial: 0, unit: V}
  tau_load: {initial: 0, unit: N.m}
timeline:
  - {at: 0.1s, set: {V: 12.0}}
  - {at: 1.0s, set: {tau_load: 0.5}}
  - {at: 1.5s, param: {motor.b: 0.01}}
# Defaults: R = 2 Ohm, L = 1 mH, Kt = Ke = 0.4, J = 0.005 kg.m2, b = 0.001 N.m.s/rad.
# Steady state omega = (Kt V - R tau_load) / (R b + Kt Ke)
#   no load, b = 0.001:      0.4*12 / (2*0.001 + 0.16)         = 4.8 / 0.162         = 29.6296 rad/s
#   tau_load 0.5, b = 0.001: (4.8 - 2*0.5) / 0.162             = 3.8 / 0.162         = 23.4568 rad/s
#   tau_load 0.5, b = 0.01:  3.8 / (2*0.01 + 0.16)             = 3.8 / 0.18          = 21.1111 rad/s
# Current at steady state i = (V - Ke omega) / R: no load 12 - 0.4*29.6296 = 0.1481 / 2 = 0.0741 A.
# Mechanical time constant J R / (R b + Kt Ke) = 0.01 / 0.162 = 61.7 ms: 10-90 % rise ~ 2.2 tau = 136 ms,
# settled to 2 % after ~ 4 tau = 247 ms, to 0.01 rad/s after ln(2963) tau = 8 tau = 0.49 s (the
# electrical pole, L/R = 0.5 ms, barely shows). Under load: 6.17 rad/s to 0.01 in 6.4 tau = 0.40 s;
# after the friction change (tau = J R / (R b + Kt Ke) = 0.01 / 0.18 = 55.6 ms): 2.35 rad/s in 5.5 tau = 0.30 s.
checks:
  - {name: at rest before the step, kind: bounds, signal: motor/omega, min: 0.0, max: 0.0, window: [0s, 0.1s]}
  - {name: rise time 10-90 %, kind: rise_time, signal: motor/omega, target: 29.6296, window: [0.1s, 1.0s], max: 0.15s}
  - {name: no overshoot (overdamped), kind: overshoot, signal: motor/omega, target: 29.6296, window: [0.1s, 1.0s], max: "0.1%"}
  - {name: no-load speed, kind: within, signal: motor/omega, target: 29.6296, tolerance: 0.01, by: 0.65s, window: [0.1s, 1.0s]}
  - {name: no-load current, kind: within, signal: motor/i, target: 0.0741, tolerance: 0.0005, by: 0.75s, window: [0.1s, 1.0s]}
  - {name: speed under load, kind: within, signal: motor/omega, target: 23.4568, tolerance: 0.01, by: 1.45s, window: [1.0s, 1.5s]}
  - {name: speed after friction change, kind: within, signal: motor/omega, target: 21.1111, tolerance: 0.01, by: 1.85s, window: [1.5s, 2.0s]}
