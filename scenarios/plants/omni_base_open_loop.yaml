name: omni_base_open_loop
description: >
  The omni_base plant FMU alone, open loop: equal wheel speeds (pure rotation about the centre), then the
  wheel speeds of a pure forward translation. Checks the inverse kinematics M^-1 of Palacin et al. 2022.
seed: 0
duration: 2.0s
rig:
  nodes:
    - {name: base, type: fmu, period: 1ms, params: {fmu: omni_base}}
wiring:
  - timeline/omega_a -> base/omega_a
  - timeline/omega_b -> base/omega_b
  - timeline/omega_c -> base/omega_c
signals:
  omega_a: {initial: 0, unit: rad/s}
  omega_b: {initial: 0, unit: rad/s}
  omega_c: {initial: 0, unit: rad/s}
# Nominal robot: r = 0.148 m, L = 0.195 m, delta = 60, 180, 300 deg; wheel i speed
#   omega_i = (-sin d_i vx_b + cos d_i vy_b + L yaw_rate) / r.
# Phase 1 (0.1 s .. 1.1 s): omega_a = omega_b = omega_c = 2 rad/s -> vx_b = vy_b = 0 (the sin and cos of three
#   wheels 120 deg apart sum to 0), yaw_rate = r omega / L = 0.148 * 2 / 0.195 = 1.517949 rad/s: pure rotation,
#   the centre stays at the origin; after exactly 1 s of it psi = 1.517949 rad.
# Phase 2 (from 1.1 s): forward at vx_b = 0.5 m/s: omega_a = -sin(60) 0.5 / 0.148 = -2.925761,
#   omega_b = -sin(180) ... = 0, omega_c = -sin(300) 0.5 / 0.148 = +2.925761 rad/s -> vx_b = 0.5, vy_b = 0,
#   yaw_rate = 0; heading stays 1.517949 rad, so the world velocity is 0.5 (cos psi, sin psi)
#   = (0.02640, 0.49930) m/s; the plant moves from 1.101 s; at the run's last sample, 2.000 s (the end is
#   sampled too), y = 0.4993019 * 0.899 = 0.448872 m.
timeline:
  - {at: 0.1s, set: {omega_a: 2.0, omega_b: 2.0, omega_c: 2.0}}
  - {at: 1.1s, set: {omega_a: -2.925761499271752, omega_b: 0.0, omega_c: 2.925761499271752}}
checks:
  - {name: yaw rate of pure rotation, kind: bounds, signal: base/yaw_rate, min: 1.517948, max: 1.517950, window: [0.2s, 1.1s]}
  - {name: no translation while rotating (x), kind: bounds, signal: base/x, min: -1.0e-9, max: 1.0e-9, window: [0s, 1.1s]}
  - {name: no translation while rotating (y), kind: bounds, signal: base/y, min: -1.0e-9, max: 1.0e-9, window: [0s, 1.1s]}
  - {name: heading after 1 s of rotation, kind: bounds, signal: base/psi, min: 1.517948, max: 1.517950, window: [1.102s, 2.0s]}
  - {name: forward speed, kind: bounds, signal: base/vx_b, min: 0.499999, max: 0.500001, window: [1.102s, 2.0s]}
  - {name: no side slip, kind: bounds, signal: base/vy_b, min: -1.0e-9, max: 1.0e-9, window: [1.102s, 2.0s]}
  - {name: world velocity along the heading, kind: bounds, signal: base/vy, min: 0.49929, max: 0.49931, window: [1.102s, 2.0s]}
  - {name: distance travelled along y, kind: within, signal: base/y, target: 0.448872, tolerance: 1.0e-5, by: 2.0s, window: [1.1s, 2.0s]}
