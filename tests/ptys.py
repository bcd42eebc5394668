"""Pseudo-terminal pairs for tests of real device paths: two kernel ttys joined like a null-modem cable.

socat (Debian package ``socat``) makes the pair: ``socat -d -d pty,raw,echo=0 pty,raw,echo=0`` prints the two
``/dev/pts/N`` paths and copies bytes between them until it exits, when both ends hang up (the test of a
vanished line stops it). Tests that need one skip, saying so, where socat is missing."""

from __future__ import annotations

import re
import shutil
import subprocess
import threading
import time

import pytest


class PtyPair:
    """A socat process joining two ptys: ``a`` and ``b`` are their paths; ``hang_up()`` ends it."""

    def __init__(self, timeout_s: float = 10.0):
        if shutil.which("socat") is None:
            pytest.skip("socat is not installed (apt-get install socat): no pseudo-terminal pair for this test")
        self.proc = subprocess.Popen(["socat", "-d", "-d", "pty,raw,echo=0", "pty,raw,echo=0"],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        paths: list[str] = []
        deadline = time.monotonic() + timeout_s
        while len(paths) < 2:
            line = self.proc.stderr.readline()
            if not line or time.monotonic() > deadline:
                self.hang_up()
                raise RuntimeError(f"socat gave no pty pair: {line!r}")
            m = re.search(r"PTY is (/dev/\S+)", line)
            if m:
                paths.append(m.group(1))
        self.a, self.b = paths
        # keep reading what socat says, so that it never blocks on a full pipe
        threading.Thread(target=self.proc.stderr.read, daemon=True).start()

    def hang_up(self) -> None:
        """End socat (by its pid): both ends hang up, as an unplugged adapter does."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()

    def __enter__(self) -> "PtyPair":
        return self

    def __exit__(self, *exc) -> None:
        self.hang_up()
