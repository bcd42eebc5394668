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

The node wires parts that each do one job: the plant FMU (:mod:`.plant`), the autopilot's modes, failsafes
and flight control (:mod:`.pilot`), mission flight (:mod:`.navigator`), the MAVLink server (:mod:`.server`)
with its commands (:mod:`.commands`) and offboard setpoints (:mod:`.setpoints`), and the telemetry
(:mod:`.telemetry`) over the sensor models (:mod:`.sensors`).
"""

from __future__ import annotations

from hil.bus.schemas import Log
from hil.devices import counters_path, write_counters
from hil.node import Node, NodeError, Params
from hil.time.duration import Duration, to_ns

from . import mission as mis
from .autopilot import DEFAULT_PARAMS, PARAM_CHOICES, PARAM_RANGES, PARAM_TYPES
from .commands import Commands
from .endpoint import MavEndpoint, signing_key
from .link import LinkError, UdpTransport, is_loopback, open_link
from .navigator import Navigator
from .params import ParamError, ParamStore
from .pilot import Autopilot
from .plant import X3DPlant
from .schemas import MavlinkStats
from .sensors import Battery, Home
from .server import MavlinkServer, StatusText
from .setpoints import SetpointReader
from .telemetry import DEFAULT_RATES, Telemetry

_TRUTH = (("x", "m"), ("y", "m"), ("z", "m"), ("vx", "m/s"), ("vy", "m/s"), ("vz", "m/s"),
          ("roll", "rad"), ("pitch", "rad"), ("yaw", "rad"))


class EmulatedX3DParams(Params):
    #: The MAVLink device this vehicle stands in for (``rig.devices``).
    device: str = "x3d"
    #: The FMU (default: the built ``x3d`` FMU of this repository).
    fmu: str | None = None
    #: FMU start values (physical and IMU parameters: ``mass``, ``tau_rate``, ``gyro_noise_std``, ``z0``...).
    fmu_params: dict[str, float] = {}
    system_id: int = 1
    component_id: int = 1
    home_lat: float = 47.397742  # PX4 SITL's default home
    home_lon: float = 8.545594
    home_alt: float = 488.0
    #: Telemetry rates in Hz by message name (HEARTBEAT, ATTITUDE, ...), over the defaults.
    rates: dict[str, float] = {}
    #: Autopilot parameter overrides (PX4 names, see DEFAULT_PARAMS).
    autopilot: dict[str, float] = {}
    #: MAVLink 2 signing key (64 hex digits or a passphrase); default: the device option ``signing_key``.
    signing_key: str | None = None
    #: Real time only: extra links that get every message and may command the vehicle, e.g.
    #: ``udpout:127.0.0.1:14550`` for QGroundControl and ``udpout:127.0.0.1:14540`` for MAVSDK.
    mirrors: list[str] = []
    #: The local address ``udpout:`` mirrors send from (and hear answers on). Loopback by default; a mirror to
    #: another host needs an interface address here (or ``0.0.0.0``, every interface).
    mirror_bind: str = "127.0.0.1"
    #: Write the vehicle's own tlog (``<out>/mavlink/<node>.tlog``: every message in and out, mirrors too).
    tlog: bool = False
    #: Initial flight mode.
    mode: str = "hold"
    #: Period of the ground-truth outputs (0: every step).
    truth_period: Duration = "20ms"


class EmulatedX3D(Node):
    """The X3D quadrotor FMU behind a MAVLink endpoint that behaves like a PX4 autopilot."""

    Params = EmulatedX3DParams
    period = "5ms"

    # -- setup -------------------------------------------------------------------------------------
    def setup(self) -> None:
        p = self.params
        self.virtual = self.ctx.clock == "virtual"
        self.link = self.device(p.device, "mavlink", role="vehicle")
        self.truth = {n: self.output(f"{n}_enu", unit=u) for n, u in _TRUTH}
        self.armed_out = self.output("armed")
        self.output("log", Log)  # declared up front so every layout records it
        self.stats_out = self.output("stats", MavlinkStats)
        self.plant = X3DPlant(self._fmu_path(), p.fmu_params)  # instantiated in open()
        self.ap = self._autopilot_params(self.plant.physical)
        self.rates = dict(DEFAULT_RATES)
        for k, v in p.rates.items():
            if k not in self.rates:
                raise NodeError(f"{self.name}: no telemetry stream {k!r}; known: {', '.join(self.rates)}")
            self.rates[k] = float(v)

    def _fmu_path(self) -> str:
        if self.params.fmu is not None:
            return self.ctx.path(self.params.fmu)
        from hil.drivers.fmu.build import fmu_path

        return str(fmu_path("x3d"))

    def _autopilot_params(self, physical: dict[str, float]) -> ParamStore:
        """PX4's defaults, the hover thrust of this airframe, then the scenario's overrides."""
        ap = ParamStore(DEFAULT_PARAMS, PARAM_TYPES, PARAM_CHOICES, PARAM_RANGES)
        ap.set("MPC_THR_HOVER", physical["mass"] * physical["g"] / physical["thrust_max"])
        for k, v in self.params.autopilot.items():
            if k not in ap:
                raise NodeError(f"{self.name}: unknown autopilot parameter {k!r}; known: {', '.join(ap.names)}")
            try:
                ap.set(k, v)
            except ParamError as exc:
                raise NodeError(f"{self.name}: autopilot.{k}: {exc}") from None
        return ap

    def open(self) -> None:
        """The link is open: the endpoint on it, real-time mirrors (a GCS port), the plant FMU."""
        p = self.params
        key = signing_key(p.signing_key or self.link.options.get("signing_key"))
        extra = []
        try:
            for c in (p.mirrors if not self.virtual else []):
                extra.append(self._open_mirror(c))
        except (LinkError, NodeError) as exc:
            for link in extra:
                link.close()
            raise NodeError(f"{self.name}: {exc}") from None
        tlog = self.ctx.output_path("mavlink", f"{self.name}.tlog") if p.tlog else None
        self.ep = MavEndpoint(self.link.transport, device=p.device, system_id=p.system_id,
                              component_id=p.component_id, key=key, accept_unsigned=key is None,
                              virtual=self.virtual, extra=extra, exchange=self.link, tlog_path=tlog)
        self.plant.open(self.name)

    def _open_mirror(self, connection: str):
        """A mirror link, sending from ``mirror_bind`` (loopback unless the rig says otherwise)."""
        bind = self.params.mirror_bind
        link = open_link(connection, options={"source_address": bind})
        if isinstance(link, UdpTransport) and link.peer is not None and is_loopback(bind) and \
                not is_loopback(link.peer[0]):
            link.close()
            raise NodeError(f"mirror {connection!r} leaves this machine but mirrors bind 127.0.0.1; set "
                            "mirror_bind to the interface address to send from (or 0.0.0.0)")
        return link

    def start(self, t_ns: int) -> None:
        """The parts, wired: plant -> autopilot -> commands; server and telemetry over the endpoint."""
        p, ep = self.params, self.ep
        self.plant.initialize(t_ns)
        home = Home(p.home_lat, p.home_lon, p.home_alt)
        text = self.text = StatusText(self.log)
        thrust_max = self.plant.physical["thrust_max"]
        self.missions = mis.MissionServer(lambda msg, t: self.ep.send(msg, t), text.say,
                                          lambda: self.navigator.changed())
        self.pilot = Autopilot(self.ap, thrust_max, p.mode, self.missions, text.say, self.log)
        self.navigator = Navigator(self.pilot, self.missions, home, ep.send)
        self.battery = Battery()
        self.telemetry = Telemetry(ep.send, ep.counts, self.pilot, self.battery, home, self.missions, self.rates,
                                   t_ns)
        commands = Commands(self.pilot, self.telemetry, self.missions, home, ep.send, text.refused, ep.counts)
        self.server = MavlinkServer(ep, p.system_id, p.component_id, self.pilot, self.ap, commands,
                                    SetpointReader(self.ap, home, thrust_max), self.missions, text)
        self.truth_ns = to_ns(p.truth_period)
        self.next_truth = self.next_stats = 0
        if self.virtual and p.mirrors:
            self.log("mirrors are ignored in virtual time (they would break determinism)", "warning")

    # -- the step ------------------------------------------------------------------------------------
    def step(self, t_ns: int) -> None:
        try:
            self._step(t_ns)
        except LinkError as exc:  # its own link went away (a serial line unplugged): said so, not a traceback
            raise NodeError(f"{self.name}: MAVLink link of device {self.params.device!r} failed: {exc}") from None

    def _step(self, t_ns: int) -> None:
        plant, pilot = self.plant, self.pilot
        dt = plant.advance(t_ns)
        pilot.observe(plant.state(), plant.on_ground())
        if not self.virtual:
            self.ep.poll()
        for msg in self.ep.take(t_ns):
            self.server.receive(msg, t_ns)
        self.missions.poll(t_ns)
        pilot.supervise(t_ns)
        if pilot.mode == "mission" and pilot.armed:
            self.navigator.fly(t_ns)
        plant.cmd = pilot.control(t_ns, dt)
        self.battery.update(plant.cmd[0], pilot.armed, dt)
        self.telemetry.tick(t_ns)
        if self.text.queue:
            self.text.flush(self.ep.send, t_ns)
        self._publish(t_ns)

    def _publish(self, t_ns: int) -> None:
        """Ground truth and armed at ``truth_period``, the link's statistics every second."""
        if t_ns >= self.next_truth:
            self.next_truth = t_ns + self.truth_ns
            s = self.pilot.s
            for n, port in self.truth.items():
                port.publish(value=s[n])
            self.armed_out.publish(value=1.0 if self.pilot.armed else 0.0)
        if t_ns >= self.next_stats:
            self.next_stats = t_ns + 1_000_000_000
            self.stats_out.publish(self.ep.stats())

    def stop(self) -> None:
        ep = getattr(self, "ep", None)
        path = counters_path(self, self.params.device) if ep is not None else None
        if path is not None:  # the link's counters and one warning per kind of refusal: the report and console
            text = getattr(self, "text", None)
            write_counters(path, dict(ep.counts), [
                f"MAVLink device {self.params.device!r}: {what} {n} time{'s' if n > 1 else ''} (first: {reason})"
                for what, (n, reason) in (text.refusals.items() if text is not None else ())])
        plant = getattr(self, "plant", None)
        if plant is not None:
            plant.close()
