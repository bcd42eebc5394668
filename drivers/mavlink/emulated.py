"""``mavlink.autopilot``: the emulated PX4 autopilot as a node of its own, its plant elsewhere on the bus.

It is the emulated X3D (:mod:`drivers.mavlink.x3d`) without the FMU inside: the MAVLink server, modes,
failsafes, missions, flight control and telemetry over a ``mavlink`` device, reading the vehicle's state
from input ports and publishing its commands. Wired to the ``fmu`` node running the x3d FMU it flies the same
vehicle; any controller with the same ports can take the place of its flight control::

    rig:
      devices: {x3d: {mavlink: emulated}}
      nodes:
        - {name: plant, type: fmu, period: 5ms, params: {fmu: x3d}}
        - {name: x3d, type: mavlink.autopilot, emulates: x3d, period: 5ms, offset: 1ms}
    wiring:                                 # the FMU's outputs are the inputs of the same names
      - plant/x -> x3d/x                    # ... y z vx vy vz roll pitch yaw qw qx qy qz p q r ax ay az gx gy gz
      - plant/on_ground -> x3d/on_ground
      - x3d/thrust -> plant/thrust_cmd      # or a paper controller's thrust, p_cmd, q_cmd, r_cmd
      - x3d/p_cmd -> plant/p_cmd

Inputs (world ENU, body FLU, SI): the x3d FMU's outputs ``x y z vx vy vz roll pitch yaw qw qx qy qz p q r ax ay
az gx gy gz`` (``ax ay az`` specific force, ``gx gy gz`` the gyro) and ``on_ground``. Outputs: ``thrust`` (N),
``p_cmd q_cmd r_cmd`` (rad/s, FLU), as the X3D controllers of the paper (``frame: enu``) publish them, and
``armed``, ``stats``, ``log``. An offset of a millisecond or so lets each step see the plant's state of the
same period; the plant applies the command from its next step (sampled data: one period of loop delay
that the in-process ``mavlink.x3d`` does not have).

:class:`EmulatedVehicle` is what both node types share: the link, the parts and the step.
"""

from __future__ import annotations

from hil.bus.schemas import Log
from hil.devices import counters_path, write_counters
from hil.node import Node, NodeError, Params

from . import instance as px4
from . import mission as mis
from .autopilot import DEFAULT_PARAMS, PARAM_CHOICES, PARAM_RANGES, PARAM_TYPES
from .commands import Commands
from .endpoint import MavEndpoint, signing_key
from .link import LinkError, UdpTransport, is_loopback, open_link
from .navigator import Navigator
from .params import ParamError, ParamStore
from .pilot import Autopilot
from .schemas import MavlinkStats
from .sensors import Battery, Home
from .server import MavlinkServer, StatusText
from .setpoints import SetpointReader
from .telemetry import DEFAULT_RATES, Telemetry

#: The vehicle state the autopilot reads (the x3d FMU's outputs): name -> unit.
STATE_PORTS = {**dict.fromkeys(("x", "y", "z"), "m"), **dict.fromkeys(("vx", "vy", "vz"), "m/s"),
               **dict.fromkeys(("roll", "pitch", "yaw"), "rad"), **dict.fromkeys(("qw", "qx", "qy", "qz"), ""),
               **dict.fromkeys(("p", "q", "r", "gx", "gy", "gz"), "rad/s"),
               **dict.fromkeys(("ax", "ay", "az"), "m/s2")}
COMMAND_PORTS = (("thrust", "N"), ("p_cmd", "rad/s"), ("q_cmd", "rad/s"), ("r_cmd", "rad/s"))


class EmulatedVehicle(Node):
    """The emulated PX4 autopilot over a ``mavlink`` device; a subclass says where the plant is:
    :meth:`_observe` (the state at ``t``, and the seconds since the last step), :meth:`_actuate` (the
    commands), :meth:`_publish` (what it publishes besides the link's statistics)."""

    period = "5ms"

    @classmethod
    def devices_for(cls, params) -> dict[str, str]:
        """The devices a node of these parameters opens (by kind): its MAVLink link."""
        return {params.device: "mavlink"}

    # -- hooks -------------------------------------------------------------------------------------
    def _observe(self, t_ns: int) -> tuple[dict[str, float], bool, float]:
        raise NotImplementedError

    def _actuate(self, cmd: tuple[float, float, float, float]) -> None:
        raise NotImplementedError

    def _publish(self, t_ns: int) -> None:
        pass

    # -- setup ---------------------------------------------------------------------------------------
    def _setup_link(self) -> None:
        self.virtual = self.ctx.clock == "virtual"
        self.link = self.device(self.params.device, "mavlink", role="vehicle")
        #: The device's PX4 instance N: system id 1 + N unless the params name one, mirrors offset as PX4's.
        self.instance = int(self.link.settings.get("instance") or 0)
        self.system_id = self.params.system_id if self.params.system_id is not None else \
            px4.system_id(self.instance)

    def _setup_autopilot(self, hover_thrust: float, thrust_max: float) -> None:
        """PX4's parameters with this airframe's hover thrust, then the scenario's overrides; the streams."""
        p = self.params
        ap = self.ap = ParamStore(DEFAULT_PARAMS, PARAM_TYPES, PARAM_CHOICES, PARAM_RANGES)
        ap.set("MPC_THR_HOVER", hover_thrust / thrust_max)
        for k, v in p.autopilot.items():
            if k not in ap:
                raise NodeError(f"{self.name}: unknown autopilot parameter {k!r}; known: {', '.join(ap.names)}")
            try:
                ap.set(k, v)
            except ParamError as exc:
                raise NodeError(f"{self.name}: autopilot.{k}: {exc}") from None
        self.thrust_max = thrust_max
        self.rates = dict(DEFAULT_RATES)
        for k, v in p.rates.items():
            if k not in self.rates:
                raise NodeError(f"{self.name}: no telemetry stream {k!r}; known: {', '.join(self.rates)}")
            self.rates[k] = float(v)
        self.stats_out = self.output("stats", MavlinkStats)

    def open(self) -> None:
        """The link is open: the endpoint on it, with real-time mirrors (a GCS port)."""
        p = self.params
        key = signing_key(p.signing_key or self.link.options.get("signing_key"))
        extra = []
        try:
            for c in (p.mirrors if not self.virtual else []):
                extra.append(self._open_mirror(px4.link(c, self.instance)))
        except (LinkError, NodeError) as exc:
            for link in extra:
                link.close()
            raise NodeError(f"{self.name}: {exc}") from None
        tlog = self.ctx.output_path("mavlink", f"{self.name}.tlog") if p.tlog else None
        self.ep = MavEndpoint(self.link.transport, device=p.device, system_id=self.system_id,
                              component_id=p.component_id, key=key, accept_unsigned=key is None,
                              virtual=self.virtual, extra=extra, exchange=self.link, tlog_path=tlog)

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
        """The parts, wired: autopilot -> commands; server and telemetry over the endpoint."""
        p, ep = self.params, self.ep
        home = Home(p.home_lat, p.home_lon, p.home_alt)
        text = self.text = StatusText(self.log)
        self.missions = mis.MissionServer(lambda msg, t: self.ep.send(msg, t), text.say,
                                          lambda: self.navigator.changed())
        self.pilot = Autopilot(self.ap, self.thrust_max, p.mode, self.missions, text.say, self.log)
        self.navigator = Navigator(self.pilot, self.missions, home, ep.send)
        self.battery = Battery()
        self.telemetry = Telemetry(ep.send, ep.counts, self.pilot, self.battery, home, self.missions, self.rates,
                                   t_ns)
        commands = Commands(self.pilot, self.telemetry, self.missions, home, ep.send, text.refused, ep.counts)
        self.server = MavlinkServer(ep, self.system_id, p.component_id, self.pilot, self.ap, commands,
                                    SetpointReader(self.ap, home, self.thrust_max), self.missions, text)
        self.next_stats = 0
        if self.virtual and p.mirrors:
            self.log("mirrors are ignored in virtual time (they would break determinism)", "warning")

    # -- the step ------------------------------------------------------------------------------------
    def step(self, t_ns: int) -> None:
        try:
            self._step(t_ns)
        except LinkError as exc:  # its own link went away (a serial line unplugged): said so, not a traceback
            raise NodeError(f"{self.name}: MAVLink link of device {self.params.device!r} failed: {exc}") from None

    def _step(self, t_ns: int) -> None:
        pilot = self.pilot
        state, on_ground, dt = self._observe(t_ns)
        pilot.observe(state, on_ground)
        if not self.virtual:
            self.ep.poll()
        for msg in self.ep.take(t_ns):
            self.server.receive(msg, t_ns)
        self.missions.poll(t_ns)
        pilot.supervise(t_ns)
        if pilot.mode == "mission" and pilot.armed:
            self.navigator.fly(t_ns)
        cmd = pilot.control(t_ns, dt)
        self._actuate(cmd)
        self.battery.update(cmd[0], pilot.armed, dt)
        self.telemetry.tick(t_ns)
        if self.text.queue:
            self.text.flush(self.ep.send, t_ns)
        self._publish(t_ns)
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


class VehicleParams(Params):
    """What every emulated PX4 vehicle takes: its device, identity, home, telemetry, autopilot parameters
    and links. ``mavlink.x3d`` adds its FMU, ``mavlink.autopilot`` its airframe."""

    #: The MAVLink device this vehicle stands in for (``rig.devices``).
    device: str = "x3d"
    #: Default: 1 + the device's ``instance`` (PX4's MAV_SYS_ID of ``px4 -i N``).
    system_id: int | None = None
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


class EmulatedAutopilotParams(VehicleParams):
    #: The airframe: thrust at full throttle and in hover (N); the x3d FMU's defaults (m·g = 0.54 · 9.807).
    thrust_max: float = 10.59
    hover_thrust: float = 5.29578


class EmulatedAutopilot(EmulatedVehicle):
    """The emulated PX4 autopilot, its plant on the bus (inputs: the state; outputs: the commands)."""

    Params = EmulatedAutopilotParams

    def setup(self) -> None:
        p = self.params
        if not 0 < p.hover_thrust < p.thrust_max:
            raise NodeError(f"{self.name}: hover_thrust {p.hover_thrust} N must be between 0 and thrust_max "
                            f"{p.thrust_max} N")
        self._setup_link()
        self.state_in = {n: self.input(n, unit=u) for n, u in STATE_PORTS.items()}
        self.ground_in = self.input("on_ground")
        self.cmd_out = [self.output(n, unit=u) for n, u in COMMAND_PORTS]
        self.armed_out = self.output("armed")
        self.output("log", Log)  # declared up front so every layout records it
        self._setup_autopilot(p.hover_thrust, p.thrust_max)

    def start(self, t_ns: int) -> None:
        super().start(t_ns)
        self.last_t: int | None = None
        self.state = {n: 0.0 for n in STATE_PORTS}
        self.state["qw"] = 1.0  # level until the plant says otherwise

    def _observe(self, t_ns: int) -> tuple[dict[str, float], bool, float]:
        """The latest state the plant published (a port it never fed keeps its last value)."""
        state = self.state
        for n, port in self.state_in.items():
            if port.msg is not None:
                state[n] = port.msg.value
        on_ground = self.ground_in.msg is None or self.ground_in.msg.value >= 0.5
        dt = (t_ns - self.last_t) / 1e9 if self.last_t is not None else 0.0
        self.last_t = t_ns
        return dict(state), on_ground, dt

    def _actuate(self, cmd: tuple[float, float, float, float]) -> None:
        for port, value in zip(self.cmd_out, cmd):
            port.publish(value=value)

    def _publish(self, t_ns: int) -> None:
        self.armed_out.publish(value=1.0 if self.pilot.armed else 0.0)
