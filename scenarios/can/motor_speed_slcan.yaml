# motor_speed_pid through a USB-CAN adapter, in real time: hil's CAN bridge opens python-can's `slcan`
# interface on a serial line, as with a CANable or a CANUSB (`channel: /dev/ttyACM0@115200`). Without
# hardware, the emulated SLCAN adapter (`can.slcan_adapter`) sits on the other end of a pseudo-terminal pair
# and bridges the frames to the emulated bus where the motor ECU lives:
#   socat -d -d pty,raw,echo=0 pty,raw,echo=0        # prints two paths, e.g. /dev/pts/3 and /dev/pts/4
#   hil run scenarios/can/motor_speed_slcan.yaml --set rig.nodes.adapter.params.serve=/dev/pts/3 \
#       --set rig.devices.can0.channel=/dev/pts/4@115200
# For a real adapter and ECU: set can0's channel to the adapter's port (drop sleep_after_open: an Arduino-based
# adapter resets when its port opens) and remove the `motor_bus` device and the `adapter` and `motor` nodes.
name: motor_speed_slcan
description: Speed PID over CAN through an SLCAN adapter (python-can slcan on a tty, an emulated LAWICEL adapter), real time.
seed: 1
duration: 4s
clock: realtime
rig:
  devices:
    can0: {can: slcan, channel: "/dev/pts/4@115200", bitrate: 500000, options: {sleep_after_open: 0}}
    motor_bus: {can: emulated, bitrate: 500000}   # the bus behind the emulated adapter
  nodes:
    - name: adapter        # the emulated USB-CAN adapter: LAWICEL on the tty <-> frames on motor_bus
      type: can.slcan_adapter
      emulates: motor_bus
      period: 1ms
      params: {device: motor_bus, serve: /dev/pts/3}
    - name: motor          # the emulated ECU, as in motor_speed_pid
      type: can.motor_encoder
      emulates: motor_bus
      period: 1ms
      params: {device: motor_bus, noise_counts: 0.5, slip: 0.001}
    - name: bridge         # the driver, on the adapter: DBC signals <-> hil ports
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
  - bridge/EncoderFeedback.stamp -> speed/stamp     # the adapter's receive time of each frame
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
  plots: [motor/omega, speed/speed, pid/u]
