"""``mavlink.x3d``: the X3D quadrotor FMU behind a MAVLink endpoint that behaves like a PX4 autopilot.

It speaks MAVLink 2 over UDP on 127.0.0.1 (ports from :func:`drivers.mavlink.device.emulated_ports`; in memory
when its driver runs in the same process in virtual time, see :mod:`drivers.mavlink.device`; on a serial line
or a TCP port of its own when the device says ``serve:``, in real time):
HEARTBEAT as MAV_TYPE_QUADROTOR / MAV_AUTOPILOT_PX4 with PX4 custom modes, AUTOPILOT_VERSION, the
parameter protocol over a small real parameter set with PX4's types and bytewise encoding
(:mod:`drivers.mavlink.params`, :data:`drivers.mavlink.autopilot.DEFAULT_PARAMS`), COMMAND_LONG/COMMAND_INT
with COMMAND_ACK (arm, disarm, kill, takeoff, land, RTL, reposition, set mode incl. offboard and mission,
SET_MESSAGE_INTERVAL, REQUEST_MESSAGE), the mission protocol (:mod:`drivers.mavlink.mission`) flown in
MISSION mode, offboard flight from SET_POSITION_TARGET_LOCAL_NED (local, offset and body frames: position,
velocity, acceleration), SET_POSITION_TARGET_GLOBAL_INT and SET_ATTITUDE_TARGET (attitude or body rates with
thrust), position hold without setpoints, the data-link failsafe (NAV_DLL_ACT) and telemetry streams at
configurable rates. Every field from the wire is checked (:mod:`drivers.mavlink.wire`): what cannot be acted
on is ignored or refused with its MAV_RESULT and counted in ``stats.rejected``, never fatal. Ground truth goes
on the hil bus in ENU (``x_enu`` ... ``yaw_enu``).

The FMU state at step ``t`` is the result of stepping from the previous step with the commands computed
there; so the node needs no period of its own and works at any rate.

:class:`~drivers.mavlink.emulated.EmulatedVehicle` wires the parts that each do one job: the plant FMU (:mod:`.plant`), the autopilot's modes, failsafes
and flight control (:mod:`.pilot`), mission flight (:mod:`.navigator`), the MAVLink server (:mod:`.server`)
with its commands (:mod:`.commands`) and offboard setpoints (:mod:`.setpoints`), and the telemetry
(:mod:`.telemetry`) over the sensor models (:mod:`.sensors`). The same vehicle as a wiring of nodes -- the
plant an ``fmu`` node, ``mavlink.autopilot`` (:mod:`.autopilot_node`) and ``mavlink.server``
(:mod:`.server_node`) -- is the scenario fragment ``scenarios/fragments/x3d.yaml``.
"""

from __future__ import annotations

from hil.bus.schemas import Log
from hil.drivers.plant.seed import fmu_seed
from hil.time.duration import Duration, to_ns

from .emulated import EmulatedVehicle, VehicleParams
from .plant import X3DPlant, built_x3d

_TRUTH = (("x", "m"), ("y", "m"), ("z", "m"), ("vx", "m/s"), ("vy", "m/s"), ("vz", "m/s"),
          ("roll", "rad"), ("pitch", "rad"), ("yaw", "rad"))


class EmulatedX3DParams(VehicleParams):
    #: The FMU (default: the built ``x3d`` FMU of this repository).
    fmu: str | None = None
    #: FMU start values (physical and IMU parameters: ``mass``, ``tau_rate``, ``gyro_noise_std``, ``z0``...).
    #: The IMU noise's ``seed`` follows the run (the node's ``ctx.rng``) unless given here.
    fmu_params: dict[str, float] = {}
    #: Period of the ground-truth outputs (0: every step).
    truth_period: Duration = "20ms"


class EmulatedX3D(EmulatedVehicle):
    """The X3D quadrotor FMU behind a MAVLink endpoint that behaves like a PX4 autopilot."""

    Params = EmulatedX3DParams

    def setup(self) -> None:
        p = self.params
        self._setup_link()
        self.truth = {n: self.output(f"{n}_enu", unit=u) for n, u in _TRUTH}
        self.armed_out = self.output("armed")
        self.output("log", Log)  # declared up front so every layout records it
        self.plant = X3DPlant(self._fmu_path(), p.fmu_params)  # instantiated in open()
        physical = self.plant.physical
        self._setup_autopilot(physical["mass"] * physical["g"], physical["thrust_max"])

    def _fmu_path(self) -> str:
        return self.ctx.path(self.params.fmu) if self.params.fmu is not None else built_x3d()

    def open(self) -> None:
        """The link is open: the endpoint on it, real-time mirrors (a GCS port), the plant FMU."""
        super().open()
        self.plant.open(self.name, fmu_seed(self.ctx))  # its IMU noise follows the run seed

    def start(self, t_ns: int) -> None:
        self.plant.initialize(t_ns)
        super().start(t_ns)
        self.truth_ns = to_ns(self.params.truth_period)
        self.next_truth = 0

    def _observe(self, t_ns: int) -> tuple[dict[str, float], bool, float]:
        return self.plant.observe(t_ns)

    def _actuate(self, cmd: tuple[float, float, float, float]) -> None:
        self.plant.cmd = cmd

    def _publish(self, t_ns: int) -> None:
        """Ground truth and armed at ``truth_period``."""
        if t_ns >= self.next_truth:
            self.next_truth = t_ns + self.truth_ns
            s = self.pilot.s
            for n, port in self.truth.items():
                port.publish_value(s[n])  # (publish(value=...) without its keyword dict)
            self.armed_out.publish_value(1.0 if self.pilot.armed else 0.0)

    def stop(self) -> None:
        super().stop()
        plant = getattr(self, "plant", None)
        if plant is not None:
            plant.close()
