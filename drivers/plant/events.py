"""``EventMode``: an FMI 3.0 instance's clocks and event mode -- the calls, not the algorithm, which is
``hil.drivers.fmu.clocked.ClockDriver``'s. ``FmuModel.events`` is one of these.

A step with an event makes several of these calls: they go to the FMU's C functions with their arguments
preallocated (without fmpy's wrappers and per-call arrays each costs one foreign call). A caller that makes
the same call every event takes it once from :meth:`EventMode.clock_call` / :meth:`EventMode.binary_io`.
"""

from __future__ import annotations

from ctypes import POINTER, byref, c_bool, c_char, c_char_p, c_double, c_size_t, c_void_p
from functools import partial
from typing import TYPE_CHECKING, Any, Sequence

if TYPE_CHECKING:
    from .model import FmuModel


class EventMode:
    def __init__(self, model: "FmuModel"):
        self.model = model
        m, inst = model, c_void_p(model._c)
        self._flags = [c_bool() for _ in range(5)]
        self._next = c_double()
        self._enter = partial(m._raw("fmi3EnterEventMode"), inst)
        self._step = partial(m._raw("fmi3EnterStepMode"), inst)
        self._update = partial(m._raw("fmi3UpdateDiscreteStates"), inst, *map(byref, self._flags), byref(self._next))
        self._arrays: dict[tuple, tuple] = {}
        from fmpy.fmi3 import fmi3Clock, fmi3Float64, fmi3IntervalQualifier, fmi3ValueReference

        # (fmpy is loaded once an instance exists; an import statement per call costs about a microsecond)
        self._types = fmi3Clock, fmi3Float64, fmi3IntervalQualifier, fmi3ValueReference

    def enter_event_mode(self) -> None:
        st = self._enter()
        if st > 1:
            self.model._fail("fmi3EnterEventMode", st)

    def enter_step_mode(self) -> None:
        st = self._step()
        if st > 1:
            self.model._fail("fmi3EnterStepMode", st)

    def update_discrete_states(self) -> None:
        """The event iteration (``fmi3UpdateDiscreteStates`` until it settles); may raise FmuTerminated."""
        m = self.model
        needed, terminate = self._flags[0], self._flags[1]
        needed.value = True
        while needed.value:
            st = self._update()
            if st > 1:
                m._fail("fmi3UpdateDiscreteStates", st)
            if terminate.value:
                m._terminated(m.time)

    def _vr_array(self, vrs: Sequence[int], kind: str) -> tuple:
        """Cached (call, values) for a clock call over ``vrs``."""
        key = (kind, tuple(vrs))
        got = self._arrays.get(key)
        if got is None:
            fmi3Clock, _, _, fmi3ValueReference = self._types
            n = len(vrs)
            refs, values = (fmi3ValueReference * n)(*vrs), (fmi3Clock * n)(*([True] * n))
            fn = self.model._raw("fmi3SetClock" if kind == "set" else "fmi3GetClock")
            got = self._arrays[key] = (partial(fn, c_void_p(self.model._c), refs, c_size_t(n), values), values)
        return got

    def clock_call(self, vrs: Sequence[int], kind: str) -> Any:
        """``set_clocks(vrs)`` (``kind`` "set") or ``get_clocks(vrs)`` ("get") as one prepared call, for a caller
        that makes it every event: ``call()`` ticks the clocks, or returns which ticked (a ctypes array)."""
        call, values = self._vr_array(vrs, kind)
        what = "fmi3SetClock" if kind == "set" else "fmi3GetClock"
        fail = self._fail

        def run() -> Any:
            st = call()
            if st > 1:
                fail(what, vrs, st)
            return values

        return run

    def _fail(self, call: str, vrs: Sequence[int], status: int) -> None:
        names = {c.vr: n for n, c in self.model.clocks.items()}
        self.model._fail(f"{call}({', '.join(names.get(v, str(v)) for v in vrs)})", status)

    def set_clocks(self, vrs: Sequence[int]) -> None:
        """Tick these input clocks (event mode)."""
        call, _ = self._vr_array(vrs, "set")
        st = call()
        if st > 1:
            self._fail("fmi3SetClock", vrs, st)

    def get_clocks(self, vrs: Sequence[int]) -> list[bool]:
        """Which of these output clocks ticked (reading an output clock resets it)."""
        call, out = self._vr_array(vrs, "get")
        st = call()
        if st > 1:
            self._fail("fmi3GetClock", vrs, st)
        return out[:]

    def get_intervals(self, vrs: Sequence[int]) -> list[tuple[float, int]]:
        """``(interval s, qualifier)`` of these clocks: 0 not yet known, 1 unchanged, 2 changed."""
        _, fmi3Float64, fmi3IntervalQualifier, fmi3ValueReference = self._types
        m, n = self.model, len(vrs)
        iv, q = (fmi3Float64 * n)(), (fmi3IntervalQualifier * n)()
        st = m._fmu._functions["fmi3GetIntervalDecimal"](m._c, (fmi3ValueReference * n)(*vrs), n, iv, q)
        if st > 1:
            self._fail("fmi3GetIntervalDecimal", vrs, st)
        return [(iv[k], int(q[k])) for k in range(n)]

    def get_shifts(self, vrs: Sequence[int]) -> list[float]:
        _, fmi3Float64, _, fmi3ValueReference = self._types
        m, n = self.model, len(vrs)
        out = (fmi3Float64 * n)()
        st = m._fmu._functions["fmi3GetShiftDecimal"](m._c, (fmi3ValueReference * n)(*vrs), n, out)
        if st > 1:
            self._fail("fmi3GetShiftDecimal", vrs, st)
        return list(out)

    def activate(self, vr: int, t: float) -> None:
        """Scheduled execution: run the model partition of input clock ``vr`` at ``t``."""
        m = self.model
        m.time = t
        st = m._fmu._functions["fmi3ActivateModelPartition"](m._c, vr, t)
        if st > 1:
            self._fail("fmi3ActivateModelPartition", [vr], st)

    def binary_io(self, name: str) -> tuple[Any, Any]:
        """``(set, get)`` of one scalar Binary variable with its buffers prepared (an LS-BUS terminal's
        Rx_Data / Tx_Data, each event): ``set(data: bytes)``, ``get() -> bytes``. ``set`` hands the FMU the
        bytes object's own buffer, kept alive until the next set (the FMU may read it later than the call)."""
        fmi3ValueReference = self._types[3]
        m = self.model
        vr = (fmi3ValueReference * 1)(m.variable(name).vr)
        one, inst = c_size_t(1), c_void_p(m._c)
        # (a c_char_p element takes a bytes object without a copy and keeps it; a char pointer slices to bytes)
        set_size, set_ptr = (c_size_t * 1)(), (c_char_p * 1)()
        get_size, get_ptr = (c_size_t * 1)(), (POINTER(c_char) * 1)()
        setter = partial(m._raw("fmi3SetBinary"), inst, vr, one, set_size, set_ptr, one)
        getter = partial(m._raw("fmi3GetBinary"), inst, vr, one, get_size, get_ptr, one)

        def set_(data: bytes) -> None:
            set_ptr[0] = bytes(data)
            set_size[0] = len(data)
            st = setter()
            if st > 1:
                m._fail(f"fmi3SetBinary({name})", st)

        def get() -> bytes:
            st = getter()
            if st > 1:
                m._fail(f"fmi3GetBinary({name})", st)
            n = get_size[0]
            p = get_ptr[0]
            return p[:n] if n and p else b""

        return set_, get
