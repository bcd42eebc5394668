name: odometry_straight_x
description: >
  Lu et al. 2021 (Appl. Sci. 11, 11340) section 3.2.1, Table A-1: the four-orthogonal-wheel
  odometer on the hand-disturbed 5.4 m x 1.3 m platform (its wheels locked: tilted up to 5 deg and heaved,
  not moved), the Mecanum chassis moving 5 m along X four times (there and back). Encoders on CAN
  (SYNC at 200 Hz), VIVE ground truth and the gyro baseline beside it. Injected: the error budget the
  digest derives from Tables A-1 to A-3 (A5): radius errors eps of wheels 2 and 4 = 0.0022, L 0.0502 % short.
  Every leg must read exactly (1 + eps) x 5 m.
seed: 1
duration: 22.5s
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
        parameters: {L_1: 0.1499247, L_2: 0.1499247, L_3: 0.1499247, L_4: 0.1499247, wave_tilt: 0.0873, wave_heave: 0.02, wave_freq: 0.3, wave_seed: 1}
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
  - {at: 0.5s, set: {v_forward: 1}}
  - {at: 5.5s, set: {v_forward: 0}}
  - {at: 6s, set: {v_forward: -1}}
  - {at: 11s, set: {v_forward: 0}}
  - {at: 11.5s, set: {v_forward: 1}}
  - {at: 16.5s, set: {v_forward: 0}}
  - {at: 17s, set: {v_forward: -1}}
  - {at: 22s, set: {v_forward: 0}}
checks:
  # the odometer reads every distance (1 + eps) times the rolled one: 5 m eps per leg, to the count
  - {name: legs read (1 + eps) x the distance rolled, kind: rmse, signal: odometer/x, ref: deck/x_rel, ref_scale: 1.0022, delay: 6ms, max: 3.0e-5}
  - {name: leg 1 ends at 5 m, kind: bounds, signal: deck/x_rel, min: 4.999999, max: 5.000001, window: [5.6s, 5.9s]}
  - {name: leg 1 error 5 m eps (Table A-1 worst row 1.1 cm), kind: bounds, signal: odometer/x, min: 5.01097, max: 5.01103, window: [5.6s, 5.9s]}
  - {name: sideways drift under 2 mm, kind: bounds, signal: odometer/y, min: -0.002, max: 0.002}
outputs:
  # the plant's truth, the counts on CAN, every estimate and error (not the frames' other fields)
  record: [timeline/*, deck/*, drive/*, encoders/stats, host/Wheel*.Count, host/stats, odometer/*,
           gyro_odometer/*, ekf/x, ekf/y, ekf/psi, ekf/omega, vive/*, error/*, gyro_error/*, ekf_error/*, '*/log']
  plots: [odometer/x, vive/x, gyro_odometer/x, gyro_odometer/y, error/distance]
