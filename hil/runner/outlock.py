"""One run per output folder: a run holds an exclusive lock on ``<out>/.hil-run.lock`` while it writes there.

Two runs writing one recording interleave their chunks into a file no reader opens, so the second is refused
with a clear error naming the first. The lock is the kernel's (``flock``): it goes with the process, however
the process ends (a SIGKILL included), so a stale lock file never blocks a later run.
"""

from __future__ import annotations

import fcntl
import os

LOCK_FILE = ".hil-run.lock"


class FolderBusy(Exception):
    """Another run is writing into the folder."""


class OutLock:
    def __init__(self, out_dir: str):
        self.path = os.path.join(out_dir, LOCK_FILE)
        self.fd: int | None = None

    def acquire(self, run_id: str) -> "OutLock":
        """Take the folder (OSError if the lock file cannot be made); FolderBusy if a live run holds it."""
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "another run"
            os.close(fd)
            raise FolderBusy(f"output folder {os.path.dirname(self.path)} is in use by {holder}: give this run its "
                             "own --out (two runs in one folder would leave an unreadable recording)") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"run {run_id} (pid {os.getpid()})\n".encode(), 0)
        self.fd = fd
        return self

    def release(self) -> None:
        fd, self.fd = self.fd, None
        if fd is not None:
            os.close(fd)  # (the lock goes with it; the file stays, empty of meaning)
