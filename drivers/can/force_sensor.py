"""Node type ``can.force_sensor``: an emulated 6-axis force/torque sensor on CAN.

It speaks ``dbc/force_torque.dbc`` (or a DBC with the same messages) through python-can, as a flange
sensor behind a robot's force interface unit would. At every step -- its own sample clock, 1 ms by
default (the robot of Huang & Ishibashi 2024 logs force every ~3.5 ms) -- it samples the true wrench on
its inputs and sends ``FT_Force`` (Fx, Fy, Fz at 0.01 N/LSB) and ``FT_Torque`` (Mx, My, Mz at
0.001 N.m/LSB), both with the sample's ``Seq`` and status bits (``Saturated``, ``Tared``, ``Fault``);
every ``status_period`` an ``FT_Status`` frame (state, error code, temperature with the DBC's -40 degC
offset, sample period, counters). It receives ``FT_Command``: each change of ``TareRequest`` tares once
(the mean of the last 16 readings becomes the zero), ``ClearTare = 1`` removes the tare.

Inputs (sensor frame, SI): ``fx fy fz`` [N] -- the contact force on the flange, e.g. the ``dual_arms``
plant's ``F_sensor`` -- and optionally ``mx my mz`` [N.m]; an unwired input reads 0. The force acts at
``lever`` from the sensor origin, which adds ``lever x F`` to the torque.

Measurement model, per axis: ``reading = clip(quantize(true + zero_offset + drift_bias + noise))``. The
zero offset is drawn once per run (std ``offset_force``/``offset_torque``, from ``ctx.rng``: the same in
every layout) -- an untared sensor reads it at rest; the noise is white Gaussian (``noise_force``,
``noise_torque``); ``full_scale_*`` clip and set ``Saturated`` (and ``FT_Status.OverRange``).

Sensor faults, set from the scenario's timeline as parameter changes (``{at: 6s, param: {ft.stuck:
true}}``, and back): ``full_scale_force`` lowered (saturation), ``stuck`` (the readings freeze; the
sensor reports a gauge fault after ``stuck_detect`` without change, 0 = never), ``drift`` (a bias that
grows at this rate [N/s per axis] while set, and stays when it is cleared -- tare removes it) and
``drop_probability`` (each sample's frames are lost with this probability, drawn from the node's seeded
stream: the ``Seq`` gap shows it). These act on the sensor's CAN frames, which no hil link carries, so
they are the sensor's parameters rather than link faults (``hil.faults``).
"""

from __future__ import annotations

from collections import deque

import can
import numpy as np

from hil.bus.schemas import Record
from hil.drivers.can import dbc as dbcs
from hil.drivers.can.codec import codec
from hil.drivers.can.port import CanPort
from hil.node import Node, NodeError, Params
from hil.time import Duration
from hil.time.duration import to_ns

#: The sensor's messages in the DBC (sent, sent, sent, received).
FORCE, TORQUE, STATUS, COMMAND = "FT_Force", "FT_Torque", "FT_Status", "FT_Command"
FORCE_DBC = dbcs.builtin()["force_torque"]
TARE_SAMPLES = 16
OVER_RANGE, GAUGE_FAULT = 1, 2  # FT_Status.ErrorCode


class ForceSensor(Node):
    """Emulated 6-axis F/T sensor: wrench in, FT_Force/FT_Torque/FT_Status out on CAN, FT_Command in."""

    class Params(Params):
        device: str
        #: DBC with FT_Force, FT_Torque, FT_Status and FT_Command; default: hil's force_torque.dbc.
        dbc: str | None = None
        full_scale_force: float = 200.0  # [N] per axis; beyond it the reading clips and Saturated is set
        full_scale_torque: float = 10.0  # [N.m]
        noise_force: float = 0.05  # [N] std of the white noise per axis
        noise_torque: float = 0.002  # [N.m]
        offset_force: float = 0.5  # [N] std of the zero offset drawn per run (removed by a tare)
        offset_torque: float = 0.02  # [N.m]
        #: Where the force acts, from the sensor origin [m] (torque += lever x F).
        lever: tuple[float, float, float] = (0.0, 0.0, 0.05)
        temperature: float = 25.0  # [degC] reported in FT_Status
        status_period: Duration = "100ms"
        # -- faults (changed from the timeline) --
        stuck: bool = False
        stuck_detect: Duration = "50ms"
        drift: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [N/s] force bias growth while set
        drop_probability: float = 0.0
        #: Also write this sensor's own candump log (the bridge's log already holds every frame).
        can_log: bool = False

    period = "1ms"
    device_kind = "can"

    def setup(self) -> None:
        p = self.params
        self._check(p)
        self.db = dbcs.load(dbcs.resolve(p.dbc, self.ctx) if p.dbc else FORCE_DBC)
        try:
            self._force, self._torque, self._status, self._cmd = (
                self.db.get_message_by_name(n) for n in (FORCE, TORQUE, STATUS, COMMAND))
        except KeyError as exc:
            raise NodeError(f"{self.name}: the DBC needs messages {FORCE}, {TORQUE}, {STATUS} and {COMMAND}: {exc}",
                            where=["params", "dbc"]) from exc
        #: cantools' bytes and values, generated per message (hil.drivers.can.codec)
        self._codecs = {m.name: codec(m) for m in (self._force, self._torque, self._status, self._cmd)}
        self._lsb = np.array([self._force.get_signal_by_name(a).scale for a in ("Fx", "Fy", "Fz")]
                             + [self._torque.get_signal_by_name(a).scale for a in ("Mx", "My", "Mz")])
        self._code_max = (min(self._force.get_signal_by_name(a).maximum for a in ("Fx", "Fy", "Fz")),
                          min(self._torque.get_signal_by_name(a).maximum for a in ("Mx", "My", "Mz")))
        self._check_range(p)
        self.wrench_in = [self.input(n, unit="N") for n in ("fx", "fy", "fz")] + \
                         [self.input(n, unit="N.m") for n in ("mx", "my", "mz")]
        self.stats_out = self.output("stats", Record)
        self.stats: dict[str, int] = dict.fromkeys(
            ("samples", "sent", "dropped", "saturated", "tares", "commands", "ignored", "decode_error"), 0)
        self._status_ns = to_ns(p.status_period)
        self.port: CanPort = self.device(p.device, "can", log=p.can_log)

    @staticmethod
    def _check(p: "ForceSensor.Params") -> None:
        for name in ("full_scale_force", "full_scale_torque"):
            if not getattr(p, name) > 0:
                raise NodeError(f"{name} must be positive, got {getattr(p, name)}", where=["params", name])
        for name in ("noise_force", "noise_torque", "offset_force", "offset_torque"):
            if not getattr(p, name) >= 0:
                raise NodeError(f"{name} must be >= 0, got {getattr(p, name)}", where=["params", name])
        if not 0.0 <= p.drop_probability <= 1.0:
            raise NodeError(f"drop_probability must be in [0, 1], got {p.drop_probability}",
                            where=["params", "drop_probability"])

    def _check_range(self, p: "ForceSensor.Params") -> None:
        for name, code_max in zip(("full_scale_force", "full_scale_torque"), self._code_max):
            if code_max is not None and getattr(p, name) > code_max:
                raise NodeError(f"{name} {getattr(p, name)} is beyond what the DBC's signals carry ({code_max})",
                                where=["params", name])

    def set_param(self, name: str, value) -> None:
        super().set_param(name, value)
        self._check(self.params)
        self._check_range(self.params)

    def _derive(self) -> None:
        p = self._derived = self.params
        self._noise_std = np.array([p.noise_force] * 3 + [p.noise_torque] * 3)
        self._limit = np.array([p.full_scale_force] * 3 + [p.full_scale_torque] * 3)
        self._stuck_detect_ns = to_ns(p.stuck_detect)

    def start(self, t_ns: int) -> None:
        p = self.params
        self._derive()
        self._rng = self.ctx.rng
        self._offset = np.concatenate([self._rng.normal(0.0, p.offset_force, 3),
                                       self._rng.normal(0.0, p.offset_torque, 3)])
        self._bias = np.zeros(6)  # accumulated drift
        self._tare = np.zeros(6)
        self._tared = False
        self._recent: deque[np.ndarray] = deque(maxlen=TARE_SAMPLES)
        self._tare_request: int | None = None
        self._seq = 0
        self._last = np.zeros(6)  # the last reading sent (what a stuck gauge repeats)
        self._last_change = t_ns
        self._t = t_ns
        self._over_range = False  # since the last status frame
        self._next_status = t_ns
        self._tare_count = 0

    # -- model --------------------------------------------------------------------------------------
    def true_wrench(self) -> list[float]:
        fx, fy, fz, mx, my, mz = (0.0 if port.msg is None else port.msg.value for port in self.wrench_in)
        rx, ry, rz = self.params.lever
        return [fx, fy, fz, mx + ry * fz - rz * fy, my + rz * fx - rx * fz, mz + rx * fy - ry * fx]

    def sample(self, t_ns: int) -> tuple[np.ndarray, bool]:
        """This step's reading (before quantisation) and whether it saturated."""
        p = self.params
        if self._derived is not p:  # parameters changed (a fault from the timeline): derive again
            self._derive()
        dt = (t_ns - self._t) / 1e9
        self._t = t_ns
        if any(p.drift):
            self._bias[:3] += np.asarray(p.drift) * dt
        if p.stuck:
            return self._last.copy(), False
        noise = self._rng.standard_normal(6) * self._noise_std
        raw = np.asarray(self.true_wrench()) + self._offset + self._bias + noise
        self._recent.append(raw)
        reading = raw - self._tare
        limit = self._limit
        saturated = bool(np.any(np.abs(reading) > limit))
        return np.clip(reading, -limit, limit), saturated

    # -- step ---------------------------------------------------------------------------------------
    def step(self, t_ns: int) -> None:
        p = self.params
        for frame in self.port.receive():
            self._on_frame(frame)
        reading, saturated = self.sample(t_ns)
        codes = np.round(reading / self._lsb)
        reading = codes * self._lsb
        if not np.array_equal(reading, self._last):
            self._last_change = t_ns
        self._last = reading
        detect = self._stuck_detect_ns
        fault = p.stuck and detect > 0 and t_ns - self._last_change >= detect
        self.stats["samples"] += 1
        if saturated:
            self.stats["saturated"] += 1
            self._over_range = True
        status = {"Seq": self._seq, "Saturated": int(saturated), "Tared": int(self._tared), "Fault": int(fault)}
        self._seq = (self._seq + 1) & 0xFF
        if p.drop_probability > 0.0 and self._rng.random() < p.drop_probability:
            self.stats["dropped"] += 1
        else:
            fx, fy, fz, mx, my, mz = (float(v) for v in reading)
            self._send(self._force, {"Fx": fx, "Fy": fy, "Fz": fz, **status}, t_ns)
            self._send(self._torque, {"Mx": mx, "My": my, "Mz": mz, **status}, t_ns)
        if t_ns >= self._next_status:
            error = GAUGE_FAULT if fault else OVER_RANGE if self._over_range else 0
            self._send(self._status, {
                "State": 2 if fault else 1, "OverRange": int(self._over_range), "Tared": int(self._tared),
                "ErrorCode": error, "Temperature": p.temperature, "SamplePeriod": min(self.ctx.period_ns // 1000, 65535),
                "SaturationCount": min(self.stats["saturated"], 65535), "TareCount": self._tare_count}, t_ns)
            self.stats_out.publish(fields={**self.stats, **self.port.bus_stats()})
            self._over_range = False
            while self._next_status <= t_ns:
                self._next_status += self._status_ns if self._status_ns > 0 else 1 << 62

    def _send(self, message, values: dict, t_ns: int) -> None:
        data = self._codecs[message.name].encode(values, strict=True)
        frame = can.Message(arbitration_id=message.frame_id, is_extended_id=bool(message.is_extended_frame),
                            data=data, check=False)
        if self.port.send(frame, t_ns):
            self.stats["sent"] += 1

    def _on_frame(self, frame: can.Message) -> None:
        if frame.is_error_frame or frame.arbitration_id != self._cmd.frame_id or len(frame.data) != self._cmd.length:
            self.stats["ignored"] += 1
            return
        try:
            cmd = self._codecs[self._cmd.name].decode(frame.data)
        except Exception:
            self.stats["decode_error"] += 1
            return
        self.stats["commands"] += 1
        if int(cmd.get("ClearTare", 0)):
            self._tare[:] = 0.0
            self._tared = False
        request = int(cmd["TareRequest"])
        if self._tare_request is not None and request != self._tare_request and self._recent:
            self._tare = np.mean(self._recent, axis=0)
            self._tared = True
            self._tare_count = (self._tare_count + 1) & 0xFF
            self.stats["tares"] += 1
        self._tare_request = request
