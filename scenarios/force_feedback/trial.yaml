name: force_feedback_trial
description: >
  One trial of Huang & Ishibashi 2024 (dual-user remote robot with force feedback, digest
  shared/papers/force_feedback.md): arm 1 carries the stick 40 mm forward in 5 s and 80 mm back in 10 s
  (8 mm/s); two delayed operator models steer arm 2 through the slave's position control; arm 2's flange
  force goes over CAN (an emulated 6-axis F/T sensor, decoded by the bridge) to the slave and back to both
  users. The one-way network delays are the latencies of the operator <-> slave links (user 1: wiring 0
  and 1, user 2: wiring 2 and 3) and the slave's `delays`; experiment.yaml sweeps them.
seed: 1
duration: 16s
timeline_period: 3.5ms                 # arm 1's set-point is recomputed every ~3.5 ms (paper)
rig:
  devices:
    can0: {can: emulated, bitrate: 1000000}
  nodes:
    # One 3.5 ms cycle, as the paper's robot: the sensor samples, the bridge decodes, the slave commands
    # and the arms move in that order within it (offsets), so the force reaches the slave in 1 ms.
    - {name: ft, type: can.force_sensor, emulates: can0, period: 3.5ms, params: {device: can0}}
    - {name: bridge, type: can.bridge, period: 3.5ms, offset: 0.5ms,
       params: {device: can0, dbc: force_torque, node: RobotController, rx: [FT_Force, FT_Status], stats_period: 0}}
    - {name: slave, type: teleop.slave, period: 3.5ms, offset: 1ms, params: {method: method2, delays: [50ms, 250ms]}}
    - {name: arms, type: fmu, period: 3.5ms, offset: 1.5ms, params: {fmu: dual_arms}}
    - {name: op1, type: teleop.operator, period: 3.5ms}   # the digest's operator (5.4), plus move-and-wait
    - {name: op2, type: teleop.operator, period: 3.5ms}
wiring:
  - {from: op1/position, to: slave/m1, latency: 50ms}     # user 1's network, up
  - {from: slave/state, to: op1/state, latency: 50ms}     # and down (force and video)
  - {from: op2/position, to: slave/m2, latency: 250ms}    # user 2's network
  - {from: slave/state, to: op2/state, latency: 250ms}
  - timeline/arm1 -> arms/y1_cmd                          # arm 1 moves automatically
  - slave/command -> arms/y2_cmd                          # arm 2 follows S_t
  - arms/F_sensor -> ft/fy                                # the stick's force on arm 2's flange (motion axis y)
  - bridge/FT_Force.Fx -> slave/fx
  - bridge/FT_Force.Fy -> slave/fy
  - bridge/FT_Force.Fz -> slave/fz
  - arms/y1 -> slave/y1                                   # the slave's camera
  - arms/y2 -> slave/y2
  - timeline/tare -> bridge/FT_Command.TareRequest
signals:
  arm1: {initial: 0, unit: m}
  tare: {initial: 0}
timeline:
  - {at: 0.1s, set: {tare: 1}}                            # zero the sensor before the work starts
  - {at: 0.5s, ramp: {arm1: 0.04}, over: 5s}              # 40 mm to the front paper block in 5 s
  - {at: 5.5s, ramp: {arm1: -0.04}, over: 10s}            # 80 mm to the back one in 10 s
checks:
  - {name: force stays in the sensor's range, kind: bounds, signal: slave/force, max: 200}
  - {name: sensor tared before the work, kind: bounds, signal: bridge/FT_Force.Tared, min: 1, window: [0.2s, 16s]}
outputs:
  record: [slave/force, slave/command, arms/y1, arms/y2, op1/position, op2/position]
