name: odometry_floating_deck
description: >
  Lu et al. 2021 section 3.4 (Figs. 31-34): the 2.4 m x 2.4 m platform on free universal wheels, dragged
  around, turned and shaken by two people (the FMU's deck motion: roll and pitch up to 5 deg each, heave
  2 cm as in the straight runs, plus 0.4 m shifts and 0.5 rad turns, 0.2-0.55 Hz) while the chassis drives an irregular circle on it. Ground
  truth: the chassis tracker in the platform tracker's frame (A2.3). The paper: maximum error 2.43 cm,
  RMSE 1.51 cm; the gyro baseline (the gyro reads the world's yaw, not the platform's) unpredictable.
seed: 1
duration: 42s
rig:
  devices:
    can0: {can: emulated}
  nodes:
    # the plant side: the chassis on its deck, the operator's drive, the four encoders on CAN
    - name: deck
      type: fmu
      period: 5ms
      process: plant
      params:
        fmu: odometer_deck
        outputs: [phi_1, phi_2, phi_3, phi_4, x_rel, y_rel, psi_rel, x_w, y_w, psi_w, gyro_z, deck_x, deck_y,
                  deck_psi, deck_roll, deck_pitch, slope, contact]
        # true L = 0.15 m (1 - 0.0502 %): with the radius errors below, Table A-3's rotation scale 1 + 1.15/720 (A5)
        parameters: {L_1: 0.1499247, L_2: 0.1499247, L_3: 0.1499247, L_4: 0.1499247, x_start: 1.2, y_start: 0.6, wave_tilt: 0.0873, wave_heave: 0.02, wave_shift: 0.4, wave_yaw: 0.5, wave_freq: 0.2, wave_seed: 7}
    - {name: drive, type: holonomic.drive, period: 5ms, process: plant}
    - name: encoders
      type: can.wheel_encoders
      emulates: can0
      period: 5ms
      offset: 1ms
      process: plant
      # radius errors eps (R_nominal = R_true (1 + eps)): Table A-1's 1.1 cm and A-2's 1.0 cm per 5 m (A5)
      params: {device: can0, radius_error: [0.0020, 0.0022, 0.0020, 0.0022], noise_counts: 0.5}
    # the odometry computer: SYNC at 200 Hz, the odometer, the gyro baseline; VIVE ground truth.
    # One SYNC at t0 -> the encoders sample at t0 and answer at t0 + 1 ms -> the host decodes at t0 + 5 ms ->
    # the odometer's pose of t0 at t0 + 6 ms; VIVE's of t0 at t0 + 1 ms (the error nodes' delay: 5 ms)
    - {name: host, type: can.bridge, period: 5ms, process: host, params: {device: can0, dbc: wheel_encoders, node: OdometryHost}}
    - {name: odometer, type: odometry.wheels, period: 5ms, offset: 1ms, process: host}
    - {name: gyro_odometer, type: odometry.gyro_baseline, period: 5ms, offset: 1ms, process: host}
    - name: ekf
      type: ekf
      period: 5ms
      offset: 2ms
      process: host
      params:
        model: planar_odometry
        model_params: {drive: omni, speed_noise_std: 0.01, yaw_accel_psd: 1.0}
        R: {gyro: 1.0e-4, odom_omega: 1.0e-4}
        P0: 1.0e-6
    - {name: vive, type: odometry.vive, period: 5ms, offset: 1ms, process: host, params: {platform: true}}
    - {name: error, type: odometry.error, period: 5ms, offset: 2ms, process: host, params: {delay: 5ms}}
    - {name: gyro_error, type: odometry.error, period: 5ms, offset: 2ms, process: host, params: {delay: 5ms}}
    - {name: ekf_error, type: odometry.error, period: 5ms, offset: 3ms, process: host, params: {delay: 6ms}}
wiring:
  - timeline/v_forward -> drive/v_forward
  - timeline/v_left -> drive/v_left
  - timeline/yaw_rate -> drive/yaw_rate
  - deck/psi_rel -> drive/psi
  - drive/vx -> deck/vx
  - drive/vy -> deck/vy
  - drive/wz -> deck/wz
  - deck/phi_1 -> encoders/phi_1
  - deck/phi_2 -> encoders/phi_2
  - deck/phi_3 -> encoders/phi_3
  - deck/phi_4 -> encoders/phi_4
  - host/Wheel1.Count -> odometer/count_1
  - host/Wheel2.Count -> odometer/count_2
  - host/Wheel3.Count -> odometer/count_3
  - host/Wheel4.Count -> odometer/count_4
  - host/Wheel1.Count -> gyro_odometer/count_1
  - host/Wheel2.Count -> gyro_odometer/count_2
  - deck/gyro_z -> gyro_odometer/gyro
  - deck/x_w -> vive/x_w
  - deck/y_w -> vive/y_w
  - deck/psi_w -> vive/psi_w
  - deck/deck_x -> vive/deck_x
  - deck/deck_y -> vive/deck_y
  - deck/deck_psi -> vive/deck_psi
  - odometer/x -> error/x
  - odometer/y -> error/y
  - odometer/psi -> error/psi
  - vive/x -> error/x_ref
  - vive/y -> error/y_ref
  - vive/psi -> error/psi_ref
  - gyro_odometer/x -> gyro_error/x
  - gyro_odometer/y -> gyro_error/y
  - gyro_odometer/psi -> gyro_error/psi
  - vive/x -> gyro_error/x_ref
  - vive/y -> gyro_error/y_ref
  - vive/psi -> gyro_error/psi_ref
  - ekf/x -> ekf_error/x
  - ekf/y -> ekf_error/y
  - ekf/psi -> ekf_error/psi
  - vive/x -> ekf_error/x_ref
  - vive/y -> ekf_error/y_ref
  - vive/psi -> ekf_error/psi_ref
  - odometer/vx -> ekf/vx
  - odometer/vy -> ekf/vy
  - odometer/omega -> ekf/odom_omega
  - deck/gyro_z -> ekf/gyro
signals:
  v_forward: {initial: 0, unit: m/s}
  v_left: {initial: 0, unit: m/s}
  yaw_rate: {initial: 0, unit: rad/s}
timeline:
  - {at: 0.5s, ramp: {v_forward: 0.3}, over: 1s}
  - {at: 0.5s, ramp: {yaw_rate: 0.5}, over: 1.5s}
  - {at: 5.5s, ramp: {yaw_rate: 0.6}, over: 1.5s}
  - {at: 10.5s, ramp: {yaw_rate: 0.42}, over: 1.5s}
  - {at: 15.5s, ramp: {yaw_rate: 0.55}, over: 1.5s}
  - {at: 20.5s, ramp: {yaw_rate: 0.65}, over: 1.5s}
  - {at: 25.5s, ramp: {yaw_rate: 0.45}, over: 1.5s}
  - {at: 30.5s, ramp: {yaw_rate: 0.5}, over: 1.5s}
  - {at: 35.5s, ramp: {yaw_rate: 0.58}, over: 1.5s}
  - {at: 40.5s, ramp: {yaw_rate: 0, v_forward: 0}, over: 1s}
checks:
  - {name: the deck tilts up to 15 deg but keeps the wheels on it, kind: bounds, signal: deck/contact, min: 1}
  # The max error is the extreme of one 42 s run: over the deck's waves and the encoders' noise it spreads
  # far more than the paper's +-0.075 cm (2.15-2.88 cm, mean 2.43, at the shipped wave 7 over run seeds
  # 1-26; 2.56-2.85 cm on wave seeds 1-4 x run seeds 1-5), so the paper's single 2.43 cm cannot be a limit
  # every seed meets. The limit is the paper's own requirement, the "acceptable range (+-3 cm)" all its
  # errors fall in (Discussion, L618); ours against its 2.43 cm is the distribution over wave and run
  # seeds in `hil report odometry`.
  - {name: max error within the paper's acceptable 3 cm, kind: bounds, signal: error/max, max: 0.03}
  # The RMSE spreads 1.11-1.38 cm over seeds 1-26: a lower bound at 1.51 cm - 25 % failed 3 of them for an
  # odometer better than the paper's, which is no fault of it. Kept: not more than 25 % worse; the
  # comparison with 1.51 cm (ours below it) is the report's interval.
  - {name: RMSE at most 25 % above the paper's 1.51 cm, kind: bounds, signal: error/rms, max: 0.018875, window: [41.5s, 42s]}
  - {name: the gyro baseline is worse, kind: bounds, signal: gyro_error/rms, min: 0.018875, window: [41.5s, 42s]}
  - {name: the gyro-fused EKF is worse, kind: bounds, signal: ekf_error/rms, min: 0.018875, window: [41.5s, 42s]}
outputs:
  # the plant's truth, the counts on CAN, every estimate and error (not the frames' other fields)
  record: [timeline/*, deck/*, drive/*, encoders/stats, host/Wheel*.Count, host/stats, odometer/*,
           gyro_odometer/*, ekf/x, ekf/y, ekf/psi, ekf/omega, vive/*, error/*, gyro_error/*, ekf_error/*, '*/log']
  plots: [odometer/x, odometer/y, vive/x, vive/y, gyro_odometer/x, gyro_odometer/y, deck/deck_roll, deck/deck_pitch, error/distance, gyro_error/distance, ekf_error/distance]
