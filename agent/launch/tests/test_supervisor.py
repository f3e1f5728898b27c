"""The supervisor against real child processes (small Python one-liners)."""

from __future__ import annotations

import io
import os
import sys
import threading
import time

import pytest

from agent.launch import supervisor as supervisor_module
from agent.launch.supervisor import Child, Supervisor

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


def _wait_for(out: io.StringIO, text: str, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while text not in out.getvalue():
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


def test_wait_reports_the_first_child_that_dies_on_its_own() -> None:
    supervisor = Supervisor(out=io.StringIO(), grace_s=5)
    supervisor.start(_child("sim", SLEEPER))
    supervisor.start(_child("drone02", "import sys; sys.exit(3)"))
    died = supervisor.wait(threading.Event())
    assert died is not None
    assert died.name == "drone02"
    assert died.process is not None and died.process.returncode == 3
    statuses = supervisor.stop_all()
    assert set(statuses) == {"sim", "drone02"}
    assert all(not c.running() for c in supervisor.children)


def test_wait_returns_none_when_a_stop_is_requested() -> None:
    supervisor = Supervisor(out=io.StringIO(), grace_s=5)
    supervisor.start(_child("sim", SLEEPER))
    stop = threading.Event()
    threading.Timer(0.3, stop.set).start()
    assert supervisor.wait(stop) is None
    supervisor.stop_all()
    assert not supervisor.children[0].running()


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
