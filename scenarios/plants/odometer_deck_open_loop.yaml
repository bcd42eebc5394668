name: odometer_deck_open_loop
description: >
  The odometer_deck plant FMU alone, open loop on a level, still deck: a straight run along x, then a
  rotation in place, then a deck tilt beyond slope_max where the wheels lose traction and stop counting.
seed: 0
duration: 4.0s
rig:
  nodes:
    - {name: deck, type: fmu, period: 1ms, params: {fmu: odometer_deck}}
wiring:
  - timeline/vx -> deck/vx
  - timeline/wz -> deck/wz
  - timeline/roll -> deck/roll
signals:
  vx: {initial: 0, unit: m/s}
  wz: {initial: 0, unit: rad/s}
  roll: {initial: 0, unit: rad}
# r = 25.4 mm, L = 0.15 m, convention A: dl1 = vy + L wz, dl2 = vx + L wz, dl3 = -vy + L wz, dl4 = -vx + L wz.
# Phase 1 (0.1 s .. 2.1 s, seen by the plant 0.101 .. 2.101 s): vx = 0.5 m/s for exactly 2 s -> x_rel = 1.0 m,
#   phi_2 = 1.0 / 0.0254 = 39.370079 rad, phi_4 = -39.370079 rad, phi_1 = phi_3 = 0.
# Phase 2 (2.1 s .. 3.1 s): wz = 0.5 rad/s for 1 s -> psi_rel = 0.5 rad; every wheel turns
#   L wz t / r = 0.15 * 0.5 / 0.0254 = 2.952756 rad: phi_1 = phi_3 = 2.952756, phi_2 = 42.322835, phi_4 = -36.417323.
# Phase 3 (from 3.2 s): deck roll 0.3 rad > slope_max = 0.2618 rad (15 deg): contact = 0, the wheels stop
#   counting (the angles hold) although the chassis is driven again.
timeline:
  - {at: 0.1s, set: {vx: 0.5}}
  - {at: 2.1s, set: {vx: 0.0, wz: 0.5}}
  - {at: 3.1s, set: {wz: 0.0}}
  - {at: 3.2s, set: {roll: 0.3, vx: 0.5}}
checks:
  - {name: straight run distance, kind: bounds, signal: deck/x_rel, min: 0.999999, max: 1.000001, window: [2.101s, 3.2s]}
  - {name: wheel 2 angle after the straight run, kind: bounds, signal: deck/phi_2, min: 39.37007, max: 39.37009, window: [2.101s, 2.1015s]}
  - {name: wheel 1 still during the straight run, kind: bounds, signal: deck/phi_1, min: -1.0e-9, max: 1.0e-9, window: [0s, 2.101s]}
  - {name: heading after the rotation, kind: bounds, signal: deck/psi_rel, min: 0.499999, max: 0.500001, window: [3.101s, 4.0s]}
  - {name: wheel 1 angle after the rotation, kind: bounds, signal: deck/phi_1, min: 2.952755, max: 2.952757, window: [3.101s, 4.0s]}
  - {name: wheel 2 angle after the rotation, kind: bounds, signal: deck/phi_2, min: 42.322834, max: 42.322836, window: [3.101s, 4.0s]}
  - {name: wheel 4 angle after the rotation, kind: bounds, signal: deck/phi_4, min: -36.417324, max: -36.417322, window: [3.101s, 4.0s]}
  - {name: traction lost on the tilted deck, kind: bounds, signal: deck/contact, min: 0, max: 0, window: [3.202s, 4.0s]}
  - {name: level deck keeps traction, kind: bounds, signal: deck/contact, min: 1, max: 1, window: [0s, 3.2s]}
