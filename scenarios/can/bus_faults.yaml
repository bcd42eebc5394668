# The speed slice on a 1 Mbit/s emulated bus with faults: a seeded bit-error rate all along, the bridge's
# transmissions corrupted for 1 ms (ISO fault confinement: error-passive at the 16th error, bus-off at the
# 32nd, back after 128 x 11 bit times), and a babbling node that holds the bus for 20 ms. The loop rides
# through; the bridge publishes every state change (bridge/bus_state) and the bus load (bridge/stats).
name: can_bus_faults
description: Speed PID over a faulty emulated CAN bus (bit errors, bus-off and recovery, a babbling idiot).
seed: 7
duration: 1.2s

rig:
  devices:
    can0:
      can: emulated
      bitrate: 1000000
      logs: [log, asc, blf]
      faults:
        - {kind: bit_errors, rate: 1.0e-5}                                   # the whole run, every sender
        - {kind: bit_errors, rate: 1.0, node: bridge, at: 0.6s, until: 0.601s}  # the bridge's transceiver fails
        - {kind: babbling, id: 0x010, at: 1.0s, until: 1.02s}                 # a babbling idiot at high priority
  nodes:
    - {name: motor, type: can.motor_encoder, emulates: can0, period: 1ms, params: {device: can0, noise_counts: 0.5}}
    - {name: bridge, type: can.bridge, period: 1ms, params: {device: can0, dbc: motor, node: ControllerECU, stats_period: 10ms}}
    - {name: speed, type: encoder.speed, period: 1ms, params: {counts_per_rev: 16384, filter_tau: 2ms, stamped: true}}
    - {name: pid, type: pid, period: 1ms, params: {kp: 0.8, ki: 12.0, u_min: -12, u_max: 12}}

wiring:
  - bridge/EncoderFeedback.Count -> speed/count
  - bridge/EncoderFeedback.stamp -> speed/stamp
  - speed/speed -> pid/measurement
  - timeline/speed_ref -> pid/setpoint
  - pid/u -> bridge/MotorCommand.Voltage

signals:
  speed_ref: {initial: 0, unit: rad/s}

timeline:
  - {at: 0.1s, set: {speed_ref: 10}}

checks:
  - {name: holds 10 rad/s through the faults, kind: steady_state_error, signal: speed/speed, ref: timeline/speed_ref, window: [0.4s, 1.2s], max: 0.5}
  - {name: bus load outside the babbling below 30 %, kind: bounds, signal: bridge/stats.fields.bus_load, window: [0.05s, 0.99s], max: 0.3}
  - {name: command within supply, kind: bounds, signal: pid/u, min: -12, max: 12}

outputs:
  plots: [speed/speed, bridge/stats.fields.bus_load]
