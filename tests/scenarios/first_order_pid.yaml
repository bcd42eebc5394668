name: first_order_pid
description: PID on a first-order plant, no hardware.
seed: 3
duration: 2s
rig:
  nodes:
    - {name: plant, type: "tests.nodes:FirstOrder", period: 1ms, params: {tau: 0.2, k: 2.0}}
    - name: pid
      type: pid
      period: 2ms
      params: {kp: 2.0, ki: 10.0, u_min: -5, u_max: 5}
wiring:
  - timeline/ref -> pid/setpoint
  - plant/y -> pid/measurement
  - {from: pid/u, to: plant/u, latency: 1ms}
signals:
  ref: {initial: 0}
timeline:
  - {at: 0.2s, set: {ref: 1.0}}
  - {at: 1.0s, trajectory: {ref: {to: 2.0, max_velocity: 5, max_acceleration: 50, max_jerk: 1000}}}
checks:
  - {kind: settling_time, signal: plant/y, ref: timeline/ref, window: [0.2s, 1.0s], max: 0.6s}
  - {kind: overshoot, signal: plant/y, target: 1.0, window: [0.2s, 1.0s], max: "20%"}
  - {kind: within, signal: plant/y, target: 2.0, tolerance: 0.05, by: 1.8s}
