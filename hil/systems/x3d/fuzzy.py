"""``x3d.fuzzy``: the paper's Mamdani fuzzy controllers for the X3D (Shakeel et al. 2022, §3.3, Table 4).

Six fuzzy controllers, FC(X), FC(Y), FC(Z), FC(φ), FC(θ), FC(ψ), each with inputs e = desired − measured
and de (its rate), three terms N, Z, P on each input and on the output, and the rule tables of Table 4.
The cascade is the PID's (:mod:`hil.systems.x3d.cascade`, ``attitude_output: torque``): FC(X)/FC(Y) give
accelerations turned into attitude set-points, FC(φ)/FC(θ)/FC(ψ) torques on the Table 2 rigid body
whose rates are the rate command, FC(Z) the thrust beyond hover.

What the paper leaves open, each a parameter ([I] in the digest): triangular terms N = (−1, −1, 0),
Z = (−1, 0, 1), P = (0, 1, 1) on inputs normalised by their universe (e: ``e_range``, de: ``de_range``,
the paper's [−1, 1] and [−3, 3]; clipped to it), MATLAB's defaults (AND = min, implication = min,
aggregation = max, centroid), and the output gains, set so that each
controller's output at the edge of the e universe (de = 0) is what a P gain ``k_*`` would give there
(default Table 3's K_P). Near the set-point a min-max-centroid Mamdani controller has almost no gain
(the output grows with e², the centroid barely moves while Z dominates): it is softer than the PID
there, and that is where their responses part.

``z_psi_rules``: Table 4's second table (FC(Z), FC(ψ)) as printed gives N at e = de = 0, i.e. a non-zero
output at equilibrium, and contradicts the paper's own rule "(N, N) -> N" (digest pitfall 7):
``as_printed`` uses it anyway, ``pd_standard`` (default) the first table for every controller.

The engine is this module's (:class:`Mamdani`, an exact centroid in plain floats): scikit-fuzzy's
ControlSystemSimulation is far too slow for 100 Hz (bench/bench_control.py, docs/PERFORMANCE.md).
"""

from __future__ import annotations

from typing import Literal

import msgspec
import numpy as np

from hil.node import NodeError

from .quad import Derivative, QuadController, QuadParams, QuadState, TorqueToRate, clip, ebh

N, Z, P = 0, 1, 2
_TERM = {"N": N, "Z": Z, "P": P}


def _table(rows: dict[str, str]) -> np.ndarray:
    """Table 4's layout (rows: de = P, Z, N; columns: e = P, Z, N) -> out[e, de] as term indices."""
    out = np.zeros((3, 3), dtype=np.intp)
    for de, row in rows.items():
        for e, term in zip("PZN", row.split()):
            out[_TERM[e], _TERM[de]] = _TERM[term]
    return out


#: Table 4, FC(X), FC(Y), FC(φ), FC(θ): the classic antisymmetric PD rule base.
PD_RULES = _table({"P": "P P Z", "Z": "P Z N", "N": "Z N N"})
#: Table 4, FC(Z), FC(ψ), as printed.
Z_PSI_AS_PRINTED = _table({"P": "Z Z N", "Z": "Z N P", "N": "N P P"})


def memberships(x: float) -> tuple[float, float, float]:
    """Degrees of N, Z, P (triangles at −1, 0, 1 with shoulders) of an input normalised to [−1, 1]."""
    x = -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)
    return (-x if x < 0.0 else 0.0, 1.0 - abs(x), x if x > 0.0 else 0.0)


def _half(a: float, b: float) -> tuple[float, float]:
    """∫g and ∫v·g over [0, 1] of g(v) = max(min(a, 1 − v), min(b, v)): Z clipped at a, the side term at b.

    The first piece only falls and the second only rises, so g is the first up to their crossing c and
    the second after it; each piece is a clipped line with a closed-form integral."""
    c = (a if a <= 0.5 else 0.5) if a <= b else (1.0 - b if b <= 0.5 else 0.5)
    k1 = 1.0 - a  # where min(a, 1 − v) starts to fall
    if c <= k1:
        area, moment = a * c, a * c * c * 0.5
    else:
        area = a * k1 + (a * a - (1.0 - c) ** 2) * 0.5
        moment = a * k1 * k1 * 0.5 + (c * c * 0.5 - c ** 3 / 3.0) - (k1 * k1 * 0.5 - k1 ** 3 / 3.0)
    if c >= b:  # min(b, v) is flat on [c, 1]
        area += b * (1.0 - c)
        moment += b * (1.0 - c * c) * 0.5
    else:
        area += (b * b - c * c) * 0.5 + b * (1.0 - b)
        moment += (b ** 3 - c ** 3) / 3.0 + b * (1.0 - b * b) * 0.5
    return area, moment


def centroid(s_n: float, s_z: float, s_p: float) -> float:
    """Exact centroid of max(min(s_N, N), min(s_Z, Z), min(s_P, P)) over [−1, 1] (N, Z, P the output terms)."""
    ap, mp = _half(s_z, s_p)  # u in [0, 1]
    an, mn = _half(s_z, s_n)  # u in [−1, 0], mirrored
    return (mp - mn) / (ap + an)


class Mamdani:
    """Two-input, three-term Mamdani controllers (AND = min, implication = min, aggregation = max, centroid).

    ``rules[k][i_e, i_de]`` is controller k's output term; ``__call__(e, de)`` takes inputs normalised to
    the universe (one per controller) and returns the crisp outputs in [−1, 1]. The centroid is exact
    (:func:`centroid`), not sampled on a grid, and everything is plain float arithmetic: a few dozen
    operations per controller cost less than numpy's per-call overhead (bench/bench_control.py)."""

    def __init__(self, rules: list[np.ndarray]):
        self.rules = [[(i, j, int(t[i, j])) for i in range(3) for j in range(3)] for t in rules]

    def __call__(self, e, de) -> list[float]:
        out = []
        for rules, ek, dek in zip(self.rules, e, de):
            me, mde = memberships(ek), memberships(dek)
            st = [0.0, 0.0, 0.0]
            for i, j, t in rules:
                w = me[i] if me[i] < mde[j] else mde[j]  # AND = min
                if w > st[t]:
                    st[t] = w  # aggregation = max (implication = min clips term t at w)
            out.append(centroid(st[0], st[1], st[2]))
        return out


def full_scale(engine: Mamdani, k: int) -> float:
    """Controller k's output at e = +1 (the universe's edge), de = 0."""
    n = len(engine.rules)
    return engine([1.0 if i == k else 0.0 for i in range(n)], [0.0] * n)[k]


class X3DFuzzyParams(QuadParams):
    z_psi_rules: Literal["pd_standard", "as_printed"] = "pd_standard"
    #: Universes (half-widths) of e and de: position (m, m/s), altitude, attitude (rad, rad/s).
    #: (They map onto the paper's universes; its [−1, 1] / [−3, 3] are in scaled units, and the scaling
    #: gains are not given. These keep the X3D stable with the Table 3 full-scale gains [I].)
    e_range: list[float] = msgspec.field(default_factory=lambda: [1.0, 1.0, 0.2])
    de_range: list[float] = msgspec.field(default_factory=lambda: [0.5, 0.5, 1.0])
    #: Small-signal proportional gains: x/y (m/s² per m), z (N per m), attitude (N·m per rad); Table 3's K_P.
    k_xy: float = 2.0
    k_z: float = 1.5
    k_att: float = 1.0
    inertia: list[float] = msgspec.field(default_factory=lambda: [0.022, 0.022, 0.0018])
    tilt_max: float = 0.35


class X3DFuzzy(QuadController):
    """The paper's Mamdani fuzzy controllers for the X3D (Shakeel et al. 2022, Table 4)."""

    Params = X3DFuzzyParams

    def setup(self) -> None:
        super().setup()
        p = self.params
        if len(p.e_range) != 3 or len(p.de_range) != 3 or min(p.e_range + p.de_range) <= 0:
            raise NodeError(f"{self.name}: e_range and de_range need three positive half-widths "
                            "(position, altitude, attitude)")
        zpsi = Z_PSI_AS_PRINTED if p.z_psi_rules == "as_printed" else PD_RULES
        self.outer = Mamdani([PD_RULES, PD_RULES, zpsi])  # X, Y, Z
        self.inner = Mamdani([PD_RULES, PD_RULES, zpsi])  # φ, θ, ψ
        # output gains: at the universe's edge the output equals k times the error there
        fs = full_scale(self.outer, 0)
        self.g_outer = (p.k_xy * p.e_range[0] / fs, p.k_xy * p.e_range[0] / fs, p.k_z * p.e_range[1] / fs)
        self.g_inner = p.k_att * p.e_range[2] / fs
        self.e_scale = (1.0 / p.e_range[0], 1.0 / p.e_range[0], 1.0 / p.e_range[1])
        self.de_scale = (1.0 / p.de_range[0], 1.0 / p.de_range[0], 1.0 / p.de_range[1])
        self.body = TorqueToRate(p.inertia, p.rate_max, p.yaw_rate_max)

    def start(self, t_ns: int) -> None:
        self.d = [Derivative() for _ in range(3)]
        self.last_t: int | None = None
        self.body.reset()

    def control(self, t_ns: int, s: QuadState) -> tuple[float, float, float, float]:
        p = self.params
        dt = (t_ns - self.last_t) / 1e9 if self.last_t is not None else 0.0
        self.last_t = t_ns
        es, ds = self.e_scale, self.de_scale
        e = ((s.x_ref - s.x) * es[0], (s.y_ref - s.y) * es[1], (s.z_ref - s.z) * es[2])
        de = (-s.vx * ds[0], -s.vy * ds[1], -s.vz * ds[2])
        ux, uy, dthrust = (u * g for u, g in zip(self.outer(e, de), self.g_outer))
        pitch_d = clip(ux / p.g, p.tilt_max)
        roll_d = -clip(uy / p.g, p.tilt_max)
        ea = (roll_d - s.roll, pitch_d - s.pitch, -s.yaw_err)
        dea = [self.d[k].update(s.t_att, ea[k]) for k in range(3)]
        inv_e, inv_de = 1.0 / p.e_range[2], 1.0 / p.de_range[2]
        tau = [u * self.g_inner for u in self.inner([v * inv_e for v in ea], [v * inv_de for v in dea])]
        w = [self.body.update(k, tau[k], dt) for k in range(3)]
        return (*ebh(s.roll, s.pitch, w[0], w[1], w[2]), dthrust)
