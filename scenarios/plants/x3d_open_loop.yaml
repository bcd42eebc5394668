name: x3d_open_loop
description: >
  The x3d quadrotor plant FMU alone (profile 0, rate commands), open loop: it starts in the air at 10 m with
  the hover thrust and holds its altitude, then the thrust is cut at 2 s: free fall, and touchdown.
seed: 0
duration: 4.0s
rig:
  nodes:
    - name: x3d
      type: fmu
      period: 1ms
      params:
        fmu: x3d
        parameters: {z0: 10.0}
        # The timeline's first sample reaches the plant one period late (sampled data): start the input at hover.
        start_values: {thrust_cmd: 5.29578}
        inputs: [thrust_cmd, p_cmd, q_cmd, r_cmd]
        outputs: [x, y, z, vz, roll, pitch, az, thrust, on_ground]
wiring:
  - timeline/thrust -> x3d/thrust_cmd
signals:
  thrust: {initial: 5.29578, unit: N}
# Hover: T = m g = 0.54 * 9.807 = 5.29578 N (the README's hover equilibrium); the accelerometer reads
#   az = +g = 9.807 m/s^2 and the altitude holds (the FMU starts at its commands, so it is in equilibrium from t = 0).
# Free fall: thrust 0 from 2.0 s, seen by the plant from 2.001 s: z(t) = 10 - g/2 (t - 2.001)^2 (RK4 is exact
#   on a quadratic), vz = -g (t - 2.001), az = 0 (specific force). At t = 3.0 s: z = 10 - 4.9035 * 0.999^2
#   = 5.106302 m, vz = -9.797193 m/s. Touchdown when z = 0: t = 2.001 + sqrt(2 * 10 / 9.807) = 3.429 s;
#   then on_ground and z = 0 (inelastic contact).
timeline:
  - {at: 2.0s, set: {thrust: 0.0}}
checks:
  - {name: hover holds altitude, kind: bounds, signal: x3d/z, min: 9.999999, max: 10.000001, window: [0s, 2.001s]}
  - {name: hover accelerometer reads +g, kind: bounds, signal: x3d/az, min: 9.806999, max: 9.807001, window: [0s, 2.001s]}
  - {name: level attitude, kind: bounds, signal: x3d/roll, min: -1.0e-9, max: 1.0e-9}
  - {name: free fall is weightless, kind: bounds, signal: x3d/az, min: -1.0e-9, max: 1.0e-9, window: [2.002s, 3.4s]}
  - {name: altitude after 0.999 s of free fall, kind: bounds, signal: x3d/z, min: 5.106301, max: 5.106303, window: [3.0s, 3.0005s]}
  - {name: fall speed after 0.999 s, kind: bounds, signal: x3d/vz, min: -9.797194, max: -9.797192, window: [3.0s, 3.0005s]}
  - {name: airborne until touchdown, kind: bounds, signal: x3d/on_ground, min: 0, max: 0, window: [0s, 3.42s]}
  - {name: landed after touchdown, kind: bounds, signal: x3d/on_ground, min: 1, max: 1, window: [3.44s, 4.0s]}
  - {name: resting on the ground, kind: bounds, signal: x3d/z, min: 0, max: 0, window: [3.44s, 4.0s]}
