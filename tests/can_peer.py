"""An outside CAN peer for the tests: a plain python-can process on an emulated bus of a hil run.

    python tests/can_peer.py GROUP PORT MODE SECONDS

It opens ``can.Bus(interface="hil_udp_multicast", channel=GROUP, port=PORT)`` (python-can's udp_multicast
wire format, kept on loopback) and, for SECONDS of wall time, every millisecond:

- ``ecu`` / ``ecu-stamped``: plays the motor ECU of hil's motor DBC: a first-order motor (2 rad/s per volt,
  50 ms) driven by the MotorCommand it hears, EncoderFeedback sent back -- with python-can's default
  timestamp (0) or stamped with ``time.time()``; and a stray frame of an ID no DBC knows every 10 ms.
- ``inject``: foreign frames of the run's own IDs (EncoderFeedback with garbage counts, MotorCommand at
  12 V) and, every 10 ms, a datagram that is not a CAN frame.

It prints ``ready`` once the bus is open.
"""

import math
import socket
import sys
import time

import can
import cantools

from hil.drivers.can.dbc import MOTOR_DBC

group, port, mode, seconds = sys.argv[1], int(sys.argv[2]), sys.argv[3], float(sys.argv[4])
db = cantools.database.load_file(MOTOR_DBC)
cmd, fb = db.get_message_by_name("MotorCommand"), db.get_message_by_name("EncoderFeedback")
bus = can.Bus(interface="hil_udp_multicast", channel=group, port=port)
raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
raw.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton("127.0.0.1"))
raw.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)
print("ready", flush=True)

voltage = omega = theta = 0.0
k = 0
t0 = last = time.monotonic()
try:
    while (now := time.monotonic()) - t0 < seconds:
        while True:
            try:
                m = bus.recv(0)
            except can.CanOperationError:  # a datagram that is not a CAN frame (the injector's own)
                continue
            if m is None:
                break
            if m.arbitration_id == cmd.frame_id and len(m.data) == cmd.length and mode != "inject":
                voltage = cmd.decode(m.data)["Voltage"]
        if mode.startswith("ecu"):
            dt, last = now - last, now
            omega += (2.0 * voltage - omega) * min(dt / 0.05, 1.0)
            theta += omega * dt
            data = fb.encode({"Count": int(theta * 16384 / (2 * math.pi)) % 16384, "Fault": 0, "Counter": k & 15})
            msg = can.Message(arbitration_id=fb.frame_id, is_extended_id=False, data=data)
            if mode == "ecu-stamped":
                msg.timestamp = time.time()
            bus.send(msg)
            if k % 10 == 0:
                bus.send(can.Message(arbitration_id=0x7F0, is_extended_id=False, data=b"\x00"))
        else:
            bus.send(can.Message(arbitration_id=fb.frame_id, is_extended_id=False, data=bytes([k & 0xFF, 0x3F, 0, 0])))
            bus.send(can.Message(arbitration_id=cmd.frame_id, is_extended_id=False,
                                 data=cmd.encode({"Voltage": 12.0, "Enable": 1})))
            if k % 10 == 0:
                raw.sendto(b"\xc1 not a CAN frame", (group, port))
        k += 1
        time.sleep(max(0.0, t0 + k * 0.001 - time.monotonic()))
finally:
    bus.shutdown()
