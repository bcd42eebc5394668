# The vertical slice with a noisy encoder (3 counts of noise) and a Kalman filter for the speed: a
# constant-velocity model on the wrapping encoder count (kf) instead of differencing the counts.
# encoder.speed runs beside it on the same counts, out of the loop, so the report shows both against the
# motor's true speed.
#
# The tuning, from the model's actual noise. R: the ECU reads floor(angle) + round(3 z), z ~ N(0, 1): the
# rounded Gaussian has variance 3^2 + 1/12 (Sheppard), the floor a uniform quantisation error of 1/12 more
# while the shaft turns (26-52 counts per 1 ms step at 10-20 rad/s): R = 9 + 1/6 = 9.1667 counts^2.
# q: nothing in the plant is white acceleration; the shaft's acceleration is the loop's own response to the
# steps and to the noise fed back through the filter, so q is the density at which the filter is
# consistent over many runs (Bar-Shalom's Monte Carlo test): q = 50 gave a pooled NIS of 0.935 on seeds
# 1-10 (the filter ~7 % over-conservative), q = 30 gives 0.998 there and 0.988 over seeds 1-50, every
# run in 0.944-1.041 (q = 20: 1.07). 0.988 is just below the pooled test's 99.9 % interval over seeds 1-50
# ([0.9878, 1.0123], 145,050 terms: `hil run --seeds 50` failed it); between the two, q = 28.5 gives 0.9949,
# inside it (docs/seeds.md).
#
# The NIS check of one run is a test at a stated confidence: at 95 % it rejects a consistent filter on one
# seed in twenty by construction, and the innovations of a filter driving its own loop are correlated, so
# one run's NIS spreads more than its chi-square says (0.954-1.041 on seeds 1-10 at q = 30). It is stated
# at 99.9 % (1 - 5 %/50: a consistent filter passes all of seeds 1-50 with 95 % probability, Bonferroni).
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
        q: 28.5                    # white angular acceleration [rad^2/s^3]: consistent over seeds (above)
        R: {count: 9.1667}         # 3^2 + 1/12 + 1/12 counts^2 (above)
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
  - {name: kf innovations (NIS), kind: nis, signal: kf/innovation_count, window: [0.1s, 3s], confidence: 99.9%}
outputs:
  plots: [kf/speed, speed/speed, motor/omega]
