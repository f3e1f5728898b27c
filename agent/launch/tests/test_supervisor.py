"""The supervisor against real child processes (small Python programs)."""

from __future__ import annotations

import io
import os
import signal
import sys
import threading
import time

import pytest

from agent.launch import supervisor as supervisor_module
from agent.launch.supervisor import Backoff, Child, StartFailed, Supervisor

SLEEPER = "import time\nprint('ready', flush=True)\nwhile True: time.sleep(0.1)"
#: Like an agent: says something, then runs until Ctrl-C and exits cleanly on it.
POLITE = (
    "import signal, sys, time\nsignal.signal(signal.SIGINT, lambda *_: sys.exit(0))\n"
    "print('hello from the agent', flush=True)\nwhile True: time.sleep(0.1)"
)
STUBBORN = (
    "import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n"
    "print('ready', flush=True)\nwhile True: time.sleep(0.1)"
)
#: Hung so badly that not even SIGABRT ends it (as a process stuck in the kernel would be).
UNABORTABLE = (
    "import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n"
    "signal.signal(signal.SIGABRT, signal.SIG_IGN)\nprint('ready', flush=True)\nwhile True: time.sleep(0.1)"
)


def _child(name: str, code: str, stage: int = 0) -> Child:
    return Child(name, [sys.executable, "-c", code], stage)


def _wait_for(out: io.StringIO, text: str, timeout: float = 10.0, count: int = 1) -> None:
    deadline = time.monotonic() + timeout
    while out.getvalue().count(text) < count:
        if time.monotonic() > deadline:
            pytest.fail(f"{text!r} never appeared in: {out.getvalue()!r}")
        time.sleep(0.02)


def test_it_forwards_each_childs_output_prefixed_by_its_name() -> None:
    out = io.StringIO()
    supervisor = Supervisor(out=out, grace_s=5)
    # Running until stopped: a child that exits by itself races the SIGINT of stop_all.
    supervisor.start(_child("drone01", POLITE))
    supervisor.start(_child("sim", SLEEPER))
    _wait_for(out, "hello from the agent")
    statuses = supervisor.stop_all()
    lines = out.getvalue().splitlines()
    assert any(line.startswith("drone01") and line.endswith("| hello from the agent") for line in lines)
    assert statuses["drone01"] == 0


def _watch_until(supervisor: Supervisor, out: io.StringIO, text: str, count: int = 1) -> Child | None:
    """Run ``watch`` here, in the main thread as the launcher does (on Linux a child dies with the
    thread that started it), until ``text`` has appeared ``count`` times."""
    stop = threading.Event()

    def stop_when_seen() -> None:
        _wait_for(out, text, count=count)
        stop.set()

    waiter = threading.Thread(target=stop_when_seen, daemon=True)
    waiter.start()
    try:
        return supervisor.watch(stop, poll_s=0.02)
    finally:
        stop.set()
        waiter.join(15)


def test_a_child_that_dies_is_restarted_after_the_back_off_and_the_others_go_on() -> None:
    out = io.StringIO()
    supervisor = Supervisor(out=out, grace_s=5, backoff=Backoff(first_s=0.2))
    sim = supervisor.start(_child("sim", SLEEPER))
    agent = supervisor.start(_child("drone01", POLITE))
    _wait_for(out, "hello from the agent")
    sim_pid, first_pid = sim.pid, agent.pid
    assert first_pid is not None
    os.kill(first_pid, signal.SIGKILL)
    # The new process runs and says so.
    assert _watch_until(supervisor, out, "hello from the agent", count=2) is None
    text = out.getvalue()
    assert f"launcher: drone01 (pid {first_pid}) killed by SIGKILL; restarting it in 0.2 s" in text
    assert f"launcher: drone01 restarted (pid {agent.pid}, restart 1)" in text
    assert agent.pid != first_pid
    assert sim.pid == sim_pid and sim.running()
    assert supervisor.stop_all() == {"sim": -signal.SIGINT, "drone01": 0}


def test_a_crash_loop_is_retried_with_a_doubling_back_off_up_to_its_cap() -> None:
    out = io.StringIO()
    supervisor = Supervisor(out=out, grace_s=5, backoff=Backoff(first_s=0.05, cap_s=0.2, healthy_s=60))
    crashing = supervisor.start(_child("bridge", "import sys; print('crash', flush=True); sys.exit(1)"))
    _watch_until(supervisor, out, "restart 5)")
    supervisor.stop_all()
    delays = [
        line.split("restarting it in ")[1]
        for line in out.getvalue().splitlines()
        if line.startswith("launcher: bridge (pid ") and "exited with status 1" in line
    ]
    assert delays[:5] == [
        "0.05 s",
        "0.1 s, exit 2 in a row",
        "0.2 s, exit 3 in a row",
        "0.2 s, exit 4 in a row",
        "0.2 s, exit 5 in a row",
    ]
    assert crashing.restarts >= 5


def test_a_child_that_stayed_up_long_enough_starts_again_after_the_first_delay() -> None:
    out = io.StringIO()
    supervisor = Supervisor(out=out, grace_s=5, backoff=Backoff(first_s=0.05, cap_s=10, healthy_s=0.2))
    supervisor.start(_child("worker", "import sys, time; time.sleep(0.4); sys.exit(1)"))
    _watch_until(supervisor, out, "restart 2)")
    supervisor.stop_all()
    exits = [line for line in out.getvalue().splitlines() if "exited with status 1" in line]
    assert len(exits) >= 2
    assert all(line.endswith("restarting it in 0.05 s") for line in exits), exits


@pytest.mark.parametrize(
    ("code", "restart", "why"),
    [
        ("import sys; print('bad key: foo', flush=True); sys.exit(2)", True, "a configuration error"),
        ("import sys; print('done', flush=True); sys.exit(0)", False, "not restarted"),
    ],
)
def test_watch_returns_a_child_whose_exit_a_restart_cannot_mend(code: str, restart: bool, why: str) -> None:
    out = io.StringIO()
    supervisor = Supervisor(out=out, grace_s=5)
    supervisor.start(_child("sim", SLEEPER))
    child = _child("drone02", code)
    child.restart = restart
    supervisor.start(child)
    died = supervisor.watch(threading.Event(), poll_s=0.02)
    assert died is child
    (line,) = [line for line in out.getvalue().splitlines() if line.startswith("launcher: drone02 (pid")]
    assert child.process is not None
    assert line.endswith(f"exited with status {child.process.returncode}: {why}, {child.last_line}")
    assert child.restarts == 0
    supervisor.stop_all()
    assert all(not c.running() for c in supervisor.children)


def test_watch_returns_none_when_a_stop_is_requested() -> None:
    supervisor = Supervisor(out=io.StringIO(), grace_s=5)
    supervisor.start(_child("sim", SLEEPER))
    stop = threading.Event()
    threading.Timer(0.3, stop.set).start()
    assert supervisor.watch(stop) is None
    supervisor.stop_all()
    assert not supervisor.children[0].running()


def test_start_ready_returns_once_the_child_says_it_is_ready() -> None:
    out = io.StringIO()
    supervisor = Supervisor(out=out, grace_s=5)
    code = (
        "import time\nprint('loading', flush=True)\ntime.sleep(0.3)\nprint('control 127.0.0.1:1', flush=True)"
    )
    child = Child("sim", [sys.executable, "-c", code + "\nwhile True: time.sleep(0.1)"], ready="control ")
    supervisor.start_ready(child, threading.Event(), timeout_s=30)
    assert "control 127.0.0.1:1" in out.getvalue()
    assert child.running()
    supervisor.stop_all()


def test_a_child_that_exits_before_it_is_ready_is_a_start_failure_naming_its_last_line() -> None:
    supervisor = Supervisor(out=io.StringIO(), grace_s=5)
    said = "agent.sim: cannot listen on TCP 127.0.0.1:5: Address already in use"
    code = f"import sys; print({said!r}); sys.exit(1)"
    child = Child("sim", [sys.executable, "-c", code], ready="control ")
    with pytest.raises(StartFailed) as failure:
        supervisor.start_ready(child, threading.Event(), timeout_s=30)
    assert str(failure.value) == f"sim could not start: it exited with status 1: {said}"


def test_a_child_that_never_says_it_is_ready_is_a_start_failure() -> None:
    supervisor = Supervisor(out=io.StringIO(), grace_s=5)
    child = Child("sim", [sys.executable, "-c", SLEEPER], ready="control ")
    with pytest.raises(StartFailed) as failure:
        supervisor.start_ready(child, threading.Event(), timeout_s=0.5)
    assert str(failure.value) == "sim could not start: it did not say it was ready within 0.5 s"
    supervisor.stop_all()


#: Installs its stop handlers only after a while, like a process busy importing: StopRequest.
LATE_HANDLER = (
    "import time\nfrom agent.ros_spin import StopRequest\nprint('started', flush=True)\ntime.sleep(0.5)\n"
    "with StopRequest() as stop:\n    stop.wait(10)\nprint('stopped by', stop.name(), flush=True)\n"
)


@pytest.mark.parametrize(("hold", "status"), [(True, 0), (False, -signal.SIGINT)])
def test_a_child_that_holds_its_signals_handles_a_stop_sent_before_its_handlers_exist(
    hold: bool, status: int
) -> None:
    out = io.StringIO()
    supervisor = Supervisor(out=out, grace_s=5)
    child = _child("sensor", LATE_HANDLER)
    child.hold_signals = hold
    supervisor.start(child)
    _wait_for(out, "| started")
    assert supervisor.stop_all() == {"sensor": status}
    assert ("stopped by SIGINT" in out.getvalue()) is hold


def test_it_describes_how_a_child_ended() -> None:
    assert supervisor_module.describe_status(1) == "exited with status 1"
    assert supervisor_module.describe_status(-9) == "killed by SIGKILL"
    assert supervisor_module.describe_status(None) == "is still running"


def test_stop_all_interrupts_later_stages_first_and_kills_stragglers() -> None:
    out = io.StringIO()
    supervisor = Supervisor(out=out, grace_s=0.5)
    # Each child prints when it gets SIGINT, so the order of shutdown is visible in the output.
    on_int = (
        "import signal, sys, time\n"
        "def bye(*_):\n    print('interrupted', flush=True); sys.exit(0)\n"
        "signal.signal(signal.SIGINT, bye)\nprint('ready', flush=True)\nwhile True: time.sleep(0.05)"
    )
    sim = supervisor.start(_child("sim", on_int, stage=0))
    agent = supervisor.start(_child("agent", on_int, stage=1))
    stubborn = supervisor.start(_child("stubborn", STUBBORN, stage=1))
    for name in ("sim", "agent", "stubborn"):
        _wait_for(out, f"{name:<10} | ready")
    statuses = supervisor.stop_all()
    text = out.getvalue()
    assert text.index("agent      | interrupted") < text.index("sim        | interrupted")
    assert "stubborn (pid" in text and "aborting it" in text
    # Aborted, it printed where it hung (faulthandler) before it died of SIGABRT.
    assert "stubborn   | Fatal Python error: Aborted" in text
    assert 'stubborn   |   File "<string>", line 4 in <module>' in text
    assert statuses == {"sim": 0, "agent": 0, "stubborn": -6}
    for child in (sim, agent, stubborn):
        assert child.pid is not None
        with pytest.raises(ProcessLookupError):
            os.kill(child.pid, 0)


def test_a_child_that_survives_the_abort_is_killed(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(supervisor_module, "ABORT_WAIT_S", 0.5)
    out = io.StringIO()
    supervisor = Supervisor(out=out, grace_s=0.5)
    child = supervisor.start(_child("hung", UNABORTABLE))
    _wait_for(out, "hung       | ready")
    assert supervisor.stop_all() == {"hung": -9}
    assert child.pid is not None
    with pytest.raises(ProcessLookupError):
        os.kill(child.pid, 0)
