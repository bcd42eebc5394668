name: odometry_square
description: >
  Lu et al. 2021 section 3.2.4, Table A-4: a counter-clockwise square of side 1.8 m on the 2.4 m x 2.4 m
  floating platform (tilted up to 5 deg and heaved), turning 90 deg in place at each corner: P0 (0, 0,
  0 deg) -> P1 (1.8, 0, 90) -> P2 (1.8, 1.8, 180) -> P3 (0, 1.8, 270) -> P0' (0, 0, 360).
seed: 1
duration: 33s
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
        parameters: {L_1: 0.1499247, L_2: 0.1499247, L_3: 0.1499247, L_4: 0.1499247, wave_tilt: 0.0873, wave_heave: 0.02, wave_freq: 0.3, wave_seed: 4}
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
    - {name: vive, type: odometry.vive, period: 5ms, offset: 1ms, process: host, params: {platform: true}}
    - {name: error, type: odometry.error, period: 5ms, offset: 2ms, process: host, params: {delay: 5ms}}
    - {name: gyro_error, type: odometry.error, period: 5ms, offset: 2ms, process: host, params: {delay: 5ms}}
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
signals:
  v_forward: {initial: 0, unit: m/s}
  v_left: {initial: 0, unit: m/s}
  yaw_rate: {initial: 0, unit: rad/s}
timeline:
  - {at: 0.5s, set: {v_forward: 0.5}}
  - {at: 4.1s, set: {v_forward: 0}}
  - {at: 4.3s, set: {yaw_rate: 0.39269908169872414}}
  - {at: 8.3s, set: {yaw_rate: 0}}
  - {at: 8.5s, set: {v_forward: 0.5}}
  - {at: 12.1s, set: {v_forward: 0}}
  - {at: 12.3s, set: {yaw_rate: 0.39269908169872414}}
  - {at: 16.3s, set: {yaw_rate: 0}}
  - {at: 16.5s, set: {v_forward: 0.5}}
  - {at: 20.1s, set: {v_forward: 0}}
  - {at: 20.3s, set: {yaw_rate: 0.39269908169872414}}
  - {at: 24.3s, set: {yaw_rate: 0}}
  - {at: 24.5s, set: {v_forward: 0.5}}
  - {at: 28.1s, set: {v_forward: 0}}
  - {at: 28.3s, set: {yaw_rate: 0.39269908169872414}}
  - {at: 32.3s, set: {yaw_rate: 0}}
checks:
  - {name: the chassis closes the square, kind: bounds, signal: deck/x_rel, min: -1.0e-6, max: 1.0e-6, window: [32.5s, 33s]}
  # The closure averaged over the last 0.5 s at rest (100 samples), not their maximum: VIVE's white noise
  # (0.707 mm per axis per sample, two trackers of 0.5 mm) put up to 0.2 cm on the maximum, so the paper's
  # one 1.6 cm failed 3 of seeds 1-50 (docs/seeds.md). The error budget's closure (the noise-free run) is
  # 1.277 cm; VIVE's origin sample biases it by 0.707 mm (one sigma), the average's white part by 0.07 mm:
  # 1.6 cm is 4.5 sigma above the budget, so a seed fails it with probability 3e-6.
  - {name: closure within Table A-4's 1.6 cm, kind: steady_state_error, signal: error/distance, target: 0, max: 0.016, average: 0.5s, window: [32.5s, 33s]}
  - {name: closure heading within Table A-4's 1.42 deg, kind: bounds, signal: error/heading, min: -0.02478, max: 0.02478, window: [32.5s, 33s]}
outputs:
  # the plant's truth, the counts on CAN, every estimate and error (not the frames' other fields)
  record: [timeline/*, deck/*, drive/*, encoders/stats, host/Wheel*.Count, host/stats, odometer/*,
           gyro_odometer/*, ekf/x, ekf/y, ekf/psi, ekf/omega, vive/*, error/*, gyro_error/*, ekf_error/*, '*/log']
  plots: [odometer/x, odometer/y, vive/x, vive/y, error/distance, error/heading]
