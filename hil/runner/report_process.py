"""The run's report process: forked at the start of ``hil run``, it imports matplotlib and markdown-it on the
other core while the run loads, validates and runs the scenario, then draws the report's figures and writes
its page when the run hands it their data.

A short run spends more on its report than on running: matplotlib's import is ~0.3 s of CPU and each figure
~0.07 s, against ~0.3 s to load, validate and run the CAN slice for 50 ms. The report process draws the
figures in parallel, one process each up to the cores (forked from it: they have matplotlib already). The
same code draws the same files as in the run's own process (``hil.report.render.HERE``), which is what runs
where no report process could be forked (not Linux, other threads: ``hil.runner.launch.fork_unsafe``), with
``HIL_REPORT_PROCESS=off``, and after the report process died.

A figure that fails is listed in report.md as not plotted, saying why; so is every figure a process died
drawing, naming how it died; neither changes the run's outcome. A request it has not answered within
``HIL_REPORT_TIMEOUT`` seconds (default 600: a figure that hangs) ends it the same way, so a hung drawing
never holds the run. The process ignores Ctrl-C (an interrupted run still writes its report), dies with its
parent, and is ended when the run is (:func:`stop`).
"""

from __future__ import annotations

import gc
import os
import pickle
import select
import signal
import struct
import sys
from pathlib import Path
from typing import Any

from hil.report.plots import Drawing
from hil.report.render import HERE

ENV = "HIL_REPORT_PROCESS"
TIMEOUT_ENV = "HIL_REPORT_TIMEOUT"
#: Seconds a request may take: far beyond any real report (a long run's figures take seconds), so only a
#: drawing that hangs reaches it.
DEFAULT_TIMEOUT = 600.0
#: How ``ps`` names it.
TITLE = "hil report process"
_LENGTH = struct.Struct("<Q")


def _send(fd: int, obj: Any) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    view = memoryview(_LENGTH.pack(len(data)) + data)
    while view:
        view = view[os.write(fd, view):]


def _recv(fd: int) -> Any:
    """The next message on ``fd``; EOFError when its writer is gone."""
    (n,) = _LENGTH.unpack(_read(fd, _LENGTH.size))
    return pickle.loads(_read(fd, n))


def _read(fd: int, n: int) -> bytes:
    chunks, left = [], n
    while left:
        chunk = os.read(fd, min(left, 1 << 20))
        if not chunk:
            raise EOFError
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


def timeout() -> float:
    """``HIL_REPORT_TIMEOUT`` in seconds (ValueError naming it if it is not a positive number)."""
    text = os.environ.get(TIMEOUT_ENV, "").strip()
    if not text:
        return DEFAULT_TIMEOUT
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0 or value == float("inf"):
        raise ValueError(f"{TIMEOUT_ENV}={text!r}: not a positive number of seconds")
    return value


def _answered(fd: int, seconds: float) -> bool:
    """Whether ``fd`` has something to read (an answer, or its writer's end) within ``seconds``."""
    poll = select.poll()
    poll.register(fd, select.POLLIN)
    return bool(poll.poll(seconds * 1000))


def _how(status: int) -> str:
    code = os.waitstatus_to_exitcode(status)
    return f"died of {signal.Signals(-code).name}" if code < 0 else f"exited with code {code}"


class ReportProcess:
    """The report process, as the run sees it: a renderer (``draw``, ``page``) that answers over two pipes."""

    def __init__(self, timeout: float = DEFAULT_TIMEOUT) -> None:
        self.timeout = timeout
        req_r, req_w = os.pipe()
        rep_r, rep_w = os.pipe()
        parent = os.getpid()
        sys.stdout.flush()
        sys.stderr.flush()
        gc.freeze()  # the child never collects (so never finalizes) what it got from this process
        try:
            pid = os.fork()
        finally:
            if os.getpid() == parent:
                gc.unfreeze()
        if pid == 0:  # pragma: no cover (the child ends in os._exit)
            os.close(req_w)
            os.close(rep_r)
            _serve(req_r, rep_w, parent)
        os.close(req_r)
        os.close(rep_w)
        self.pid, self._req, self._rep = pid, req_w, rep_r
        self.died: str | None = None  # how it ended, once it has
        self.lost: str | None = None  # how it died while the run needed it

    def draw(self, drawings: list[Drawing]) -> list[str | None]:
        got = self._call("draw", drawings)
        if got is None:
            return [f"the report process {self.died}"] * len(drawings)
        return got

    def page(self, report_md: Path) -> Path:
        got = self._call("page", report_md)
        return HERE.page(report_md) if got is None else got

    def _call(self, kind: str, payload: Any) -> Any:
        """Its answer (an exception it raised is raised here); None if it is dead (``died`` says how)."""
        if self.died is None and self._req is not None:
            try:
                _send(self._req, (kind, payload))
                if not _answered(self._rep, self.timeout):
                    self.stop(why=f"did not answer within {self.timeout:g} s ({TIMEOUT_ENV}) and was stopped")
                    self.lost = self.died
                    return None
                ok, answer = _recv(self._rep)
            except (EOFError, BrokenPipeError):
                self.hand_over()
                self.died = self.lost = self._reap()
            else:
                if not ok:
                    raise answer
                return answer
        return None

    def hand_over(self) -> None:
        """This process no longer talks to it (the run's own process, forked after it, does)."""
        for fd in (self._req, self._rep):
            if fd is not None:
                os.close(fd)
        self._req = self._rep = None

    def _reap(self) -> str:
        """How it ended (waiting for it to end)."""
        try:
            return _how(os.waitpid(self.pid, 0)[1])
        except ChildProcessError:  # not this process's child (the run's process asks): gone all the same
            return f"ended unexpectedly, pid {self.pid}"

    def stop(self, why: str | None = None) -> None:
        """End it (the run is over, or it hangs: nothing of its is wanted any more) and reap it; ``why``, if
        given, is how it ended."""
        self.hand_over()
        if self.died is None:
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            how = self._reap()
            self.died = why or how


_current: ReportProcess | None = None


def start() -> ReportProcess | None:
    """Fork the report process, where that is safe and not turned off; the one running, or None."""
    global _current
    from hil.runner.launch import fork_unsafe

    if _current is None and os.environ.get(ENV, "auto") != "off" and fork_unsafe() is None:
        _current = ReportProcess(timeout())
    return _current


def renderer():
    """Who draws this run's report: its report process, or this process."""
    return _current if _current is not None and _current._req is not None else HERE


def trouble() -> str | None:
    """What went wrong with this run's report process (it died: the figures it was drawing are listed in
    report.md as not plotted, naming how), or None."""
    if _current is None or _current.lost is None:
        return None
    return f"the report process {_current.lost}; report.md lists the figures it did not draw"


def hand_over() -> None:
    if _current is not None:
        _current.hand_over()


def stop() -> None:
    global _current
    if _current is not None:
        _current.stop()
        _current = None


def _serve(req: int, rep: int, parent: int) -> None:  # pragma: no cover (a forked child; tests run it for real)
    """The report process's life: import what drawing needs, then answer each request until the run's
    pipe closes."""
    code = 0
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the run's: it still writes its report
        from setproctitle import setproctitle

        from hil.runner.launch import die_with

        die_with(parent)
        setproctitle(f"{TITLE} (of hil run, pid {parent})")  # ps tells it from the run's own process
        import matplotlib.backends.backend_agg  # noqa: F401  (what the first figure would import)
        import matplotlib.figure  # noqa: F401
        import matplotlib.layout_engine  # noqa: F401

        import hil.report.html  # noqa: F401

        while True:
            try:
                kind, payload = _recv(req)
            except EOFError:
                break
            try:
                answer = (True, _draw_parallel(payload) if kind == "draw" else HERE.page(payload))
            except Exception as exc:
                answer = (False, exc)
            _send(rep, answer)
    except BrokenPipeError:
        pass
    except BaseException:
        code = 1
        import traceback

        traceback.print_exc()
    finally:
        os._exit(code)


def _draw_parallel(drawings: list[Drawing]) -> list[str | None]:  # pragma: no cover (in the report process)
    """``HERE.draw`` of ``drawings``, spread over a process a core (forked from this one; a share each)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    from hil.runner.launch import die_with

    k = max(1, min(cores, len(drawings)))
    workers, me = [], os.getpid()
    for i in range(1, k):
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:
            os.close(r)
            code = 0
            try:
                die_with(me)  # a report process killed (its run ended, it hung) takes its helpers with it
                _send(w, _outcome(drawings[i::k]))
            except BaseException:
                code = 1
            finally:
                os._exit(code)
        os.close(w)
        workers.append((i, pid, r))
    why: list[Any] = [None] * len(drawings)
    why[0::k] = _outcome(drawings[0::k])
    for i, pid, r in workers:
        try:
            why[i::k] = _recv(r)
            os.waitpid(pid, 0)
        except EOFError:
            how = _how(os.waitpid(pid, 0)[1])
            why[i::k] = [f"its drawing process {how}"] * len(drawings[i::k])
        finally:
            os.close(r)
    for w in why:
        if isinstance(w, OSError):
            raise w
    return why


def _outcome(drawings: list[Drawing]) -> list[Any]:  # pragma: no cover (in the report process)
    """``HERE.draw``'s answers, or the OSError it raised in place of each (the caller raises it)."""
    try:
        return HERE.draw(drawings)
    except OSError as exc:
        return [exc] * len(drawings)
