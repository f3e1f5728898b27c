"""What the mission's process has, seen from outside through /proc while it runs: a clean
environment, no descriptor but its pipe, no room to open one, its limits, a session of its own."""

from __future__ import annotations

import ast
import os
from collections.abc import Iterator
from pathlib import Path

import psutil
import pytest

from fleet.client import FleetClient
from missions.engine.tests.support import Run, wait_for


@pytest.fixture
def sandbox(bare_fleet: FleetClient, monkeypatch: pytest.MonkeyPatch) -> Iterator[psutil.Process]:
    """A mission sleeping in its sandbox, started by a worker holding secrets in its environment."""
    monkeypatch.setenv("DATABASE_URL", "postgres://worker:secret@db/fleetdeck")
    monkeypatch.setenv("DJANGO_SECRET_KEY", "not-for-missions")
    mission = Run('log("up")\nsleep(600)\n', bare_fleet, limits={"cpu_s": 7.0, "memory_mb": 300})
    mission.wait_log(lambda t: t == "up", "the mission to start")

    def child() -> psutil.Process | None:
        # The one running the mission: a spare sandbox waiting for its mission has a single thread.
        found = [
            p
            for p in psutil.Process().children()
            if "missions.sandbox.child" in " ".join(p.cmdline()) and p.num_threads() > 1
        ]
        return found[0] if found else None

    proc = wait_for(child, "the sandbox process")
    yield proc
    mission.control.cancel()
    mission.wait(30)


def test_the_sandbox_has_no_environment_of_the_worker(sandbox: psutil.Process) -> None:
    environ = sandbox.environ()
    assert set(environ) == {"PATH", "LANG", "LC_ALL", "MALLOC_ARENA_MAX"}, environ
    assert "secret" not in repr(environ)


def test_the_sandbox_holds_only_its_pipe_and_stderr(sandbox: psutil.Process) -> None:
    fds = sorted(int(fd) for fd in os.listdir(f"/proc/{sandbox.pid}/fd"))
    assert fds == [0, 1, 2], fds
    for fd in fds:
        assert os.readlink(f"/proc/{sandbox.pid}/fd/{fd}").startswith("pipe:")
    assert not sandbox.net_connections(kind="all")


def test_the_sandbox_can_open_no_descriptor_and_write_no_file(sandbox: psutil.Process) -> None:
    limits = Path(f"/proc/{sandbox.pid}/limits").read_text()
    row = {line[:26].strip(): line[26:].split() for line in limits.splitlines()[1:]}
    assert row["Max open files"][:2] == ["3", "3"]  # every number below is taken: nothing can be opened
    assert row["Max file size"][:2] == ["0", "0"]
    assert row["Max cpu time"][:2] == ["7", "9"]
    assert row["Max address space"][:2] == [str(300 * 1024 * 1024)] * 2
    assert row["Max core file size"][:2] == ["0", "0"]


def test_the_sandbox_runs_in_a_session_of_its_own_in_the_root_directory(sandbox: psutil.Process) -> None:
    assert os.getsid(sandbox.pid) == sandbox.pid != os.getsid(0)
    assert sandbox.cwd() == "/"
    assert "-I" in sandbox.cmdline() and "-S" in sandbox.cmdline()


def test_code_that_escaped_the_language_still_opens_no_file_and_no_socket(tmp_path: Path) -> None:
    """The process limits alone, with plain Python after them (what an escape from RestrictedPython
    would run): opening a file, a socket or a pipe fails, and so does writing a file."""
    import subprocess
    import sys

    from missions.sandbox.process import CHILD_ENV, CHILD_PATH

    probe = f"""
import sys; sys.path[:0] = {CHILD_PATH!r}
import socket
from missions.sandbox.child import lock_down
lock_down({{"cpu_s": 5, "memory_mb": 300}})
for name, attempt in [
    ("file", lambda: open("/etc/hostname")),
    ("socket", lambda: socket.socket()),
    ("pipe", lambda: __import__("os").pipe()),
]:
    try:
        attempt()
        print(name, "opened")
    except OSError as exc:
        print(name, exc.errno == 24)
"""
    done = subprocess.run(
        [sys.executable, "-I", "-S", "-c", probe],
        env=CHILD_ENV,
        cwd="/",
        stdin=subprocess.PIPE,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert done.stdout.split("\n")[:3] == ["file True", "socket True", "pipe True"], done.stdout + done.stderr


def test_the_sandbox_loads_no_fleet_client_database_or_ros() -> None:
    """What the sandbox imports to run a mission: no Redis client, Django, ROS 2 or validator."""
    import subprocess
    import sys

    from missions.sandbox.process import CHILD_ENV, CHILD_PATH

    probe = (
        f"import sys; sys.path[:0] = {CHILD_PATH!r}; import missions.sandbox.child; "
        "print(sorted({m.split('.')[0] for m in sys.modules}))"
    )
    done = subprocess.run(
        [sys.executable, "-I", "-S", "-c", probe],
        env=CHILD_ENV,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    loaded = set(ast.literal_eval(done.stdout))
    assert not loaded & {"redis", "django", "rclpy", "jsonschema", "fleet", "pymavlink", "psutil"}, loaded
