"""Protocol drivers and emulated devices.

They live in the repository's top-level ``drivers/`` folder (one folder a protocol) and are imported as
``hil.drivers.<protocol>``; this package only points there.
"""

from pathlib import Path

__path__ = [str(Path(__file__).resolve().parents[2] / "drivers")]
