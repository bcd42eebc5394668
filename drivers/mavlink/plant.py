"""The X3D plant FMU hosted inside the emulated vehicle's node: loaded, initialised and stepped with the
commands of the previous step, exactly as the ``fmu`` node would (state at ``t``, then the commands set at
``t`` hold until the next step), but with no bus hop between the plant and its autopilot.

This module is the MAVLink driver's only use of the plant-model layer (``FmuModel``, the built FMUs).
"""

from __future__ import annotations

from typing import Any

#: The FMU's outputs the autopilot and the telemetry read (world ENU, body FLU).
STATE_VARS = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "qw", "qx", "qy", "qz",
              "p", "q", "r", "ax", "ay", "az", "gx", "gy", "gz", "thrust")
#: Its rate-command inputs (profile 0): thrust in N, body rates FLU in rad/s.
COMMAND_VARS = ("thrust_cmd", "p_cmd", "q_cmd", "r_cmd")
#: Defaults of the physical parameters the autopilot needs, where the model description has no start value.
_DEFAULTS = {"mass": 0.54, "g": 9.807, "thrust_max": 10.59}


def built_x3d() -> str:
    """The x3d FMU this repository builds."""
    from hil.drivers.plant.build import fmu_path

    return str(fmu_path("x3d"))


class X3DPlant:
    """The quadrotor FMU: :meth:`observe` advances it to ``t`` with the last :attr:`cmd` and reads its state."""

    def __init__(self, path: str, start_values: dict[str, float]):
        from hil.drivers.plant.model import load_model_description, read_variables

        self.path = path
        self.start_values = {"profile": 0, **start_values}
        self.variables = read_variables(load_model_description(path))
        self.physical = {n: self.start_values.get(n, self._default(n)) for n in ("mass", "g", "thrust_max")}
        self.model: Any = None

    def _default(self, name: str) -> float:
        v = self.variables.get(name)
        return float(getattr(v, "start", None) or _DEFAULTS[name])

    def open(self, instance_name: str, seed: int | None = None) -> None:
        """Instantiate it; ``seed`` goes to the FMU's IMU noise unless the start values set ``seed``."""
        from hil.drivers.plant.model import FmuModel

        self.model = FmuModel(self.path, instance_name=instance_name, start_values=self.start_values, seed=seed)

    def initialize(self, t_ns: int) -> None:
        fmu = self.model
        fmu.initialize(t_ns / 1e9)
        self._state = fmu.block(STATE_VARS)
        self._inputs = fmu.block(COMMAND_VARS)
        self._ground = fmu.block(("on_ground",))
        # The blocks' value buffers, read and written in place (compiled, C doubles: plant.pxd)
        for block in (self._state, self._inputs):
            if block.view is None or block.view.format != "d":
                raise ValueError(f"{self.path}: the plant's {', '.join(block.names)} must all be real (64-bit)")
        self._values, self._commands, self._on_ground = self._state.view, self._inputs.view, self._ground.view
        self.cmd = (0.0, 0.0, 0.0, 0.0)
        self.last_t: int | None = None
        #: The state as last read (:data:`STATE_VARS`): one dict for the run, its values replaced at each
        #: :meth:`observe`, which its readers (the autopilot, the telemetry) read within the step. Building a
        #: 23-key dict a step cost twice the update (docs/PERFORMANCE.md).
        self.state = dict.fromkeys(STATE_VARS, 0.0)

    def advance(self, t_ns: int) -> float:
        """Step from the previous call to ``t_ns`` with :attr:`cmd`; the seconds stepped (0 at the first)."""
        last = self.last_t
        if last is not None and t_ns > last:
            cmd, c = self.cmd, self._commands
            c[0], c[1], c[2], c[3] = cmd[0], cmd[1], cmd[2], cmd[3]
            self._inputs.store()
            self.model.do_step(last / 1e9, (t_ns - last) / 1e9)
        self.last_t = t_ns
        return (t_ns - last) / 1e9 if last is not None else 0.0

    def observe(self, t_ns: int) -> tuple[dict[str, float], bool, float]:
        """:meth:`advance` to ``t_ns``, then (:attr:`state`, on the ground, the seconds stepped)."""
        dt = self.advance(t_ns)
        self._state.fetch()
        state, values, names = self.state, self._values, STATE_VARS
        for i in range(len(names)):
            state[names[i]] = values[i]
        self._ground.fetch()
        return state, bool(self._on_ground[0]), dt

    def close(self) -> None:
        if self.model is not None:
            try:
                self.model.close()
            except Exception:
                pass
