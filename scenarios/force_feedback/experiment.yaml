name: force_feedback
description: >
  The experiment of Huang & Ishibashi 2024 (digest shared/papers/force_feedback.md 3): the 25 one-way
  delay pairs x the three position-control methods (conventional Eq. 4, method 1 Eq. 5, method 2 Eqs. 6-7)
  x 20 trials, each trial the rig of trial.yaml (same nodes and wiring; tests/test_force_feedback_rig.py
  checks that they stay the same). `hil sweep` runs it; `hil report force_feedback RUNS` sets the paper's
  findings beside ours.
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
  record: [slave/force]                 # what the statistics read; less recorded, faster trials
  report: false                         # the sweep's report and the paper report are the ones to read
sweep:
  # The paper's 25 one-way delay pairs (d1, d2) in ms (the labels of its Fig. 7), once per method:
  # (0,0) (0,50) (0,100) (0,150) (0,200) (0,250) (0,300) (0,400) (0,500) (0,600) (50,50) (50,150) (50,250) (50,350) (50,450) (100,100) (100,200) (100,300) (100,400) (150,150) (150,250) (150,350) (200,200) (200,300) (250,250)
  mode: zip
  seeds: 20                       # 20 trials per condition (paper); 1500 runs
  metric: force stays in the sensor's range   # its value is the trial's maximum |F|
  params:
    wiring.0.latency: [   # d1: user 1 up
      0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 50ms, 50ms, 50ms, 50ms, 50ms, 100ms, 100ms, 100ms, 100ms, 150ms, 150ms, 150ms, 200ms, 200ms, 250ms,   # conventional
      0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 50ms, 50ms, 50ms, 50ms, 50ms, 100ms, 100ms, 100ms, 100ms, 150ms, 150ms, 150ms, 200ms, 200ms, 250ms,   # method1
      0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 50ms, 50ms, 50ms, 50ms, 50ms, 100ms, 100ms, 100ms, 100ms, 150ms, 150ms, 150ms, 200ms, 200ms, 250ms]   # method2
    wiring.1.latency: [   # d1: user 1 down
      0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 50ms, 50ms, 50ms, 50ms, 50ms, 100ms, 100ms, 100ms, 100ms, 150ms, 150ms, 150ms, 200ms, 200ms, 250ms,   # conventional
      0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 50ms, 50ms, 50ms, 50ms, 50ms, 100ms, 100ms, 100ms, 100ms, 150ms, 150ms, 150ms, 200ms, 200ms, 250ms,   # method1
      0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 0ms, 50ms, 50ms, 50ms, 50ms, 50ms, 100ms, 100ms, 100ms, 100ms, 150ms, 150ms, 150ms, 200ms, 200ms, 250ms]   # method2
    wiring.2.latency: [   # d2: user 2 up
      0ms, 50ms, 100ms, 150ms, 200ms, 250ms, 300ms, 400ms, 500ms, 600ms, 50ms, 150ms, 250ms, 350ms, 450ms, 100ms, 200ms, 300ms, 400ms, 150ms, 250ms, 350ms, 200ms, 300ms, 250ms,   # conventional
      0ms, 50ms, 100ms, 150ms, 200ms, 250ms, 300ms, 400ms, 500ms, 600ms, 50ms, 150ms, 250ms, 350ms, 450ms, 100ms, 200ms, 300ms, 400ms, 150ms, 250ms, 350ms, 200ms, 300ms, 250ms,   # method1
      0ms, 50ms, 100ms, 150ms, 200ms, 250ms, 300ms, 400ms, 500ms, 600ms, 50ms, 150ms, 250ms, 350ms, 450ms, 100ms, 200ms, 300ms, 400ms, 150ms, 250ms, 350ms, 200ms, 300ms, 250ms]   # method2
    wiring.3.latency: [   # d2: user 2 down
      0ms, 50ms, 100ms, 150ms, 200ms, 250ms, 300ms, 400ms, 500ms, 600ms, 50ms, 150ms, 250ms, 350ms, 450ms, 100ms, 200ms, 300ms, 400ms, 150ms, 250ms, 350ms, 200ms, 300ms, 250ms,   # conventional
      0ms, 50ms, 100ms, 150ms, 200ms, 250ms, 300ms, 400ms, 500ms, 600ms, 50ms, 150ms, 250ms, 350ms, 450ms, 100ms, 200ms, 300ms, 400ms, 150ms, 250ms, 350ms, 200ms, 300ms, 250ms,   # method1
      0ms, 50ms, 100ms, 150ms, 200ms, 250ms, 300ms, 400ms, 500ms, 600ms, 50ms, 150ms, 250ms, 350ms, 450ms, 100ms, 200ms, 300ms, 400ms, 150ms, 250ms, 350ms, 200ms, 300ms, 250ms]   # method2
    rig.nodes.slave.params.delays: [   # what the weights use (known, as NIST Net's settings were)
      [0ms, 0ms], [0ms, 50ms], [0ms, 100ms], [0ms, 150ms], [0ms, 200ms], [0ms, 250ms], [0ms, 300ms], [0ms, 400ms], [0ms, 500ms], [0ms, 600ms], [50ms, 50ms], [50ms, 150ms], [50ms, 250ms], [50ms, 350ms], [50ms, 450ms], [100ms, 100ms], [100ms, 200ms], [100ms, 300ms], [100ms, 400ms], [150ms, 150ms], [150ms, 250ms], [150ms, 350ms], [200ms, 200ms], [200ms, 300ms], [250ms, 250ms],   # conventional
      [0ms, 0ms], [0ms, 50ms], [0ms, 100ms], [0ms, 150ms], [0ms, 200ms], [0ms, 250ms], [0ms, 300ms], [0ms, 400ms], [0ms, 500ms], [0ms, 600ms], [50ms, 50ms], [50ms, 150ms], [50ms, 250ms], [50ms, 350ms], [50ms, 450ms], [100ms, 100ms], [100ms, 200ms], [100ms, 300ms], [100ms, 400ms], [150ms, 150ms], [150ms, 250ms], [150ms, 350ms], [200ms, 200ms], [200ms, 300ms], [250ms, 250ms],   # method1
      [0ms, 0ms], [0ms, 50ms], [0ms, 100ms], [0ms, 150ms], [0ms, 200ms], [0ms, 250ms], [0ms, 300ms], [0ms, 400ms], [0ms, 500ms], [0ms, 600ms], [50ms, 50ms], [50ms, 150ms], [50ms, 250ms], [50ms, 350ms], [50ms, 450ms], [100ms, 100ms], [100ms, 200ms], [100ms, 300ms], [100ms, 400ms], [150ms, 150ms], [150ms, 250ms], [150ms, 350ms], [200ms, 200ms], [200ms, 300ms], [250ms, 250ms]]   # method2
    rig.nodes.slave.params.method: [
      conventional, conventional, conventional, conventional, conventional, conventional, conventional, conventional, conventional, conventional, conventional, conventional, conventional, conventional, conventional, conventional, conventional, conventional, conventional, conventional, conventional, conventional, conventional, conventional, conventional,
      method1, method1, method1, method1, method1, method1, method1, method1, method1, method1, method1, method1, method1, method1, method1, method1, method1, method1, method1, method1, method1, method1, method1, method1, method1,
      method2, method2, method2, method2, method2, method2, method2, method2, method2, method2, method2, method2, method2, method2, method2, method2, method2, method2, method2, method2, method2, method2, method2, method2, method2]
