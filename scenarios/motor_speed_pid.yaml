# The vertical slice: a speed PID closes the loop over CAN around an emulated DC motor with a quadrature
# encoder. Swap the emulated motor for a real one by changing the `can0` device line.
name: motor_speed_pid
description: Speed PID over CAN (DBC via cantools) on an emulated motor+encoder, speed steps and a ruckig profile.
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

# The limits, and why they hold on every seed (hil run --seeds 50: seeds 1-50 all pass, 2 workers):
# - The PI loop settles each 10 rad/s step into its 5 % band (0.5 rad/s) in about 0.16 s (seeds 1-50: p95
#   0.164 s, worst 0.170 s). 0.4 s is the requirement this slice demonstrates, 2.4x the worst seed's: room
#   for a real motor's spread, not for a loop detuned by half.
# - The measured speed carries about 0.11 rad/s of noise (encoder quantisation through the 2 ms filter),
#   with rare samples 4-5 sigma out. The step checks therefore read the speed's 20 ms centred median (the
#   checks' default `filter`), which no single sample moves: on the raw samples seed 5 "settles" 10->20 at
#   0.856 s because of one sample out of the band at 2.055 s, and the last raw sample of seeds 29 and 32
#   is more than 0.3 rad/s off (--set 'checks.settles 10->20 rad/s.filter=none' and so on shows it).
# - Steady state within 0.3 rad/s (1.5 %) on that median: worst 0.063 rad/s over seeds 1-50.
checks:
  - {name: settles 0->10 rad/s, kind: settling_time, signal: speed/speed, ref: timeline/speed_ref, window: [0.2s, 1.199s], tolerance: "5%", max: 0.4s}
  - {name: overshoot 0->10 rad/s, kind: overshoot, signal: speed/speed, ref: timeline/speed_ref, window: [0.2s, 1.199s], max: "15%"}
  - {name: settles 10->20 rad/s, kind: settling_time, signal: speed/speed, ref: timeline/speed_ref, window: [1.2s, 2.199s], tolerance: "5%", max: 0.4s}
  - {name: steady state at 20 rad/s, kind: steady_state_error, signal: speed/speed, ref: timeline/speed_ref, window: [1.2s, 2.199s], max: 0.3}
  - {name: tracks the ruckig profile, kind: rmse, signal: speed/speed, ref: timeline/speed_ref, window: [2.2s, 4s], max: 1.0}
  - {name: command within supply, kind: bounds, signal: pid/u, min: -12, max: 12}

outputs:
  plots: [motor/omega, pid/u]
