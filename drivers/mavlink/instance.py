"""PX4 SITL's instance offsets (``px4 -i N``), for running several emulated vehicles at once.

PX4's ``px4-rc.mavlink`` gives instance N its own ports: the ports it binds (offboard link 14580+N, GCS link
18570+N) and the offboard API's remote port 14540+N (14549 for every instance from 9 on, "to avoid port
overlaps" with 14550), while every instance sends to the ground station's 14550 (QGroundControl tells the
vehicles apart by system id); its ``rcS`` sets ``MAV_SYS_ID`` to 1+N. An emulated MAVLink device's
``instance: N`` does the same to its fixed loopback ports and the vehicle's mirrors and system id.
"""

from __future__ import annotations

#: The ground station's port, shared by every instance (PX4 sends all GCS traffic there).
GCS_PORT = 14550
#: The offboard API's remote ports: 14540 + N, at most 14549.
API_PORTS = range(14540, 14550)
#: MAVLink system ids are 1..255: instance 0..254.
MAX_INSTANCE = 254


def system_id(instance: int) -> int:
    """PX4's ``MAV_SYS_ID`` of instance N."""
    return 1 + instance


def port(base: int, instance: int) -> int:
    """A port the vehicle binds, or a ``tcp``/``udpin`` one: base + N."""
    p = base + instance
    if not 0 < p <= 65535:
        raise ValueError(f"port {base} + instance {instance} = {p} is not a UDP/TCP port")
    return p


def remote_port(base: int, instance: int) -> int:
    """A port the vehicle sends to (``udpout``): the GCS port stays, the API ports go up to 14549, others + N."""
    if base == GCS_PORT:
        return base
    if base in API_PORTS:
        return min(base + instance, API_PORTS[-1])
    return port(base, instance)


def link(connection: str, instance: int) -> str:
    """A connection string (``udpout:127.0.0.1:14540``) of instance N: its port offset as PX4 offsets it.
    Serial lines and connections without a port stay as they are."""
    scheme, sep, rest = connection.partition(":")
    host, sep2, p = rest.rpartition(":")
    if instance == 0 or not sep or not sep2 or not p.isdigit() or scheme.lower() not in (
            "udpin", "udp", "udpout", "tcp", "tcpin"):
        return connection
    offset = remote_port if scheme.lower() == "udpout" else port
    return f"{scheme}:{host}:{offset(int(p), instance)}"
