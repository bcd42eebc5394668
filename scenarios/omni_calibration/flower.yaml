# The flower-shaped calibration runs of Palacín, Rubies, Clotet 2022 (digest shared/papers/odometry.md, Part B):
# the 36 Table A1 trajectories x 10 repetitions from the same start pose, as the paper ran them.
#   hil sweep scenarios/omni_calibration/flower.yaml --out runs/flower      # 360 runs, recorded
#   hil calibrate runs/flower                                              # Table B-4 / B-6, ours
# One run: the planner commands (v, alpha, omega) for 1 m as nominal wheel speeds; the base (the omni_base FMU)
# moves by its TRUE kinematics, planted below; three 14-bit wheel encoders answer the odometry host's SYNC on
# CAN (one frame per wheel); the odometry integrates the counts with the NOMINAL kinematics (Eq. 4, T = 10 ms);
# a SLAM-like reference samples the true pose every 200-300 ms with noise.
name: omni_flower
description: One flower-shaped calibration trajectory of the three-wheeled omni base; the sweep runs all 36 x 10.
seed: 2022
duration: 3.3s      # 0.1 s still, 2.857 s moving, then still until a reference sample after the stop

rig:
  devices:
    can0: {can: emulated, bitrate: 500000}
    # can0: {can: socketcan, channel: can0, bitrate: 500000}   # the robot's own encoders: this one line
  nodes:
    - name: planner
      type: omni.flower
      period: 10ms
      params: {trajectory: G4}
    - name: base
      type: fmu
      period: 10ms
      params:
        fmu: omni_base
        # The planted ("true") kinematics: the paper's own calibrated parameters (Table B-5), all inside the
        # calibration bounds (Eq. 16), so a calibration can recover them. Nominal: 0.195 m, 0.148 m, 60/180/300 deg.
        parameters:
          L_a: 0.218643
          L_b: 0.215735
          L_c: 0.216287
          r_a: 0.155068
          r_b: 0.151534
          r_c: 0.152728
          delta_a: 1.0426544592             # 59.7397 deg
          delta_b: 3.1360425066             # 179.6820 deg
          delta_c: 5.2634505118             # 301.5735 deg
    - name: encoders                  # the emulated device: 16,384 counts/rev, sampled on SYNC
      type: can.wheel_encoders
      emulates: can0
      period: 10ms
      params: {device: can0, wheels: 3, input: angle, sample_clock: sync}
    - name: host                      # the odometry host's CAN driver: sends SYNC every 10 ms, decodes Wheel1..3
      type: can.bridge
      period: 10ms
      params: {device: can0, dbc: wheel_encoders, node: OdometryHost, rx: [Wheel1, Wheel2, Wheel3]}
    - name: odom
      type: omni.odometry
      period: 10ms
      params: {counts_per_rev: 16384}  # nominal kinematics (the robot before calibration)
    - name: truth
      type: ground_truth.pose
      period: 10ms
      # The residual of the paper's calibrated runs (Table B-6: RMS 0.013 m, 0.86 deg; max/RMS and final/RMS
      # ratios those of white noise) read as the reference's noise: 0.013 / sqrt(2) per axis, 0.86 deg.
      params: {interval: [200ms, 300ms], xy_std: 0.0092, psi_std: 0.0150}

wiring:
  - planner/omega_a -> base/omega_a
  - planner/omega_b -> base/omega_b
  - planner/omega_c -> base/omega_c
  - base/phi_a -> encoders/phi_1
  - base/phi_b -> encoders/phi_2
  - base/phi_c -> encoders/phi_3
  - host/Wheel1.Count -> odom/a
  - host/Wheel2.Count -> odom/b
  - host/Wheel3.Count -> odom/c
  - base/x -> truth/x
  - base/y -> truth/y
  - base/psi -> truth/psi

checks:
  # Sanity of each run, not the calibration (that is `hil calibrate`'s): the uncalibrated odometry stays
  # within the paper's class of error (Table B-6: max 0.076 m on average) of the true path. The odometry
  # is 30 ms behind the plant (the SYNC, the encoders' answer, the bridge, each a 10 ms step), hence the delay.
  - {name: odometry x near the true path, kind: rmse, signal: odom/pose.x, ref: base/x, delay: 30ms, max: 0.15}
  - {name: odometry y near the true path, kind: rmse, signal: odom/pose.y, ref: base/y, delay: 30ms, max: 0.15}

outputs:
  plots: []
  record: [odom/pose, odom/wheels, truth/pose, base/x, base/y, base/psi, planner/omega_a]

sweep:
  params:
    rig.nodes.planner.params.trajectory: [R1, R2, R3, R4, R5, R6, R7, R8, R9, R10, R11, R12,
                                          G1, G2, G3, G4, G5, G6, G7, G8, G9, G10, G11, G12,
                                          B1, B2, B3, B4, B5, B6, B7, B8, B9, B10, B11, B12]
  seeds: 10            # repetitions per trajectory (the reference's noise differs); calibrate: 5 train, 5 validate
  metric: odometry x near the true path
