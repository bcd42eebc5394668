# The vertical slice with a noisy encoder (3 counts of noise) and a Kalman filter for the speed: a
# constant-velocity model on the wrapping encoder count (kf, R = 3^2 + 1/12 counts^2 for the noise and the
# quantisation) instead of differencing the counts. encoder.speed runs beside it on the same counts, out
# of the loop, so the report shows both against the motor's true speed.
name: motor_speed_kf
description: Speed PID over CAN on a noisy encoder, the speed from a Kalman filter (constant velocity on counts), against encoder.speed.
seed: 1
duration: 3s

rig:
  devices:
    can0: {can: emulated, bitrate: 500000}
  nodes:
    - {name: motor, type: can.motor_encoder, emulates: can0, period: 1ms, params: {device: can0, noise_counts: 3}}
    - {name: bridge, type: can.bridge, period: 1ms, params: {device: can0, dbc: motor, node: ControllerECU}}
    - name: kf
      type: kf
      period: 1ms
      params:
        model: constant_velocity
        model_params: {counts_per_rev: 16384, states: [angle, speed]}
        q: 50.0                    # white angular acceleration [rad^2/s^3]: covers the PID's steps
        R: {count: 9.0833}
        P0: {angle: 10.0, speed: 1.0}
    - {name: speed, type: encoder.speed, period: 1ms, params: {counts_per_rev: 16384, filter_tau: 2ms}}
    - {name: pid, type: pid, period: 1ms, params: {kp: 0.8, ki: 12.0, u_min: -12, u_max: 12}}

wiring:
  - bridge/EncoderFeedback.Count -> kf/count
  - bridge/EncoderFeedback.Count -> speed/count
  - kf/speed -> pid/measurement
  - timeline/speed_ref -> pid/setpoint
  - pid/u -> bridge/MotorCommand.Voltage

signals:
  speed_ref: {initial: 0, unit: rad/s}

timeline:
  - {at: 0.2s, set: {speed_ref: 10}}
  - {at: 1.2s, set: {speed_ref: 20}}

checks:
  - {name: settles 0->10 rad/s, kind: settling_time, signal: motor/omega, ref: timeline/speed_ref, window: [0.2s, 1.199s], tolerance: "5%", max: 0.4s}
  - {name: settles 10->20 rad/s, kind: settling_time, signal: motor/omega, ref: timeline/speed_ref, window: [1.2s, 3s], tolerance: "5%", max: 0.4s}
  - {name: kf speed error, kind: rmse, signal: kf/speed, ref: motor/omega, window: [0.1s, 3s], max: 0.5}
  - {name: encoder.speed error, kind: rmse, signal: speed/speed, ref: motor/omega, window: [0.1s, 3s]}
  - {name: kf innovations (NIS), kind: nis, signal: kf/innovation_count, window: [0.1s, 3s]}
outputs:
  plots: [kf/speed, speed/speed, motor/omega]
