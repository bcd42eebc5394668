"""``MeIntegrator``: a model-exchange FMU integrated by fmpy's ``ForwardEuler`` or ``CVodeSolver``, with
FMI's event handling (state, time and step events; discrete inputs set at an event).

The solver keeps its state (step size, history) from one communication step to the next, as a solver does
over one long simulation; it restarts only after an event.
"""

from __future__ import annotations

import math
from ctypes import c_int, c_void_p
from typing import TYPE_CHECKING, Any, Sequence

if TYPE_CHECKING:
    from .block import Block
    from .model import FmuModel


def _cvode_set_stop_time() -> Any:
    """SUNDIALS' ``CVodeSetStopTime`` from the library fmpy loaded (fmpy does not bind it)."""
    from fmpy.sundials.libraries import sundials_cvode
    from fmpy.sundials.sundials_types import sunrealtype

    fn = sundials_cvode.CVodeSetStopTime
    fn.argtypes, fn.restype = [c_void_p, sunrealtype], c_int
    return fn


class _NoInput:
    """The ``input`` that fmpy's solvers call back: our inputs are held constant over a communication step."""

    def apply(self, *args: Any, **kwargs: Any) -> None:
        pass


class MeIntegrator:
    """The model-exchange side of one :class:`FmuModel`: ``solver`` ``cvode`` or ``euler`` (``solver_step``:
    the Euler step, default the communication step)."""

    def __init__(self, model: "FmuModel", solver: str, solver_step: float | None):
        self.model, self.solver_name, self.solver_step = model, solver, solver_step
        self.next_event = math.inf
        self._solver: Any = None
        self._stop_at: Any = None
        self._need_completed = False
        self.restart = False

    def event_iteration(self) -> None:
        """In event mode: update the discrete states until they settle; the FMU may ask to terminate."""
        m = self.model
        fmu = m._fmu
        needed, terminate = True, False
        while needed and not terminate:
            if m._fmi3:
                r = m._check("fmi3UpdateDiscreteStates", fmu.updateDiscreteStates)
            else:
                r = m._check("fmi2NewDiscreteStates", fmu.newDiscreteStates)
            needed, terminate = r[0], r[1]
            self.next_event = r[5] if r[4] else math.inf
        if terminate:
            m._terminated(m.time)

    def leave_event_mode(self) -> None:
        """The event iteration, then back to continuous-time mode."""
        self.event_iteration()
        self.model._check("fmi3EnterContinuousTimeMode" if self.model._fmi3 else "fmi2EnterContinuousTimeMode",
                          self.model._fmu.enterContinuousTimeMode)

    def set_at_event(self, block: "Block", values: Sequence[Any]) -> None:
        """Discrete variables change at an event: event mode, set, the event iteration, the solver restarts."""
        m = self.model
        m._check("fmi3EnterEventMode" if m._fmi3 else "fmi2EnterEventMode", m._fmu.enterEventMode)
        block.set(values)
        self.leave_event_mode()
        self.restart = True

    def setup(self) -> None:
        """The solver, once the FMU is initialized (in continuous-time mode)."""
        m = self.model
        fmu, md = m._fmu, m.md
        args = dict(nx=md.numberOfContinuousStates, nz=md.numberOfEventIndicators,
                    get_x=fmu.getContinuousStates, set_x=fmu.setContinuousStates,
                    get_dx=fmu.getContinuousStateDerivatives if m._fmi3 else fmu.getDerivatives,
                    get_z=fmu.getEventIndicators, input=_NoInput())
        from fmpy.simulation import ForwardEuler

        if self.solver_name == "euler":
            self._solver = ForwardEuler(**args)
            self._stop_at = None
        else:
            from fmpy.sundials import CVodeSolver

            self._solver = CVodeSolver(get_nominals=fmu.getNominalsOfContinuousStates, set_time=fmu.setTime,
                                       startTime=m.time, relativeTolerance=m.tolerance or 1e-5, **args)
            self._stop_at = _cvode_set_stop_time()
        self._need_completed = bool(md.modelExchange.needsCompletedIntegratorStep)
        self.restart = False

    def close(self) -> None:
        self._solver = None

    def step(self, t: float, h: float) -> None:
        """Integrate over [t, t + h], stopping at every event on the way (and never past t + h)."""
        m, solver = self.model, self._solver
        t_end = t + h
        if self.restart:
            m._check("reset solver", lambda: solver.reset(t))
            self.restart = False
        if self._stop_at is not None:  # never step past t_end: the inputs may change there
            self._stop_at(solver.cvode_mem, t_end)
        max_h = self.solver_step if (self.solver_name == "euler" and self.solver_step) else h
        eps = 1e-12 * max(1.0, abs(t_end))
        time = t
        while time < t_end - eps:
            t_next = min(t_end, time + max_h, self.next_event)
            if t_end - t_next < eps:
                t_next = t_end
            state_event, roots, time = m._check("solver step", lambda: solver.step(time, t_next))
            if self._stop_at is not None:  # CVode's return at the stop time is no event: only a root is
                state_event = bool(roots.any())
            self._after_solver_step(time, state_event, eps)
        m.time = t_end

    def _after_solver_step(self, time: float, state_event: bool, eps: float) -> None:
        """The FMU at the solver's ``time``: a completed integrator step, and an event if one is due there."""
        m = self.model
        fmu = m._fmu
        m._check("setTime", lambda: fmu.setTime(time))
        m.time = time
        step_event = False
        if self._need_completed:
            step_event, terminate = m._check("completedIntegratorStep", fmu.completedIntegratorStep)
            if terminate:
                m._terminated(time)
        if state_event or step_event or abs(time - self.next_event) <= eps:
            m._check("enterEventMode", fmu.enterEventMode)
            self.event_iteration()
            m._check("enterContinuousTimeMode", fmu.enterContinuousTimeMode)
            m._check("reset solver", lambda: self._solver.reset(time))
