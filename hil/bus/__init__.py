"""The bus: Zenoh sessions, key layout, typed payloads and the sample header."""

from hil.bus.codec import decode, encode, json_schema
from hil.bus.header import Header
from hil.bus.keys import control_key, data_key, run_data, split_data_key
from hil.bus.schemas import (SCHEMAS, Log, Message, Pose2D, Quaternion, Record, Scalar, Twist2D, Vector, Vector3,
                             schema_name)
from hil.bus.session import BusConfig, free_tcp_endpoint, make_config, open_session

__all__ = [
    "BusConfig", "Header", "Log", "Message", "Pose2D", "Quaternion", "Record", "SCHEMAS", "Scalar", "Twist2D",
    "Vector", "Vector3", "control_key", "data_key", "decode", "encode", "free_tcp_endpoint", "json_schema", "make_config",
    "open_session", "run_data", "schema_name", "split_data_key",
]
