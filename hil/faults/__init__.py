"""Fault operators on a link, applied in simulated time with their own seeded random stream.

Each operator sees a sample (publication time, payload, latency so far) while its window is active and
returns what reaches the consumer: nothing (drop), the sample (maybe changed or later), or two (duplicate).
Random draws happen only for samples inside the window, in sequence order, so the outcome is the same in
every process layout.
"""

from __future__ import annotations

import math
import zlib
from typing import Any, Literal

import msgspec
import numpy as np

from hil.time.duration import Duration, to_ns

Delivery = tuple[bytes, int]  # (payload, latency in ns)


class Fault(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """A fault on the link into an input (``on: node/input``), active from the event's ``at`` to its ``until``."""

    on: str
    kind: Literal["delay", "jitter", "drop", "duplicate", "freeze", "noise", "bias"]
    #: delay: extra latency; jitter: the maximum extra latency (uniform); drop/duplicate: probability.
    delay: Duration = 0
    jitter: Duration = 0
    probability: float = 1.0
    #: noise: standard deviation; bias: the offset added. In the field's unit.
    std: float = 0.0
    bias: float = 0.0
    #: For noise, bias and freeze on structured payloads: which numeric field (default: every number).
    field: str | None = None

    def __post_init__(self) -> None:
        # Checked where written, so a run never meets a fault it cannot apply.
        for name in ("delay", "jitter"):
            if to_ns(getattr(self, name)) < 0:
                raise ValueError(f"{name}: must not be negative, got {getattr(self, name)!r}")
        if not 0.0 <= self.probability <= 1.0:
            raise ValueError(f"probability: must be between 0 and 1, got {self.probability!r}")
        if not (math.isfinite(self.std) and self.std >= 0):
            raise ValueError(f"std: must be a finite number >= 0, got {self.std!r}")
        if not math.isfinite(self.bias):
            raise ValueError(f"bias: must be a finite number, got {self.bias!r}")


def _map_numbers(obj: Any, fn, field: str | None, prefix: str = "") -> Any:
    """Apply ``fn`` to the numbers of a decoded payload: all of them, or those under the dotted ``field``."""
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            path = f"{prefix}{k}"
            hit = field is None or field == path or field.startswith(path + ".")
            out[k] = _map_numbers(v, fn, None if field == path else field, path + ".") if hit else v
        return out
    if isinstance(obj, list):
        return [_map_numbers(v, fn, field, prefix) for v in obj]
    if isinstance(obj, float) or (isinstance(obj, int) and not isinstance(obj, bool)):
        return fn(float(obj))
    return obj


class FaultOp:
    def __init__(self, spec: Fault, t_on: int, t_off: int | None, seed: int, index: int):
        self.spec, self.t_on, self.t_off = spec, t_on, t_off
        self.rng = np.random.default_rng([seed, zlib.crc32(spec.on.encode()), index])
        self.frozen: bytes | None = None

    def active(self, t_pub: int) -> bool:
        return t_pub >= self.t_on and (self.t_off is None or t_pub < self.t_off)

    def apply(self, t_pub: int, deliveries: list[Delivery], last_before: bytes | None) -> list[Delivery]:
        s = self.spec
        if s.kind == "drop":
            return [] if self.rng.random() < s.probability else deliveries
        if s.kind == "duplicate":
            return deliveries + deliveries if self.rng.random() < s.probability else deliveries
        if s.kind == "delay":
            return [(p, lat + to_ns(s.delay)) for p, lat in deliveries]
        if s.kind == "jitter":
            extra = int(self.rng.integers(0, to_ns(s.jitter) + 1))
            return [(p, lat + extra) for p, lat in deliveries]
        if s.kind == "freeze":
            if self.frozen is None:
                self.frozen = last_before
            return deliveries if self.frozen is None else [(self.frozen, lat) for _, lat in deliveries]
        if s.kind in ("noise", "bias"):
            out = []
            for payload, lat in deliveries:
                doc = msgspec.json.decode(payload)
                if s.kind == "noise":
                    fn = lambda x: x + float(self.rng.normal(0.0, s.std))  # noqa: E731
                else:
                    fn = lambda x: x + s.bias  # noqa: E731
                out.append((msgspec.json.encode(_map_numbers(doc, fn, s.field)), lat))
            return out
        raise ValueError(f"unknown fault kind {s.kind!r}")  # pragma: no cover - the schema forbids it
