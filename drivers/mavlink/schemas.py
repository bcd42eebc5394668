"""Bus schemas of MAVLink telemetry, in SI units with the frame in the name (MAVLink's own: NED / FRD)."""

from __future__ import annotations

from hil.bus.schemas import Message


class Heartbeat(Message):
    """HEARTBEAT of the vehicle, decoded: ``mode`` is the PX4 mode name (see ``drivers.mavlink.modes``)."""

    system_id: int
    type: int
    autopilot: int
    base_mode: int
    custom_mode: int
    system_status: int
    armed: bool
    mode: str


class Attitude(Message):
    """ATTITUDE: body FRD -> world NED, Z-Y-X Euler angles (rad) and body rates FRD (rad/s)."""

    time_boot_s: float
    roll_ned: float
    pitch_ned: float
    yaw_ned: float
    rollspeed_frd: float
    pitchspeed_frd: float
    yawspeed_frd: float


class AttitudeQuaternion(Message):
    """ATTITUDE_QUATERNION: body FRD -> world NED, Hamilton, scalar first."""

    time_boot_s: float
    qw_ned: float
    qx_ned: float
    qy_ned: float
    qz_ned: float
    rollspeed_frd: float
    pitchspeed_frd: float
    yawspeed_frd: float


class LocalPositionNed(Message):
    """LOCAL_POSITION_NED: metres and m/s in the local NED frame."""

    time_boot_s: float
    x_ned: float
    y_ned: float
    z_ned: float
    vx_ned: float
    vy_ned: float
    vz_ned: float


class GlobalPositionInt(Message):
    """GLOBAL_POSITION_INT in SI: degrees, metres (AMSL and above home), m/s NED, heading rad from north."""

    time_boot_s: float
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    relative_alt_m: float
    vx_ned: float
    vy_ned: float
    vz_ned: float
    heading_ned: float


class HighresImu(Message):
    """HIGHRES_IMU: specific force (m/s²) and rates (rad/s) in body FRD."""

    time_s: float
    xacc_frd: float
    yacc_frd: float
    zacc_frd: float
    xgyro_frd: float
    ygyro_frd: float
    zgyro_frd: float
    abs_pressure_hpa: float = 0.0
    temperature_c: float = 0.0


class SysStatus(Message):
    """SYS_STATUS: battery in V / A / fraction, load as a fraction, link error counters."""

    voltage_v: float
    current_a: float
    battery_remaining: float
    load: float
    drop_rate_comm: float
    errors_comm: int
    sensors_health: int


class ExtendedSysState(Message):
    landed_state: int
    vtol_state: int = 0


class CommandAck(Message):
    """The outcome of a command the driver sent: MAV_RESULT (or -1 when every retry timed out)."""

    command: int
    name: str
    result: int
    result_name: str
    attempts: int


class MavlinkStats(Message):
    """Link counters of one endpoint. Bad packets are counted here, never fatal."""

    packets_rx: int = 0
    packets_tx: int = 0
    bytes_rx: int = 0
    bytes_tx: int = 0
    bad_crc: int = 0
    bad_prefix: int = 0
    bad_length: int = 0
    truncated: int = 0
    unknown_id: int = 0
    bad_signature: int = 0
    unsigned_rejected: int = 0
    seq_lost: int = 0
    foreign: int = 0
    tx_no_peer: int = 0
    tx_retries: int = 0
    #: Well-formed messages this side could not act on (a request it does not support, odd fields).
    unhandled: int = 0
    #: Well-formed messages refused for their contents (NaN, Inf, out of range, unknown enum value, wrong
    #: parameter type): ignored or answered with the MAV_RESULT that says so.
    rejected: int = 0
