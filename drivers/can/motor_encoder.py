"""Node type ``can.motor_encoder``: an emulated motor ECU -- a DC motor with a quadrature encoder, on CAN.

It speaks the motor DBC (``dbc/motor.dbc`` unless ``dbc`` names another with the same messages) through
python-can, exactly like the real ECU would: it receives ``MotorCommand`` (``Voltage``, ``Enable``) and
sends ``EncoderFeedback`` (``Count`` modulo 16384, a rolling ``Counter``, ``Fault``) at every step (1 kHz
by default). Ground truth goes on the hil bus: ``omega`` [rad/s], ``theta`` [rad], ``current`` [A] and the
applied ``voltage`` [V].

The model (armature circuit and shaft, output side of the gearbox)::

    L di/dt = V - R i - Ke omega        J domega/dt = Kt i - b omega - tau_load        dtheta/dt = omega

integrated exactly (zero-order hold on V, matrix exponential) over the time between steps. Steady state
at constant V: ``omega = Kt V / (R b + Kt Ke)``; the defaults (a small 12 V geared motor) give 29.3 rad/s.

The encoder counts ``floor(theta_enc * counts_per_rev / 2 pi)`` where ``theta_enc`` follows the shaft minus
a ``slip`` fraction of its motion; ``noise_counts`` adds Gaussian count noise (std, in counts, rounded)
from ``ctx.rng`` (deterministic). The ECU holds the last command; after ``command_timeout`` without a
command frame it applies 0 V and sets ``Fault`` (a watchdog), until commands come back. Its ``stats`` record
carries its own counters and the device's bus counters (:data:`hil.drivers.can.port.BUS_COUNTERS`).
"""

from __future__ import annotations

import math
from math import floor

from hil.bus.schemas import Record
from hil.drivers.can import dbc as dbcs
from hil.drivers.can.codec import Codec
from hil.drivers.can.frame import Frame, copy_frame
from hil.drivers.can.port import CanPort
from hil.node import Node, NodeError, Params, nested_params
from hil.time import Duration
from hil.time.duration import to_ns

COMMAND = "MotorCommand"
FEEDBACK = "EncoderFeedback"
TWO_PI = 2.0 * math.pi
#: Count-noise draws taken from the generator at a time.
NOISE_BLOCK = 256


@nested_params("MotorEncoder.Params")
class MotorEncoderParams(Params):
    device: str
    #: DBC with MotorCommand and EncoderFeedback; default: hil's own motor.dbc.
    dbc: str | None = None
    R: float = 2.0  # armature resistance [ohm]
    L: float = 1.0e-3  # armature inductance [H]
    Kt: float = 0.4  # torque constant [N m / A]
    Ke: float = 0.4  # back-EMF constant [V s / rad]
    J: float = 2.0e-3  # rotor + load inertia [kg m^2]
    b: float = 2.0e-3  # viscous friction [N m s / rad]
    load_torque: float = 0.0  # constant load [N m]
    supply_voltage: float = 12.0  # the driver saturates the command to +- this [V]
    counts_per_rev: int = 16384
    noise_counts: float = 0.0  # std of the count noise [counts]
    slip: float = 0.0  # fraction of the shaft motion the encoder misses (0..1)
    command_timeout: Duration = "100ms"  # watchdog; 0 disables it
    stats_period: Duration = "100ms"  # how often the ``stats`` Record is published; 0 = never
    #: Take the motor's physics from an FMU instead (a path, or a built-in plant such as ``dc_motor``,
    #: with inputs V and tau_load and outputs omega, theta, i); R..b above are then unused.
    fmu: str | None = None
    #: Start values of the FMU's parameters (e.g. {J: 2.0e-3, b: 2.0e-3}).
    fmu_parameters: dict[str, float] = {}
    #: Also write this ECU's own candump log (the driver's log already holds every frame of the bus).
    can_log: bool = False


class MotorEncoder(Node):
    """Emulated motor ECU: MotorCommand in, EncoderFeedback out, DC-motor ground truth on the hil bus."""

    Params = MotorEncoderParams

    period = "1ms"
    device_kind = "can"

    def setup(self) -> None:
        p = self.params
        if not 0.0 <= p.slip < 1.0:
            raise ValueError(f"{self.name}: slip must be in [0, 1), got {p.slip}")
        if p.R <= 0 or p.L <= 0 or p.J <= 0:
            raise ValueError(f"{self.name}: R, L and J must be positive")
        self.db = dbcs.load(dbcs.resolve(p.dbc, self.ctx) if p.dbc else dbcs.MOTOR_DBC)
        try:
            self._cmd = self.db.get_message_by_name(COMMAND)
            self._fb = self.db.get_message_by_name(FEEDBACK)
        except KeyError as exc:
            raise NodeError(f"{self.name}: the DBC needs messages {COMMAND} and {FEEDBACK}: {exc}") from exc
        count_max = self._fb.get_signal_by_name("Count").maximum
        if count_max is not None and p.counts_per_rev > count_max + 1:
            raise ValueError(f"{self.name}: counts_per_rev {p.counts_per_rev} does not fit the Count signal (max {count_max})")
        self._cmd_key = self._cmd.frame_id
        self._cmd_len = self._cmd.length
        self._cmd_ext = bool(self._cmd.is_extended_frame)
        #: What every feedback frame is but its payload (a step copies it: cheaper than a new frame).
        self._fb_frame = Frame(arbitration_id=self._fb.frame_id, is_extended_id=bool(self._fb.is_extended_frame),
                               data=bytes(self._fb.length), check=False)
        self._fb_codec, self._cmd_codec = Codec(self._fb), Codec(self._cmd)  # (cantools' bytes and values)
        self._timeout_ns = to_ns(p.command_timeout)
        self.omega_out = self.output("omega", unit="rad/s")
        self.theta_out = self.output("theta", unit="rad")
        self.current_out = self.output("current", unit="A")
        self.voltage_out = self.output("voltage", unit="V")
        self.stats_out = self.output("stats", Record)
        self.stats: dict[str, int] = dict.fromkeys(
            ("received", "sent", "commands", "ignored", "wrong_length", "decode_error", "watchdog_trips"), 0
        )
        self._stats_period = to_ns(p.stats_period)
        self.plant = None
        self.port: CanPort = self.device(p.device, "can", log=p.can_log)

    def open(self) -> None:
        p = self.params
        if p.fmu is not None:
            from hil.drivers.plant.model import FmuModel
            from hil.drivers.plant.resolve import resolve_fmu

            from hil.drivers.plant.seed import fmu_seed

            self.plant = FmuModel(resolve_fmu(p.fmu, self.ctx), instance_name=self.name,
                                  start_values=dict(p.fmu_parameters), seed=fmu_seed(self.ctx))
            self._plant_in = self.plant.block(["V", "tau_load"])
            self._plant_out = self.plant.block(["i", "omega", "theta"])

    def start(self, t_ns: int) -> None:
        self._next_stats = t_ns + self._stats_period if self._stats_period > 0 else None
        self.i = 0.0
        self.omega = 0.0
        self.theta = 0.0
        self.theta_enc = 0.0
        self.voltage = 0.0  # applied
        self.fault = False
        self.counter = 0
        self._command = 0.0  # last commanded (enabled, saturated) voltage
        self._t = t_ns
        self._last_cmd_ns = t_ns
        self._rng = self.ctx.rng
        self._draws: list[float] = []  # standard normal draws not yet used, the next one last
        self._phi_cache: dict = {}
        self._phi_dt, self._phi_params, self._phi = None, None, None  # the last transition looked up
        if self.plant is not None:
            self.plant.initialize(t_ns)
            self.i, self.omega, self.theta = self._plant_out.get()
        elif self.ctx.period_ns > 0:  # the expm (and scipy's import) now, not in the first real-time step
            self._transition(self.ctx.period_ns)

    # -- model -----------------------------------------------------------------------------------
    def _transition(self, dt_ns: int) -> tuple:
        """Exact zero-order-hold discretisation of the linear motor over ``dt_ns`` (cached per step length).

        State (i, omega, theta), inputs (V, load torque): z' = Phi z + Gamma u, from expm of the augmented
        system. Exact for any step, and ~1 us instead of Python RK4 substeps.
        """
        p = self.params
        if dt_ns == self._phi_dt and p is self._phi_params:  # the usual: the same step, the same parameters
            return self._phi
        key = (dt_ns, p.R, p.L, p.Kt, p.Ke, p.J, p.b)
        cached = self._phi_cache.get(key)
        if cached is None:
            import numpy as np
            from scipy.linalg import expm

            m = np.zeros((5, 5))
            m[0, 0], m[0, 1], m[0, 3] = -p.R / p.L, -p.Ke / p.L, 1.0 / p.L
            m[1, 0], m[1, 1], m[1, 4] = p.Kt / p.J, -p.b / p.J, -1.0 / p.J
            m[2, 1] = 1.0
            e = expm(m * (dt_ns / 1e9))
            cached = self._phi_cache[key] = tuple(tuple(float(x) for x in row) for row in e[:3])
        self._phi_dt, self._phi_params, self._phi = dt_ns, p, cached
        return cached

    def integrate(self, dt_ns: int) -> None:
        """Advance the motor by ``dt_ns`` at the applied voltage (exact for the linear model)."""
        if dt_ns <= 0:
            return
        if self.plant is not None:
            self._plant_in.set([self.voltage, self.params.load_torque])
            self.plant.do_step(self._t, dt_ns / 1e9)
            i, w, th_new = self._plant_out.get()
            self.theta_enc += (th_new - self.theta) * (1.0 - self.params.slip)
            self.i, self.omega, self.theta = i, w, th_new
            return
        (a00, a01, _, b00, b01), (a10, a11, _, b10, b11), (a20, a21, _, b20, b21) = self._transition(dt_ns)
        i, w, th, v, tl = self.i, self.omega, self.theta, self.voltage, self.params.load_torque
        i, w, th_new = (a00 * i + a01 * w + b00 * v + b01 * tl,
                        a10 * i + a11 * w + b10 * v + b11 * tl,
                        th + a20 * i + a21 * w + b20 * v + b21 * tl)
        self.theta_enc += (th_new - th) * (1.0 - self.params.slip)
        self.i, self.omega, self.theta = i, w, th_new

    def count(self) -> int:
        """The encoder's count now, modulo counts_per_rev (noise drawn per reading)."""
        p = self.params
        c = floor(self.theta_enc * p.counts_per_rev / TWO_PI)
        if p.noise_counts > 0.0:
            # rng.normal(0.0, std), bit for bit (numpy: loc + scale * a standard normal), from draws taken a
            # block at a time: one call into numpy costs more than the whole count (the block's draws are
            # the same as one at a time; nothing else draws from this generator)
            z = self._draws
            if not z:
                z = self._draws = self._rng.standard_normal(NOISE_BLOCK).tolist()
                z.reverse()
            c += int(round(0.0 + p.noise_counts * z.pop()))
        return c % p.counts_per_rev

    # -- step --------------------------------------------------------------------------------------
    def step(self, t_ns: int) -> None:
        p = self.params
        self.integrate(t_ns - self._t)
        self._t = t_ns
        for frame in self.port.receive():
            self._on_frame(frame, t_ns)
        if self._timeout_ns > 0 and t_ns - self._last_cmd_ns > self._timeout_ns:
            if not self.fault:
                self.stats["watchdog_trips"] += 1
            self.fault = True
            self.voltage = 0.0
        else:
            self.fault = False
            self.voltage = self._command
        data = self._fb_codec.encode({"Count": self.count(), "Fault": int(self.fault), "Counter": self.counter}, True)
        self.counter = (self.counter + 1) & 0xF
        frame = copy_frame(self._fb_frame, 0.0, None, True)
        frame.data = bytearray(data)
        frame.dlc = len(frame.data)
        if self.port.send(frame, t_ns):
            self.stats["sent"] += 1
        self.omega_out.publish_value(self.omega)
        self.theta_out.publish_value(self.theta)
        self.current_out.publish_value(self.i)
        self.voltage_out.publish_value(self.voltage)
        if self._next_stats is not None and t_ns >= self._next_stats:
            self.stats_out.publish(fields={**self.stats, **self.port.bus_stats()})
            while self._next_stats <= t_ns:
                self._next_stats += self._stats_period

    def _on_frame(self, frame: Frame, t_ns: int) -> None:
        self.stats["received"] += 1
        if frame.arbitration_id != self._cmd_key or frame.is_extended_id != self._cmd_ext:
            self.stats["ignored"] += 1
            return
        if len(frame.data) != self._cmd_len:
            self.stats["wrong_length"] += 1
            return
        try:
            values = self._cmd_codec.decode(frame.data)
            v = float(values["Voltage"]) if int(values.get("Enable", 1)) else 0.0
        except Exception:
            self.stats["decode_error"] += 1
            return
        s = self.params.supply_voltage
        self._command = min(max(v, -s), s)
        self._last_cmd_ns = t_ns
        self.stats["commands"] += 1

    def stop(self) -> None:
        if getattr(self, "plant", None) is not None:
            self.plant.close()
