"""CAN through python-can: device ports, the DBC bridge node and emulated CAN devices.

- :mod:`.port` -- :class:`CanPort`: one node's access to a CAN device, deterministic in virtual time.
- :mod:`.udp` -- ``udp_multicast`` kept on loopback, with the sender's timestamps.
- :mod:`.bridge` -- node type ``can.bridge``: DBC signals <-> hil ports.
- :mod:`.motor_encoder` -- node type ``can.motor_encoder``: an emulated motor ECU with a quadrature encoder.
- ``dbc/`` -- DBC files shipped with hil (``dbc.MOTOR_DBC``).
"""
