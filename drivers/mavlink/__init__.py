"""MAVLink: the driver node that talks to any autopilot (:mod:`.vehicle`), the emulated X3D autopilot
(:mod:`.x3d`), and what they share — links (:mod:`.link`), the endpoint with its statistics, signing and
tlog (:mod:`.endpoint`), frame conversions ENU/FLU <-> NED/FRD (:mod:`.frames`), PX4 flight modes
(:mod:`.modes`) and the bus schemas (:mod:`.schemas`). See ``docs/mavlink.md``.

The emulated vehicle is parts with one job each: the plant FMU's host (:mod:`.plant`), the autopilot's modes,
failsafes and flight control (:mod:`.pilot`, over the cascade of :mod:`.autopilot`), mission flight
(:mod:`.navigator`), the MAVLink server (:mod:`.server`: parameters, :mod:`.commands`, offboard
:mod:`.setpoints`, the mission protocol of :mod:`.mission`), the telemetry streams (:mod:`.telemetry`) and
the sensor models (:mod:`.sensors`). As nodes of their own on the bus: the autopilot ``mavlink.autopilot``
(:mod:`.autopilot_node`) and the MAVLink server ``mavlink.server`` (:mod:`.server_node`), exchanging the
messages of :mod:`.topics`.
"""
