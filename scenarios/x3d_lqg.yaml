name: x3d_lqg
description: >
  LQG hover control of the X3D over MAVLink: the LQR of x3d_step_lqr fed by a Kalman filter (kf,
  x3d_translational model) instead of the raw telemetry. The filter predicts with the accelerometer
  (HIGHRES_IMU at 100 Hz, white noise 0.2 m/s² in the FMU) rotated by the attitude, and corrects with the
  local position, which reaches it with 5 cm of white noise (a noise fault on the link). 1 m steps on x
  (north), y (east) and z (up), in the driver's NED frame; NEES against the emulator's ground truth and NIS
  of the position updates decide whether the filter is consistent.
seed: 3
duration: 20s
rig:
  devices:
    x3d: {mavlink: emulated}
  nodes:
    - name: x3d
      type: mavlink.x3d
      emulates: x3d
      period: 5ms
      params:
        device: x3d
        fmu_params: {accel_noise_std: 0.2}
        rates: {HIGHRES_IMU: 100, ATTITUDE: 100, LOCAL_POSITION_NED: 50}
        truth_period: 10ms
    - name: fc
      type: mavlink.vehicle
      period: 10ms
      params: {device: x3d, takeoff_altitude: 1.0, fail_on_command_error: true, setpoint_period: 10ms}
    - name: kf
      type: kf
      period: 10ms
      params:
        model: x3d_translational
        # the IMU noise of the FMU (0.2 m/s^2 a sample: the telemetry's ax, ay read 0.199) and no white
        # acceleration beyond it. What a held IMU sample misses within a 10 ms step is below what 50 seeds
        # resolve: pooled NEES over seeds 1-50, each with its own IMU noise (docs/seeds.md), accel_psd
        # 0 -> 5.956 of 6, 2e-5 -> 5.820, 5e-5 -> 5.638, against [5.813, 6.190] at 95 %: 0, the one near the
        # middle (2e-5 is on the edge). (Before the FMU's seed followed the run, every seed drew seed 1's
        # IMU noise and that one sequence asked for 5e-5.)
        model_params: {frame: ned, accel_noise_std: 0.2, accel_psd: 0.0}
        R: {position: 0.0025}          # (5 cm)^2, the noise fault below
        P0: 0.01
    - name: lqr
      type: lqr
      period: 10ms
      params: {frame: ned, q: [4, 4, 4, 1, 1, 1, 1, 1, 1], r: [1, 1, 1, 1]}
wiring:
  - fc/ax -> kf/ax
  - fc/ay -> kf/ay
  - fc/az -> kf/az
  - fc/roll -> kf/roll
  - fc/pitch -> kf/pitch
  - fc/yaw -> kf/yaw
  - fc/x -> kf/pos_x
  - fc/y -> kf/pos_y
  - fc/z -> kf/pos_z
  - kf/x -> lqr/x
  - kf/y -> lqr/y
  - kf/z -> lqr/z
  - kf/vx -> lqr/vx
  - kf/vy -> lqr/vy
  - kf/vz -> lqr/vz
  - fc/roll -> lqr/roll
  - fc/pitch -> lqr/pitch
  - fc/yaw -> lqr/yaw
  - timeline/x_ref -> lqr/x_ref
  - timeline/y_ref -> lqr/y_ref
  - timeline/z_ref -> lqr/z_ref
  - timeline/yaw_ref -> lqr/yaw_ref
  - lqr/p_cmd -> fc/p_sp
  - lqr/q_cmd -> fc/q_sp
  - lqr/r_cmd -> fc/r_sp
  - lqr/thrust_norm -> fc/thrust_sp
signals:
  x_ref: {initial: 0.0, unit: m}
  y_ref: {initial: 0.0, unit: m}
  z_ref: {initial: -1.0, unit: m}
  yaw_ref: {initial: 1.5707963267948966, unit: rad}   # NED yaw of the FMU's initial heading (east)
timeline_period: 10ms
timeline:
  - {at: 0s, fault: {on: kf/pos_x, kind: noise, std: 0.05}}
  - {at: 0s, fault: {on: kf/pos_y, kind: noise, std: 0.05}}
  - {at: 0s, fault: {on: kf/pos_z, kind: noise, std: 0.05}}
  - {at: 0.5s, param: {fc.arm: true}}
  - {at: 0.6s, param: {fc.takeoff: true}}
  - {at: 4s, param: {fc.mode: offboard}}
  - {at: 5s, set: {x_ref: 1.0}}
  - {at: 10s, set: {y_ref: 1.0}}
  - {at: 15s, set: {z_ref: -2.0}}
checks:
  - {name: link up, kind: bounds, signal: fc/link_ok, min: 1}
  - {kind: settling_time, signal: fc/x, ref: timeline/x_ref, window: [5s, 10s], tolerance: "5%", max: 4s}
  - {kind: overshoot, signal: fc/x, target: 1.0, window: [5s, 10s], max: "10%"}
  - {kind: settling_time, signal: fc/y, ref: timeline/y_ref, window: [10s, 15s], tolerance: "5%", max: 4s}
  - {kind: overshoot, signal: fc/y, target: 1.0, window: [10s, 15s], max: "10%"}
  # z: the vehicle holds what the filter estimates, so it wanders by the estimate's error (P: ~1 cm of the
  # 5 cm position noise; the z overshoot in [15 s, 20 s] is 1.8 % on average, 3.7 % at p95, 5.4 % at worst
  # over seeds 1-50). The 5 % band is the tail of that wander (worst seed 33: settled in 3.39 s of the 4 s;
  # with seed 1's IMU noise on every seed, seed 48 left it at 19.2 s, the truth too, so a longer median does
  # not move it: fc/z is the telemetry, without the noise). Stated over seeds: >= 90 % of runs settle.
  - {kind: settling_time, signal: fc/z, ref: timeline/z_ref, window: [15s, 20s], tolerance: "5%", max: 4s,
     acceptance: {pass_rate: 0.9, confidence: 0.9}}
  - {kind: overshoot, signal: fc/z, target: -2.0, window: [15s, 20s], max: "10%"}
  # The filter: its errors against the emulator's ground truth (ENU, mapped to NED; the telemetry reaches
  # the filter 20 ms after the vehicle's step), and its position innovations.
  - name: filter consistent (NEES)
    kind: nees
    signal: kf/estimate
    truth:
      x: x3d/y_enu
      y: x3d/x_enu
      z: {signal: x3d/z_enu, scale: -1}
      vx: x3d/vy_enu
      vy: x3d/vx_enu
      vz: {signal: x3d/vz_enu, scale: -1}
    delay: 20ms
    spacing: 500ms
    window: [1s, 20s]
  - {name: filter consistent (NIS), kind: nis, signal: kf/innovation_position, window: [1s, 20s]}
  - {name: true altitude, kind: within, signal: x3d/z_enu, target: 2.0, tolerance: 0.05, by: 19s,
     acceptance: {pass_rate: 0.9, confidence: 0.9}}   # the same wander, on the truth (worst: 18.36 s, seed 33)
outputs:
  plots: [fc/x, kf/x, kf/vz, lqr/thrust]
