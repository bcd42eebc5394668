"""What every emulated PX4 vehicle with its MAVLink server in one node shares (``mavlink.x3d``): the link, the
parts and the step (:class:`EmulatedVehicle`), and the parameters (:class:`VehicleParams`).

The same autopilot as a wiring of nodes, its plant an ``fmu`` node on the bus, is ``mavlink.autopilot``
(:mod:`drivers.mavlink.autopilot_node`: modes, failsafes, missions, flight control) beside ``mavlink.server``
(:mod:`drivers.mavlink.server_node`: parameters, commands, the mission protocol and the streams over the
``mavlink`` device), wired in ``scenarios/fragments/x3d.yaml``. :data:`STATE_PORTS` and :data:`COMMAND_PORTS`
are the plant's side of that wiring: the x3d FMU's outputs and inputs.
"""

from __future__ import annotations

from hil.bus.schemas import Log
from hil.devices import counters_path, write_counters
from hil.node import Node, NodeError, Params

from . import instance as px4
from . import mission as mis
from .autopilot import airframe_params
from .commands import Commands
from .endpoint import MavEndpoint, signing_key
from .link import LinkError, UdpTransport, is_loopback, open_link
from .navigator import Navigator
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


class PlantState:
    """The vehicle's state as a plant on the bus publishes it: ``node``'s inputs :data:`STATE_PORTS` and
    ``on_ground``; a port the plant never fed keeps its last value (level, at rest, on the ground)."""

    def __init__(self, node: Node):
        self.ports = {n: node.input(n, unit=u) for n, u in STATE_PORTS.items()}
        self.ground = node.input("on_ground")
        self.state = {n: 0.0 for n in STATE_PORTS}
        self.state["qw"] = 1.0

    def read(self) -> tuple[dict[str, float], bool]:
        """(the state, on the ground) as last published."""
        state = self.state
        for n, port in self.ports.items():
            if port.msg is not None:
                state[n] = port.msg.value
        return dict(state), self.ground.msg is None or self.ground.msg.value >= 0.5


def stream_rates(node: str, rates: dict[str, float]) -> dict[str, float]:
    """The telemetry's rates (Hz by message name): PX4's defaults, then a scenario's."""
    out = dict(DEFAULT_RATES)
    for k, v in rates.items():
        if k not in out:
            raise NodeError(f"{node}: no telemetry stream {k!r}; known: {', '.join(out)}")
        out[k] = float(v)
    return out


class EmulatedVehicle(Node):
    """The emulated PX4 autopilot over a ``mavlink`` device; a subclass says where the plant is:
    :meth:`_observe` (the state at ``t``, and the seconds since the last step), :meth:`_actuate` (the
    commands), :meth:`_publish` (what it publishes besides the link's statistics)."""

    period = "5ms"
    device_kind = "mavlink"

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
        try:
            self.ap = airframe_params(hover_thrust, thrust_max, self.params.autopilot)
        except ValueError as exc:
            raise NodeError(f"{self.name}: {exc}") from None
        self.thrust_max = thrust_max
        self.rates = stream_rates(self.name, self.params.rates)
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
                                   t_ns, ep.send_fields)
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


class LinkParams(Params):
    """What every emulated PX4 vehicle's MAVLink side takes: its device, identity, home, telemetry and links
    (``mavlink.server``'s parameters)."""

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


class VehicleParams(LinkParams):
    """An emulated vehicle with its autopilot in the same node (``mavlink.x3d``): the link's parameters and
    the autopilot's."""

    #: Autopilot parameter overrides (PX4 names, see DEFAULT_PARAMS).
    autopilot: dict[str, float] = {}
    #: Initial flight mode.
    mode: str = "hold"
