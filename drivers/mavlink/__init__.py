"""MAVLink: the driver node that talks to any autopilot (:mod:`.vehicle`), the emulated X3D autopilot
(:mod:`.x3d`), and what they share — links (:mod:`.link`), the endpoint with its statistics, signing and
tlog (:mod:`.endpoint`), frame conversions ENU/FLU <-> NED/FRD (:mod:`.frames`), PX4 flight modes
(:mod:`.modes`) and the bus schemas (:mod:`.schemas`). See ``docs/mavlink.md``.
"""
