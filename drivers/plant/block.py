"""``Block``: a fixed list of variables of one FMU with their value references and buffers cached (the hot path)."""

from __future__ import annotations

from ctypes import POINTER, c_size_t, c_uint, c_uint8, cast, string_at
from typing import TYPE_CHECKING, Any, Callable, Sequence

from .errors import FmuError
from .variables import FMI2_CTYPES, FMI3_CTYPES, to_bytes, to_int

if TYPE_CHECKING:
    from .model import FmuModel


class Block:
    """A fixed list of variables of one FMU with their value references and buffers cached: the hot path.

    ``set(values)`` writes them in one FMI call per type; ``get()`` reads them into a list (all variables
    of a block are usually scalar reals: then it is exactly one ``fmi2SetReal``/``fmi2GetReal`` call).
    An array variable takes and gives a list of its elements; a Binary takes bytes (or a hex string).
    Values that do not fit the variable's type raise :class:`FmuError` naming the variable.
    """

    __slots__ = ("names", "discrete", "_model", "_groups", "_single", "_plain", "_n", "_keep", "_set_call", "_get_call", "view")

    def __init__(self, model: "FmuModel", names: Sequence[str]):
        self.names = tuple(names)
        self._model = model
        self._n = len(self.names)
        self._keep: list[Any] = []
        variables = [model.variable(name) for name in self.names]
        #: Whether any of the variables may only change at an event.
        self.discrete = any(v.discrete for v in variables)
        by_type: dict[str, list[int]] = {}
        for i, v in enumerate(variables):
            by_type.setdefault(model._api_type(v), []).append(i)
        # (API type, positions in the block, vr array, value buffer, n refs, n values, sizes, set fn, get fn,
        #  range, kind, binary sizes buffer)
        self._groups = []
        for api, pos in by_type.items():
            ctype, bounds = (FMI3_CTYPES if model._fmi3 else FMI2_CTYPES)[api]
            sizes = tuple(variables[i].size for i in pos)
            vrs = (c_uint * len(pos))(*(variables[i].vr for i in pos))
            buf = (ctype * sum(sizes))()
            lens = (c_size_t * sum(sizes))() if api == "Binary" else None
            p = "fmi3" if model._fmi3 else "fmi2"
            self._groups.append((api, pos, vrs, buf, len(pos), sum(sizes), sizes, f"{p}Set{api}", f"{p}Get{api}",
                                 bounds, variables[pos[0]].kind, lens))
        g = self._groups[0] if len(self._groups) == 1 else None
        self._single = g if g is not None and g[0] in ("Real", "Float64") and g[5] == g[4] else None
        #: Scalars of one numeric type (a block of Booleans, say): ``get`` is one call and the buffer's values.
        self._plain = g if g is not None and g[5] == g[4] and g[10] in ("int", "bool", "real", "f32") else None
        # Their FMI calls with every argument bound (calls.py: compiled, straight through the C function pointer;
        # as Python, ctypes without fmpy's argtypes), the hot path's only cost that is not the model's.
        #: Scalars of one type: the value buffer as a memoryview of its values (else None), which :meth:`fetch`
        #: fills and :meth:`store` sends (a caller that reads or writes the values in place: no list made).
        self.view = None
        self._set_call = self._get_call = None
        if self._plain is not None:
            # the buffer read as Python values in one C call (a ctypes array makes them one by one)
            self.view = memoryview(g[3]).cast("B").cast(type(g[3])._type_._type_)
            self._get_call = model._values_call(g[8], g[2], g[4], g[3])
            if g is self._single:
                self._set_call = model._values_call(g[7], g[2], g[4], g[3])

    def _fail(self, call: str, status: int, pos: Sequence[int]) -> None:
        self._model._fail(f"{call}({', '.join(self.names[i] for i in pos)})", status)

    def set(self, values: Sequence[Any]) -> None:
        m = self._model
        g = self._single
        if g is not None:
            buf = g[3]
            try:
                buf[:] = values
            except TypeError:
                raise self._value_error(values) from None
            if m._c is None:
                raise m._closed_error()
            st = self._set_call()
            if st > 1:
                self._fail(g[7], st, g[1])
            return
        for api, pos, vrs, buf, n, nv, sizes, set_name, _, bounds, kind, lens in self._groups:
            flat = [e for i, size in zip(pos, sizes) for e in self._items(i, values[i], size, kind, bounds)]
            fn = m._fmu._functions[set_name]
            if api == "Binary":
                self._keep = [(c_uint8 * max(1, len(b))).from_buffer_copy(b.ljust(1, b"\0")) for b in flat]
                for j, (b, arr) in enumerate(zip(flat, self._keep)):
                    buf[j] = cast(arr, POINTER(c_uint8))
                    lens[j] = len(b)
                st = fn(m._c, vrs, n, lens, buf, nv)
            else:
                buf[:] = flat
                st = fn(m._c, vrs, n, buf, nv) if m._fmi3 else fn(m._c, vrs, n, buf)
            if st > 1:
                self._fail(set_name, st, pos)

    def store(self) -> None:
        """``set`` of the values in :attr:`view` (a block of real scalars; one FMI call)."""
        self._called(self._set_call, self._single[7])

    def fetch(self) -> None:
        """``get`` into :attr:`view` (a block of scalars of one type; one FMI call)."""
        self._called(self._get_call, self._plain[8])

    def _called(self, call: Callable[[], int], name: str) -> None:
        m = self._model
        if m._c is None:
            raise m._closed_error()
        st = call()
        if st > 1:
            self._fail(name, st, range(self._n))

    def _items(self, i: int, x: Any, size: int, kind: str, bounds: tuple[int, int] | None) -> list[Any]:
        """The C values of variable ``i`` of the block (its ``size`` elements) from ``x``; FmuError naming it."""
        try:
            items = list(x) if size != 1 or isinstance(x, (list, tuple)) else [x]
            if len(items) != size:
                raise ValueError(f"it has {size} element(s), got {len(items)}")
            if kind == "int":
                return [to_int(e, bounds) for e in items]
            if kind in ("real", "f32"):
                return [float(e) for e in items]
            if kind == "bool":
                return [bool(e) for e in items]
            if kind == "str":
                return [None if e is None else str(e).encode() for e in items]
            return [to_bytes(e) for e in items]
        except (TypeError, ValueError) as exc:
            m = self._model
            v = m.variables[self.names[i]]
            raise FmuError(m.path, f"set {v.name}", f"failed: {v.type} variable {v.name!r}: {exc}",
                           time=m.time) from None

    def _value_error(self, values: Sequence[Any]) -> FmuError:
        m = self._model
        bad = next((n for n, x in zip(self.names, values) if not isinstance(x, (int, float))), self.names[0])
        return FmuError(m.path, f"set {bad}", f"failed: {m.variables[bad].type} variable {bad!r} takes a number, "
                                              f"got {values[self.names.index(bad)]!r}", time=m.time)

    def get(self) -> list[Any]:
        m = self._model
        g = self._plain
        if g is not None:
            if m._c is None:
                raise m._closed_error()
            st = self._get_call()
            if st > 1:
                self._fail(g[8], st, g[1])
            values = self.view.tolist()
            return list(map(bool, values)) if g[10] == "bool" else values
        out: list[Any] = [None] * self._n
        for api, pos, vrs, buf, n, nv, sizes, _, get_name, _, kind, lens in self._groups:
            fn = m._fmu._functions[get_name]
            if api == "Binary":
                st = fn(m._c, vrs, n, lens, buf, nv)
            else:
                st = fn(m._c, vrs, n, buf, nv) if m._fmi3 else fn(m._c, vrs, n, buf)
            if st > 1:
                self._fail(get_name, st, pos)
            if api == "Binary":
                vals: list[Any] = [string_at(buf[j], lens[j]) if buf[j] else b"" for j in range(nv)]
            else:
                vals = buf[:]
                if kind == "bool":
                    vals = [bool(x) for x in vals]
                elif kind == "str":
                    vals = [x.decode() if x is not None else None for x in vals]
            at = 0
            for i, size in zip(pos, sizes):
                out[i] = vals[at] if size == 1 else vals[at:at + size]
                at += size
        return out

