import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "tests" / "scenarios"

# hil's pytest plugin collects scenario files in folders named on the command line (`pytest tests/`): the
# scenarios the tests themselves run are no tests of their own.
collect_ignore_glob = ["scenarios/*.yaml"]

# The Ctrl-C tests send SIGINT to the runs they start. A suite started in the background by a shell without job
# control (`make test &`, `nohup ... &`) has SIGINT ignored, and every process it starts would inherit that (hil,
# like any Unix tool, keeps an ignored SIGINT ignored): restore the interpreter's own handler, so each run gets the
# default disposition.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

# Test node types live in tests/nodes.py; child processes of the procs layout import them too.
os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))


def free_udp_port() -> int:
    """A loopback UDP port the OS had free a moment ago (the machine is shared: no fixed ports)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def hil_cli(*args, cwd=ROOT, timeout=240):
    """Run the real `hil` command; return the completed process (text output)."""
    return subprocess.run([sys.executable, "-m", "hil.cli", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout)


@pytest.fixture
def write_scenario(tmp_path):
    def write(text: str, name: str = "s.yaml") -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path

    return write


def real_time_run(attempt, passed, tries: int = 2):
    """A run paced by the wall clock on this 2-core VM: a burst of descheduling (tens of ms while other jobs
    run, see the dependency notes) can push one step response past its limit, so a failed attempt is run
    again; ``tries`` failures in a row are a real regression. ``attempt(i)`` runs, ``passed(res)`` judges."""
    for i in range(tries):
        res = attempt(i)
        if passed(res):
            break
    return res


#: The real-time settings a real-time test asks for where it may (root): SCHED_FIFO 80 and the garbage
#: collector out of the steps (``--set`` overrides; each process of the run applies them to its loop).
RT_SETTINGS = ["realtime.priority=80", "realtime.gc=slack"] if os.geteuid() == 0 else []


def assert_held_or_lost(res) -> None:
    """A real-time run under whatever load the machine has: it passed, or it ended as REALTIME_LOST with its
    checks not judged and the nodes named -- never a check failure blamed on the controller."""
    from hil.runner import PASSED, REALTIME_LOST

    assert res.exit_code in (PASSED, REALTIME_LOST), (res.exit_code, res.error,
                                                       [r.message for r in res.results if not r.passed])
    if res.exit_code == REALTIME_LOST:
        assert res.error.startswith("real time lost: node ") and res.realtime_lost, res.error
        assert all(r.verdict == "NOT JUDGED" for r in res.results)
