# The emulated X3D alone, in real time, for a ground station or an offboard API to fly:
#   hil run scenarios/x3d_gcs.yaml --clock realtime
# then QGroundControl (UDP 14550), MAVProxy (--master=udpin:127.0.0.1:14550) or MAVSDK (udpin://127.0.0.1:14540).
# A second vehicle at once, as PX4 SITL's `px4 -i 1` (system id 2, ports + 1, MAVSDK on 14541, QGC still 14550):
#   hil run scenarios/x3d_gcs.yaml --clock realtime --set rig.devices.x3d.instance=1
# The vehicle writes its own tlog (<out>/mavlink/x3d.tlog): every message in and out, the mirrors too.
name: x3d_gcs
description: The emulated X3D quadrotor on its own, mirrored to 14550 (GCS) and 14540 (offboard API), for people and tools.
duration: 600s
clock: realtime
rig:
  devices:
    x3d: {mavlink: emulated, options: {vehicle_port: 14580, driver_port: 14570}}
  nodes:
    - name: x3d
      type: mavlink.x3d
      emulates: x3d
      period: 5ms
      params: {device: x3d, tlog: true, mirrors: ["udpout:127.0.0.1:14550", "udpout:127.0.0.1:14540"]}
