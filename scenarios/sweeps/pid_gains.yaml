# A sweep over the vertical slice (scenarios/motor_speed_pid.yaml, copied here): the speed PID gains crossed,
# three seeds of encoder noise each. `hil sweep scenarios/sweeps/pid_gains.yaml` runs it in parallel.
name: pid_gains
description: Monte Carlo over the speed PID gains of motor_speed_pid (kp x ki, 3 seeds of encoder noise each).
seed: 1
duration: 4s

rig:
  devices:
    can0: {can: emulated, bitrate: 500000}
    # can0: {can: socketcan, channel: can0, bitrate: 500000}     # a real bus: this one line
  nodes:
    - name: motor          # the emulated device: speaks the DBC over python-can
      type: can.motor_encoder
      emulates: can0
      period: 1ms
      params: {device: can0, noise_counts: 0.5, slip: 0.001}
    - name: bridge         # the driver: DBC signals <-> hil ports
      type: can.bridge
      period: 1ms
      params: {device: can0, dbc: motor, node: ControllerECU}
    - name: speed
      type: encoder.speed
      period: 1ms
      params: {counts_per_rev: 16384, filter_tau: 2ms, stamped: true}
    - name: pid
      type: pid
      period: 1ms
      params: {kp: 0.8, ki: 12.0, kd: 0.0, u_min: -12, u_max: 12, derivative_tau: 2ms}

wiring:
  - bridge/EncoderFeedback.Count -> speed/count
  - bridge/EncoderFeedback.stamp -> speed/stamp     # differentiate over the frames' own timestamps
  - speed/speed -> pid/measurement
  - timeline/speed_ref -> pid/setpoint
  - pid/u -> bridge/MotorCommand.Voltage

signals:
  speed_ref: {initial: 0, unit: rad/s}

timeline:
  - {at: 0.2s, set: {speed_ref: 10}}
  - {at: 1.2s, set: {speed_ref: 20}}
  - {at: 2.2s, trajectory: {speed_ref: {to: 5, max_velocity: 40, max_acceleration: 200, max_jerk: 4000}}}

checks:
  - {name: settles 0->10 rad/s, kind: settling_time, signal: speed/speed, ref: timeline/speed_ref, window: [0.2s, 1.199s], tolerance: "5%", max: 0.4s}
  - {name: overshoot 0->10 rad/s, kind: overshoot, signal: speed/speed, ref: timeline/speed_ref, window: [0.2s, 1.199s], max: "15%"}
  - {name: settles 10->20 rad/s, kind: settling_time, signal: speed/speed, ref: timeline/speed_ref, window: [1.2s, 2.199s], tolerance: "5%", max: 0.4s}
  - {name: steady state at 20 rad/s, kind: steady_state_error, signal: speed/speed, ref: timeline/speed_ref, window: [1.2s, 2.199s], max: 0.3}
  - {name: tracks the ruckig profile, kind: rmse, signal: speed/speed, ref: timeline/speed_ref, window: [2.2s, 4s], max: 1.0}
  - {name: command within supply, kind: bounds, signal: pid/u, min: -12, max: 12}

outputs:
  plots: [motor/omega, pid/u]
  record: [speed/speed, pid/u, timeline/speed_ref]   # the checked signals: smaller recordings, faster runs

sweep:
  params:
    rig.nodes.pid.params.kp: [0.4, 0.8, 1.6]
    rig.nodes.pid.params.ki: [6.0, 12.0]
  mode: cross          # every combination (zip: the i-th values together)
  seeds: 3             # runs per combination, each with a seed derived from `seed:` and the point
  metric: tracks the ruckig profile
