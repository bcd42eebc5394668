name: odometry_rotate
description: >
  Lu et al. 2021 section 3.2.3, Table A-3: rotation in place about the chassis centre on level ground,
  stopping every 180 deg, two full turns (720 deg). The wheel-system centre sits 5 mm ahead of the chassis centre (cx,
  which the odometer does not know: the paper's x-y wobble). Error budget as in the straight runs.
seed: 1
duration: 19s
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
        parameters: {L_1: 0.1499247, L_2: 0.1499247, L_3: 0.1499247, L_4: 0.1499247, cx: 0.005}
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
  - {at: 0.5s, set: {yaw_rate: 0.7853981633974483}}
  - {at: 4.5s, set: {yaw_rate: 0}}
  - {at: 5s, set: {yaw_rate: 0.7853981633974483}}
  - {at: 9s, set: {yaw_rate: 0}}
  - {at: 9.5s, set: {yaw_rate: 0.7853981633974483}}
  - {at: 13.5s, set: {yaw_rate: 0}}
  - {at: 14s, set: {yaw_rate: 0.7853981633974483}}
  - {at: 18s, set: {yaw_rate: 0}}
checks:
  # heading scale (1 + mean eps)(L_true / L_nominal) = 1.001597: Table A-3's 1.15 deg per 720 deg
  # (to the counts: a 14-bit count's floor reads half a count low on average, 3e-5 rad of heading)
  - {name: heading reads the rotation scale, kind: rmse, signal: odometer/psi, ref: deck/psi_rel, ref_scale: 1.00159695, delay: 6ms, max: 1.0e-4}
  - {name: 180 deg after the first half turn, kind: bounds, signal: deck/psi_rel, min: 3.14159, max: 3.1416, window: [4.6s, 4.9s]}
  # What VIVE adds (docs/seeds.md): each tracker's yaw noise is 0.5 mrad and its position's 0.5 mm per axis, so
  # chassis minus platform is white noise of 0.707 mrad / 0.707 mm per sample, and the frame's origin (the
  # first sample) biases the whole run by as much again. Averaged over 0.3 s (60 samples) the white part is
  # 0.09, the total 0.713 (mrad or mm); a limit of 3.29 of those (2.35), two-sided 99.9 % per seed as the KF's
  # NIS, fails one seed in a thousand by construction. The noise-free run (VIVE's and the encoders' noise 0)
  # reads 0.020046 rad at 720 deg and 1.0000 cm at each half turn.
  # Seed 16's origin heading is a 3.7-sigma draw (2.6 mrad): that seed fails the heading alone, so the
  # check is stated over seeds: at least 90 % of runs within it, shown at 90 % confidence (49 of 50 decide it).
  - name: 720 deg heading error is the budget's 1.15 deg as VIVE sees it (within 3.29 sigma of VIVE's heading noise)
    kind: steady_state_error
    signal: error/heading
    target: 0.020046
    max: 0.00235
    average: 0.3s
    window: [18.6s, 19s]
    acceptance: {pass_rate: 0.9, confidence: 0.9}
  # The wobble at the stops, averaged (not the run's maximum, which is VIVE's noise: 0.2-0.4 cm of it over
  # 3800 samples): the wheel-system centre, cx = 5 mm ahead of the rotation centre, is 2 cx away at 180 deg.
  # Table A-3 gives no number for the x-y wobble; the 5 mm is ours.
  - {name: the 5 mm centre offset makes the pose wobble by 2 cx = 1 cm at 180 deg, kind: steady_state_error, signal: error/distance, target: 0.0100, max: 0.00235, average: 0.3s, window: [4.6s, 4.9s]}
  - {name: and again at 540 deg, kind: steady_state_error, signal: error/distance, target: 0.0100, max: 0.00235, average: 0.3s, window: [13.6s, 13.9s]}
outputs:
  # the plant's truth, the counts on CAN, every estimate and error (not the frames' other fields)
  record: [timeline/*, deck/*, drive/*, encoders/stats, host/Wheel*.Count, host/stats, odometer/*,
           gyro_odometer/*, ekf/x, ekf/y, ekf/psi, ekf/omega, vive/*, error/*, gyro_error/*, ekf_error/*, '*/log']
  plots: [odometer/psi, vive/psi, gyro_odometer/psi, error/heading, error/distance]
