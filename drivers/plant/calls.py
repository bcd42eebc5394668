"""The hot FMI calls of one FMU instance with their arguments bound: a block's get/set and the step.

``ValuesCall`` is ``fmi2Get<Type>``/``fmi2Set<Type>`` (``fmi3...``: with ``nValues``) of fixed value references
and a fixed value buffer (``values_call``: as a plain callable); ``StepCall`` is ``fmi2DoStep``/``fmi3DoStep`` with noSetFMUStatePriorToCurrentPoint
true (FMI 3: its four out-arguments bound). ``call()`` returns the FMI status; the caller checks it.

Compiled (setup.py's HOT, with ``calls.pxd``), a call goes straight through the C function pointer of the
library fmpy loaded, its arguments C values held for the run: no ctypes argument conversion, ~1.8 k
instructions a call less (docs/PERFORMANCE.md). As Python it is the same call through ctypes, the function
object without fmpy's argtypes and every argument bound as a C type. The buffers are the caller's ctypes
arrays either way (the call keeps them alive); the caller keeps the instance open while it calls.
"""

from __future__ import annotations

from ctypes import addressof, byref, c_bool, c_double, c_int, c_size_t, c_void_p, cast
from functools import partial
from typing import Any, Callable

try:
    import cython
except ImportError:  # (pure Python without Cython installed)
    COMPILED = False
else:  # (compiled, Cython's compile-time constant; as Python, its shadow module's False)
    COMPILED = cython.compiled


def _address(fn: Any) -> int:
    """The C function pointer of a ctypes function object."""
    return cast(fn, c_void_p).value


class ValuesCall:
    """``fmiXGet/Set<Type>(instance, vr[], nvr, values[] [, nValues])`` of one instance, every argument bound.

    ``fn`` is the ctypes function (restype ``c_int``), ``instance`` the instance pointer (an int), ``vrs`` and
    ``values`` ctypes arrays of ``n`` value references and of their values (scalars: one value each)."""

    def __init__(self, fn: Any, instance: int, vrs: Any, n: int, values: Any, fmi3: bool):
        self._keep = (fn, vrs, values)
        self._fn = _address(fn)
        self._instance = instance
        self._vrs = addressof(vrs)
        self._values = addressof(values)
        self._n = n
        self._fmi3 = fmi3
        count = c_size_t(n)
        self._ctypes = partial(fn, c_void_p(instance), vrs, count, values, *((count,) if fmi3 else ()))

    def call(self) -> int:
        if COMPILED:
            if self._fmi3:
                return _hil_fmi3_values(self._fn, self._instance, self._vrs, self._n, self._values)  # noqa: F821
            return _hil_fmi2_values(self._fn, self._instance, self._vrs, self._n, self._values)  # noqa: F821
        return self._ctypes()


def values_call(fn: Any, instance: int, vrs: Any, n: int, values: Any, fmi3: bool) -> Callable[[], int]:
    """A :class:`ValuesCall` as a no-argument callable returning the status: compiled, its ``call``; as Python,
    the bound ctypes call itself (no Python frame between the caller and ctypes)."""
    bound = ValuesCall(fn, instance, vrs, n, values, fmi3)
    return bound.call if COMPILED else bound._ctypes


class StepCall:
    """``fmi2DoStep(instance, t, h, fmi2True)`` or ``fmi3DoStep(instance, t, h, true, &eventHandlingNeeded,
    &terminateSimulation, &earlyReturn, &lastSuccessfulTime)`` of one instance; ``flags`` (FMI 3) are the
    ctypes ``c_bool`` x 3 and ``c_double`` the step writes, which the caller reads."""

    def __init__(self, fn: Any, instance: int, flags: tuple[Any, Any, Any, Any] | None = None):
        self._fn = _address(fn)
        self._instance = instance
        self._fmi3 = flags is not None
        self._keep = (fn, flags)
        self._t, self._h = c_double(), c_double()
        if flags is None:
            self._event = self._terminate = self._early = self._last = 0
            self._ctypes = partial(fn, c_void_p(instance), self._t, self._h, c_int(1))
        else:
            self._event, self._terminate, self._early, self._last = map(addressof, flags)
            self._ctypes = partial(fn, c_void_p(instance), self._t, self._h, c_bool(True), *map(byref, flags))

    def call(self, t: float, h: float) -> int:
        if COMPILED:
            if self._fmi3:
                return _hil_fmi3_step(self._fn, self._instance, t, h, self._event, self._terminate,  # noqa: F821
                                      self._early, self._last)
            return _hil_fmi2_step(self._fn, self._instance, t, h)  # noqa: F821
        self._t.value, self._h.value = t, h
        return self._ctypes()

