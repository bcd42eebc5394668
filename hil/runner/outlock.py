"""One run per output folder: a run holds an exclusive lock on ``<out>/.hil-run.lock`` while it writes there.

Two runs writing one recording interleave their chunks into a file no reader opens, so the second is refused
with a clear error naming the first. The lock is the kernel's (``flock``): it goes with the process, however
the process ends (a SIGKILL included), so a stale lock file never blocks a later run.

The lock file also holds a reserve of disk space (``RESERVE`` bytes, allocated with ``posix_fallocate``): when
the disk fills during the run, :func:`free_reserve` gives it back so that error.log and the report saying so
can still be written (without it error.log was left at 0 bytes).
"""

from __future__ import annotations

import fcntl
import os

LOCK_FILE = ".hil-run.lock"
#: Disk space held for the run's last words (error.log, junit, report.md of a failed run: a few kB each).
RESERVE = 256 * 1024

_HELD: dict[str, "OutLock"] = {}  # out_dir -> the lock this process holds on it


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
            holder = os.pread(fd, 200, 0).decode(errors="replace").strip("\0 \n") or "another run"
            os.close(fd)
            raise FolderBusy(f"output folder {os.path.dirname(self.path)} is in use by {holder}: give this run its "
                             "own --out (two runs in one folder would leave an unreadable recording)") from None
        os.ftruncate(fd, 0)
        self.header = f"run {run_id} (pid {os.getpid()})\n".encode()
        os.pwrite(fd, self.header, 0)
        try:  # zeros after the header: real blocks, which free_reserve hands back
            os.posix_fallocate(fd, len(self.header), RESERVE)
        except OSError:
            pass  # a file system without fallocate, or already full: the run goes on without a reserve
        self.fd = fd
        _HELD[os.path.dirname(self.path)] = self
        return self

    def free_reserve(self) -> bool:
        """Give the reserve back to the file system; False if there was none left."""
        if self.fd is None or os.fstat(self.fd).st_size <= len(self.header):
            return False
        os.ftruncate(self.fd, len(self.header))
        return True

    def release(self) -> None:
        fd, self.fd = self.fd, None
        if fd is not None:
            _HELD.pop(os.path.dirname(self.path), None)
            try:
                os.ftruncate(fd, len(self.header))  # the reserve goes; the header stays, empty of meaning
            except OSError:
                pass
            os.close(fd)  # (the lock goes with it)


def free_reserve(out_dir: str) -> bool:
    """Free the disk reserve of the run this process holds on ``out_dir`` (see the module's note)."""
    lock = _HELD.get(out_dir)
    return lock is not None and lock.free_reserve()
