"""Checking an FMU's shared library before this process loads it, so a bad binary is a clear error, never a crash.

``dlopen`` maps a library's segments straight from the file: a truncated library faults (SIGBUS) when the
loader touches a page past the end of the file, and a library whose constructors crash takes the process
with it. Neither can be caught in Python. So a library is checked twice before it is loaded here:

1. :func:`elf_problem` reads its ELF header (microseconds): the magic, the class (32/64 bit), the byte
   order and the machine type against this interpreter's own (a binary for another machine type is named
   as such, e.g. "built for AArch64, this machine is x86-64"), and that every loadable segment and the
   section header table lie inside the file (a truncated copy is caught here, before any page is mapped);
2. :func:`load_problem` loads it in a child process (a fresh interpreter that only calls ``dlopen``): a
   library that kills that child (a signal) or fails to load there is reported with the cause, and this
   process never touches it. Measured here: about 25 ms a library (``bench/bench_fmu_probe.py``), paid
   once per library content per process (the verdict is cached by the file's SHA-256).

Only ELF libraries (Linux, the BSDs) get the header check; elsewhere :func:`elf_problem` returns None.
"""

from __future__ import annotations

import hashlib
import os
import signal
import struct
import subprocess
import sys

#: e_machine -> name (the ones FMUs are built for).
MACHINES = {
    3: "x86 (i386)", 8: "MIPS", 20: "PowerPC", 21: "PowerPC 64", 22: "IBM S/390", 40: "ARM (32-bit)",
    62: "x86-64", 183: "AArch64 (ARM 64-bit)", 243: "RISC-V", 258: "LoongArch",
}

_PT_LOAD = 1
_ET_DYN = 3


def _machine_name(m: int) -> str:
    return MACHINES.get(m, f"machine type {m}")


def _header(data: bytes) -> tuple[int, str, int, int] | None:
    """(class 1/2, byte order '<'/'>', e_type, e_machine) of an ELF image, or None when it is not ELF."""
    if len(data) < 20 or data[:4] != b"\x7fELF":
        return None
    order = "<" if data[5] == 1 else ">"
    e_type, e_machine = struct.unpack_from(order + "HH", data, 16)
    return data[4], order, e_type, e_machine


_HOST: tuple[int, str, int, int] | None | bool = False


def host_elf() -> tuple[int, str, int, int] | None:
    """This interpreter's ELF header (None when it is no ELF file: not Linux, say)."""
    global _HOST
    if _HOST is False:
        try:
            with open(os.path.realpath(sys.executable), "rb") as f:
                _HOST = _header(f.read(64))
        except OSError:
            _HOST = None
    return _HOST  # type: ignore[return-value]


def elf_problem(path: str) -> str | None:
    """Why the ELF library at ``path`` cannot load into this process (None when its header is fine, or when
    this platform does not use ELF)."""
    host = host_elf()
    if host is None:
        return None
    size = os.path.getsize(path)
    with open(path, "rb") as f:
        head = f.read(64)
        hdr = _header(head)
        if hdr is None:
            return "it is not a shared library (no ELF header)" if size else "it is an empty file"
        cls, order, e_type, machine = hdr
        if machine != host[3]:
            return f"it is built for {_machine_name(machine)}, this machine is {_machine_name(host[3])}"
        if (cls, order) != (host[0], host[1]):
            kind = {(1, "<"): "32-bit little-endian", (2, "<"): "64-bit little-endian",
                    (1, ">"): "32-bit big-endian", (2, ">"): "64-bit big-endian"}
            return (f"it is a {kind.get((cls, order), '?')} {_machine_name(machine)} library, this interpreter is "
                    f"{kind.get((host[0], host[1]), '?')}")
        if e_type != _ET_DYN:
            return "it is not a shared library (ELF type %d, a shared object is 3)" % e_type
        if cls == 2:
            if len(head) < 64:
                return f"it is truncated ({size} bytes, shorter than its ELF header)"
            e_phoff, e_shoff = struct.unpack_from(order + "QQ", head, 32)
            e_phentsize, e_phnum, e_shentsize, e_shnum = struct.unpack_from(order + "HHHH", head, 54)
            ph_fmt, ph_off, ph_filesz = order + "IIQQQQQQ", 2, 5
        else:
            if len(head) < 52:
                return f"it is truncated ({size} bytes, shorter than its ELF header)"
            e_phoff, e_shoff = struct.unpack_from(order + "II", head, 28)
            e_phentsize, e_phnum, e_shentsize, e_shnum = struct.unpack_from(order + "HHHH", head, 42)
            ph_fmt, ph_off, ph_filesz = order + "IIIIIIII", 1, 4
        need = e_phoff + e_phentsize * e_phnum
        if need > size:
            return f"it is truncated ({size} bytes; its program headers end at byte {need})"
        f.seek(e_phoff)
        table = f.read(e_phentsize * e_phnum)
    for k in range(e_phnum):
        entry = struct.unpack_from(ph_fmt, table, k * e_phentsize)
        if entry[0] == _PT_LOAD and entry[ph_off] + entry[ph_filesz] > size:
            return f"it is truncated ({size} bytes; its segments need {entry[ph_off] + entry[ph_filesz]})"
    if e_shoff and e_shoff + e_shentsize * e_shnum > size:
        return f"it is truncated ({size} bytes; its section headers end at byte {e_shoff + e_shentsize * e_shnum})"
    return None


_PROBE = "import ctypes, sys\ntry:\n    ctypes.CDLL(sys.argv[1])\nexcept OSError as e:\n    sys.stderr.write(str(e)); sys.exit(1)\n"
_VERDICTS: dict[str, str | None] = {}


def load_problem(path: str, *, name: str | None = None, timeout: float = 60.0) -> str | None:
    """Why the library at ``path`` does not load: its ELF header (:func:`elf_problem`), then a load in a child
    process. None when it loads. Cached per library content for the life of the process. The loader's
    message names the library ``name`` (e.g. ``m.fmu:binaries/linux64/m.so``) instead of ``path``, an
    extracted copy that is deleted next."""
    problem = elf_problem(path)
    if problem is not None:
        return problem
    with open(path, "rb") as f:
        key = hashlib.sha256(f.read()).hexdigest()
    if key in _VERDICTS:
        return _named(_VERDICTS[key], path, name)
    try:
        r = subprocess.run([sys.executable, "-S", "-c", _PROBE, path], capture_output=True, timeout=timeout,
                           env={**os.environ, "PYTHONFAULTHANDLER": ""}, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        problem = f"loading it in a test process did not finish within {timeout:g} s"
    else:
        if r.returncode < 0:
            try:
                sig = signal.Signals(-r.returncode).name
            except ValueError:
                sig = f"signal {-r.returncode}"
            problem = f"loading it killed a test process with {sig} (the library is corrupt)"
        elif r.returncode:
            problem = " ".join(r.stderr.decode(errors="replace").split()) or f"loading it failed (exit {r.returncode})"
        else:
            problem = None
    _VERDICTS[key] = problem.replace(path, _LIB) if problem else None  # (another copy may have the same bytes)
    return _named(_VERDICTS[key], path, name)


_LIB = "\0library\0"


def _named(problem: str | None, path: str, name: str | None) -> str | None:
    return problem.replace(_LIB, name or os.path.basename(path)) if problem else None
