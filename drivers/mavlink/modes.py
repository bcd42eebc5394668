"""PX4 flight modes as MAVLink carries them: HEARTBEAT.custom_mode = main_mode << 16 | sub_mode << 24.

The driver names modes by string (``offboard``, ``hold``, ``position``, ``takeoff``, ``land``, ...);
``guided`` (ArduPilot's word) is an alias of ``offboard``.
"""

from __future__ import annotations

MAIN = {"manual": 1, "altctl": 2, "posctl": 3, "auto": 4, "acro": 5, "offboard": 6, "stabilized": 7}
AUTO_SUB = {"ready": 1, "takeoff": 2, "loiter": 3, "mission": 4, "rtl": 5, "land": 6}

#: name -> (main mode, sub mode)
MODES: dict[str, tuple[int, int]] = {
    "manual": (1, 0), "altitude": (2, 0), "position": (3, 0), "acro": (5, 0), "stabilized": (7, 0),
    "offboard": (6, 0), "takeoff": (4, 2), "hold": (4, 3), "mission": (4, 4), "rtl": (4, 5), "land": (4, 6),
}
ALIASES = {"guided": "offboard", "loiter": "hold", "posctl": "position", "altctl": "altitude"}


def resolve(name: str) -> tuple[int, int]:
    key = ALIASES.get(name.lower(), name.lower())
    if key not in MODES:
        raise ValueError(f"unknown flight mode {name!r}; known: {', '.join(sorted(MODES) + sorted(ALIASES))}")
    return MODES[key]


def custom_mode(name: str) -> int:
    main, sub = resolve(name)
    return (main << 16) | (sub << 24)


def name_of(custom: int) -> str:
    main, sub = (custom >> 16) & 0xFF, (custom >> 24) & 0xFF
    for n, (m, s) in MODES.items():
        if m == main and (s == sub or m != 4):
            return n
    return f"unknown({main}.{sub})"
