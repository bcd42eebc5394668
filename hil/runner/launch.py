"""How a procs run starts its node processes: forked from the runner where that is safe, else each a fresh
interpreter (``python -m hil.cli node run``, as on another machine).

A fresh interpreter imports hil, the nodes' drivers and their libraries again: 0.3-1 s of CPU a process,
most of a short run's start-up on two cores. A child forked from the runner has them already (the runner
imported every node type to validate the scenario) and runs the same ``hil node run`` code on the same plan
file. Forking is safe only while no other thread runs and before this process starts Zenoh: its runtime's
threads do not survive a fork, and a child's session would wait on them for ever. So the runner forks its
node processes before it opens its session (``ProcsExecutor``), and each waits on a pipe until the runner's
router is up and the plan written, then joins as a fresh one would.

``HIL_NODE_START``: ``auto`` (default: fork where safe), ``fork`` (fork or fail saying why), ``exec``
(always fresh interpreters).
"""

from __future__ import annotations

import argparse
import faulthandler
import gc
import os
import select
import signal
import subprocess
import sys
import threading
import time
import traceback
from typing import Callable

START_ENV = "HIL_NODE_START"
START_METHODS = ("auto", "fork", "exec")


def start_method() -> str:
    """``fork`` or ``exec``: how this process starts its node processes now (ValueError: a bad
    ``HIL_NODE_START``, or ``fork`` asked where it is unsafe)."""
    asked = os.environ.get(START_ENV, "auto") or "auto"
    if asked not in START_METHODS:
        raise ValueError(f"{asked!r} is not one of {', '.join(START_METHODS)}")
    if asked == "exec":
        return "exec"
    why = fork_unsafe()
    if why is None:
        return "fork"
    if asked == "fork":
        raise ValueError(f"fork asked, but the node processes cannot be forked here: {why}")
    return "exec"


def fork_unsafe() -> str | None:
    """Why this process must not fork its node processes now, or None. Linux only (the threads are read
    from ``/proc``): another Python thread, or a named native thread (Zenoh's runtime names its threads;
    OpenBLAS's, which survive a fork by design, carry the process's name)."""
    if not hasattr(os, "fork") or not sys.platform.startswith("linux"):
        return "no fork on this platform"
    if threading.active_count() > 1:
        return "other threads run in this process"
    try:
        main = _comm("self")
        tasks = os.listdir("/proc/self/task")
        named = sorted({c for t in tasks if (c := _comm(f"self/task/{t}")) != main})
    except OSError as exc:
        return f"cannot read this process's threads: {exc}"
    if named:
        return f"native threads run in this process ({', '.join(named)}: Zenoh started here?)"
    return None


def _comm(where: str) -> str:
    with open(f"/proc/{where}/comm") as f:
        return f.read().strip()


class Forked:
    """A node process forked from this one, held on a pipe until :meth:`release`; ``subprocess.Popen``'s
    ``poll``, ``wait``, ``terminate``, ``kill`` and ``returncode``, so the runner watches both kinds alike."""

    def __init__(self, args: argparse.Namespace, env: dict[str, str], log_path: str,
                 main: Callable[[argparse.Namespace], int]):
        self.args, self.returncode = [sys.executable, "-m", "hil.cli", *node_argv(args)], None
        self._parent = os.getpid()
        sys.stdout.flush()
        sys.stderr.flush()
        go_r, go_w = os.pipe()
        # Frozen across the fork: the child never collects (so never finalizes) what it got from the runner,
        # a garbage file whose buffer would be flushed twice included, and its pages stay shared.
        gc.freeze()
        try:
            pid = os.fork()
        finally:
            if os.getpid() == self._parent:
                gc.unfreeze()
        if pid == 0:  # pragma: no cover (the child ends in os._exit; its work is the node process's)
            os.close(go_w)
            _child(go_r, args, env, log_path, main)
        os.close(go_r)
        self.pid, self._go = pid, go_w
        self._pidfd: int | None = None  # (``_exit_fd``)

    def release(self) -> None:
        """Let the child run ``hil node run`` (the plan is written, the router is up)."""
        self._tell(b"g")

    def abandon(self) -> None:
        """The run ends before it began: the child exits 0 without joining."""
        self._tell(b"")

    def _tell(self, what: bytes) -> None:
        if self._go is None:
            return
        try:
            if what:
                os.write(self._go, what)
        except OSError:  # it died already: poll() says how
            pass
        finally:
            os.close(self._go)
            self._go = None

    def poll(self) -> int | None:
        if self.returncode is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid == self.pid:
                self.returncode = os.waitstatus_to_exitcode(status)
                if self._pidfd not in (None, -1):
                    os.close(self._pidfd)
                    self._pidfd = -1
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        """Its exit code; ``subprocess.TimeoutExpired`` if it runs on past ``timeout`` seconds."""
        deadline = None if timeout is None else time.monotonic() + timeout
        if self.poll() is None and self._exit_fd() is not None:  # woken by the exit itself (Linux ≥ 5.3)
            select.select([self._pidfd], [], [], timeout)
            if self.poll() is None:
                raise subprocess.TimeoutExpired(self.args, timeout)
            return self.returncode
        delay = 0.0005
        while self.poll() is None:
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0:
                raise subprocess.TimeoutExpired(self.args, timeout)
            time.sleep(delay if left is None else min(delay, left))
            delay = min(delay * 2, 0.02)
        return self.returncode

    def _exit_fd(self) -> int | None:
        """A file descriptor that turns readable when the child exits (``os.pidfd_open``), or None."""
        if self._pidfd is None and hasattr(os, "pidfd_open"):
            try:
                self._pidfd = os.pidfd_open(self.pid)
            except OSError:  # (an old kernel, or a sandbox without it)
                self._pidfd = -1
        return None if self._pidfd in (None, -1) else self._pidfd

    def terminate(self) -> None:
        self._signal(signal.SIGTERM)

    def kill(self) -> None:
        self._signal(signal.SIGKILL)

    def _signal(self, sig: int) -> None:
        if self.poll() is None:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass


def _child(go: int, args: argparse.Namespace, env: dict[str, str], log_path: str,
           main: Callable[[argparse.Namespace], int]) -> None:
    """The forked child: made to look like a fresh ``hil node run`` (its output into its log, no file of the
    runner open, none of the runner's handlers), then held until released; it never returns."""
    code = 1
    try:
        _fresh_process(go, log_path)
        from setproctitle import setproctitle

        # Named as an exec'd one is (``ps``, ``pgrep -f``, a test looking for a node process by its plan file)
        setproctitle(" ".join([sys.executable, "-m", "hil.cli", *node_argv(args)]))
        if not os.read(go, 1):  # abandoned: the runner failed before the run
            code = 0
            return
        os.close(go)
        os.environ.clear()
        os.environ.update(env)  # as the runner gives an exec'd child (its pid, PYTHONPATH)
        code = main(args)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except KeyboardInterrupt:
        code = 130
    except BaseException:
        traceback.print_exc()
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:
                pass
        os._exit(code)


def _fresh_process(go: int, log_path: str) -> None:
    import logging

    from hil.engine.watchdog import LAST_WORDS

    log = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(log, 1)
    os.dup2(log, 2)
    os.close(log)
    # The runner's files (the recording, the folder's lock) are not the node process's: closed here, as an exec'd
    # child's are, so no lock outlives the runner and nothing of the runner's is flushed twice.
    os.closerange(3, go)
    os.closerange(go + 1, os.sysconf("SC_OPEN_MAX") if hasattr(os, "sysconf") else 4096)
    sys.stdin = open(os.devnull)
    sys.stdout = sys.__stdout__ = open(1, "w", buffering=1, closefd=False)
    sys.stderr = sys.__stderr__ = open(2, "w", buffering=1, closefd=False)
    if faulthandler.is_enabled():  # onto the log, not a file descriptor of the runner's (closed above)
        faulthandler.enable(sys.stderr)
    logging.root.handlers.clear()  # a caller's handlers (pytest's capture) are the runner's
    LAST_WORDS.clear()  # the runner's last resort writes the runner's outputs, not this process's
    for sig in (signal.SIGTERM, signal.SIGHUP, signal.SIGUSR2):
        signal.signal(sig, signal.SIG_DFL)
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if os.getcwd() not in sys.path:  # an exec'd child has it on PYTHONPATH
        sys.path.insert(0, os.getcwd())


def node_argv(args: argparse.Namespace) -> list[str]:
    """``hil node run``'s command line for ``args`` (after ``python -m hil.cli``)."""
    return ["node", "run", "--plan", args.plan, "--secret", args.secret, *(a for n in args.name for a in ("--name", n)),
            *(a for e in args.connect for a in ("--connect", e))]


def die_with(parent: int) -> None:
    """Linux: this process gets SIGTERM when ``parent`` (the process that started it) dies, even by SIGKILL
    (the parent-death signal). Elsewhere nothing: node processes also watch the runner's liveliness token."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    PR_SET_PDEATHSIG = 1
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM))
    if os.getppid() != parent:  # it died before we asked
        os.kill(os.getpid(), signal.SIGTERM)
