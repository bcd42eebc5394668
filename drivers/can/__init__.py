"""CAN through python-can: device ports, the DBC bridge node and emulated CAN devices.

- :mod:`.port` -- :class:`CanPort`: one node's access to a CAN device, deterministic in virtual time.
- :mod:`.medium` -- an emulated bus with a bit rate: wire time, arbitration, bus load, errors, bus-off.
- :mod:`.wire` -- the bits of a frame on the wire (stuff bits, CRC, CAN FD's two bit rates).
- :mod:`.errors` -- ISO 11898-1 fault confinement (TEC/REC, error states) and SocketCAN error frames.
- :mod:`.logs` -- candump, ASC and BLF logs through python-can's writers.
- :mod:`.udp` -- ``udp_multicast`` kept on loopback, with the sender's timestamps.
- :mod:`.bridge` -- node type ``can.bridge``: DBC signals <-> hil ports.
- :mod:`.motor_encoder` -- node type ``can.motor_encoder``: an emulated motor ECU with a quadrature encoder.
- ``dbc/`` -- DBC files shipped with hil (``dbc.MOTOR_DBC``).
"""
