"""What an FMU file declares, read without loading it: the model description, its interfaces, the platforms
it carries binaries for."""

from __future__ import annotations

import os
import stat
import zipfile
from typing import Any

from .errors import FmuError


#: (path, inode, size, mtime) -> the model description read from that file (never modified by its readers).
#: A node reads its FMU's description up to three times as it sets up and opens (x3d_hover: 2 ms each).
_DESCRIPTIONS: dict[tuple[str, int, int, int], Any] = {}
_KEPT = 32


def load_model_description(path: str) -> Any:
    """fmpy's model description of ``path``; a missing or malformed file raises :class:`FmuError`. Read once
    per file content (the file's inode, size and modification time), the same object returned after."""
    from fmpy import read_model_description

    try:
        st = os.stat(path)
    except OSError:
        st = None
    if st is None or not stat.S_ISREG(st.st_mode):
        raise FmuError(path, "open", "failed: no such file")
    key = (path, st.st_ino, st.st_size, st.st_mtime_ns)
    md = _DESCRIPTIONS.get(key)
    if md is not None:
        return md
    if not zipfile.is_zipfile(path):
        raise FmuError(path, "open", "failed: not an FMU (an FMU is a zip archive with a modelDescription.xml)")
    try:
        md = read_model_description(path, validate=False)
    except Exception as exc:  # fmpy raises bare Exceptions, lxml errors, KeyErrors...
        raise FmuError(path, "read_model_description", f"failed: not a valid FMU ({exc})") from None
    if len(_DESCRIPTIONS) >= _KEPT:
        _DESCRIPTIONS.pop(next(iter(_DESCRIPTIONS)))
    _DESCRIPTIONS[key] = md
    return md


def interfaces(md: Any) -> list[str]:
    """The interfaces an FMU offers: ``cs``, ``me``, ``se`` (FMI 3.0 scheduled execution)."""
    return [k for k, part in (("cs", md.coSimulation), ("me", md.modelExchange),
                              ("se", getattr(md, "scheduledExecution", None))) if part is not None]


INTERFACE_NAMES = {"cs": "co-simulation (cs)", "me": "model exchange (me)", "se": "scheduled execution"}


def binary_platforms(path: str) -> list[str]:
    """The platforms an FMU carries a binary for (``binaries/<platform>/``), and ``sources`` if it has them."""
    with zipfile.ZipFile(path) as zf:
        names = zf.namelist()
    found = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2
                    and not n.endswith("/")})
    if any(n.startswith("sources/") and not n.endswith("/") for n in names):
        found.append("sources")
    return found


def this_platform(md: Any) -> str:
    """The platform folder an FMU needs for this machine (``linux64``; FMI 3.0: ``x86_64-linux``)."""
    import fmpy

    return fmpy.platform_tuple if md.fmiVersion.startswith("3") else fmpy.platform
