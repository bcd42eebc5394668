# The X3D quadrotor as a wiring of nodes, for scenarios to include (`include: fragments/x3d.yaml`):
#   plant      the x3d FMU in an `fmu` node (world ENU, body FLU, SI)
#   autopilot  `mavlink.autopilot`: PX4's modes, failsafes, missions and flight control, commanding the
#              plant's body rates and thrust 1 ms after the plant steps (it sees the state of the same period)
#   x3d        `mavlink.server`: PX4's MAVLink server over the `x3d` device -- parameters, commands, the
#              mission protocol and the telemetry streams -- 2 ms after the plant (it sees the autopilot's
#              answers of the same period)
# All three stand in for the device: with a real vehicle on `x3d` (`rig.devices.x3d: {mavlink: udpin:...}`)
# none of them runs. A scenario adds its ground-station side (a `mavlink.vehicle` driver on device x3d) and
# overrides what it needs: a node field by naming the node (`- {name: autopilot, params: {mode: land}}`), a
# wire by feeding the same input (`ctl/thrust -> plant/thrust_cmd` replaces the autopilot's thrust).
rig:
  devices:
    x3d: {mavlink: emulated}
  nodes:
    - name: plant
      type: fmu
      emulates: x3d
      period: 5ms
      params:
        fmu: x3d
        inputs: [thrust_cmd, p_cmd, q_cmd, r_cmd]
        outputs: [x, y, z, vx, vy, vz, roll, pitch, yaw, qw, qx, qy, qz, p, q, r, ax, ay, az, gx, gy, gz, on_ground]
    - {name: autopilot, type: mavlink.autopilot, emulates: x3d, period: 5ms, offset: 1ms}
    - {name: x3d, type: mavlink.server, emulates: x3d, period: 5ms, offset: 2ms, params: {device: x3d}}
wiring:
  # the plant's state into the autopilot and into the server's telemetry
  - plant/x -> autopilot/x
  - plant/y -> autopilot/y
  - plant/z -> autopilot/z
  - plant/vx -> autopilot/vx
  - plant/vy -> autopilot/vy
  - plant/vz -> autopilot/vz
  - plant/roll -> autopilot/roll
  - plant/pitch -> autopilot/pitch
  - plant/yaw -> autopilot/yaw
  - plant/qw -> autopilot/qw
  - plant/qx -> autopilot/qx
  - plant/qy -> autopilot/qy
  - plant/qz -> autopilot/qz
  - plant/p -> autopilot/p
  - plant/q -> autopilot/q
  - plant/r -> autopilot/r
  - plant/ax -> autopilot/ax
  - plant/ay -> autopilot/ay
  - plant/az -> autopilot/az
  - plant/gx -> autopilot/gx
  - plant/gy -> autopilot/gy
  - plant/gz -> autopilot/gz
  - plant/on_ground -> autopilot/on_ground
  - plant/x -> x3d/x
  - plant/y -> x3d/y
  - plant/z -> x3d/z
  - plant/vx -> x3d/vx
  - plant/vy -> x3d/vy
  - plant/vz -> x3d/vz
  - plant/roll -> x3d/roll
  - plant/pitch -> x3d/pitch
  - plant/yaw -> x3d/yaw
  - plant/qw -> x3d/qw
  - plant/qx -> x3d/qx
  - plant/qy -> x3d/qy
  - plant/qz -> x3d/qz
  - plant/p -> x3d/p
  - plant/q -> x3d/q
  - plant/r -> x3d/r
  - plant/ax -> x3d/ax
  - plant/ay -> x3d/ay
  - plant/az -> x3d/az
  - plant/gx -> x3d/gx
  - plant/gy -> x3d/gy
  - plant/gz -> x3d/gz
  - plant/on_ground -> x3d/on_ground
  # the autopilot's commands to the plant (the battery's draw follows the thrust)
  - autopilot/thrust -> plant/thrust_cmd
  - autopilot/p_cmd -> plant/p_cmd
  - autopilot/q_cmd -> plant/q_cmd
  - autopilot/r_cmd -> plant/r_cmd
  - autopilot/thrust -> x3d/thrust
  # what the ground station asks for, decoded by the server, to the autopilot ...
  - x3d/command -> autopilot/command
  - x3d/setpoint -> autopilot/setpoint
  - x3d/mission -> autopilot/mission
  - x3d/param_set -> autopilot/param_set
  - x3d/gcs_heartbeat -> autopilot/gcs_heartbeat
  - x3d/home -> autopilot/home
  # ... and what the autopilot did, for the server to tell
  - autopilot/result -> x3d/result
  - autopilot/status -> x3d/status
  - autopilot/params -> x3d/params
  - autopilot/mission_current -> x3d/mission_current
  - autopilot/mission_reached -> x3d/mission_reached
  - autopilot/text -> x3d/text
