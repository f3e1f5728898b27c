"""The README's run command end to end: the whole ground station with a simulated fleet comes up,
serves the drones with the printed token, keeps running when one of its processes is killed (that
one is restarted), and stops every process on a SIGINT sent to it alone."""

from __future__ import annotations

import json
import os
import re
import signal
import stat
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from typing import Any

import psutil

from tests.isolation import free_port, free_port_base
from tests.ros_probe import wait_until
from tests.support.fleet import ROOT

TOKEN = re.compile(r"API token: ([0-9a-f]{40})")
PASSWORD = re.compile(r"Operator \(created now\): user 'operator', password '([^']+)'")


def get_json(url: str, token: str) -> Any:
    request = urllib.request.Request(url, headers={"Authorization": f"Token {token}"})
    with urllib.request.urlopen(request, timeout=5) as response:
        return json.loads(response.read())


def post_status(url: str, token: str, body: dict[str, Any]) -> int:
    headers = {"Authorization": f"Token {token}", "Content-Type": "application/json"}
    request = urllib.request.Request(url, data=json.dumps(body).encode(), headers=headers)
    try:
        with urllib.request.urlopen(request, timeout=5) as response:
            return response.status
    except urllib.error.HTTPError as exc:
        return exc.code


def child_pid(run: subprocess.Popen[str], *argv: str) -> int:
    """The pid of the one process ``run`` started whose command line holds ``argv`` in a row."""
    n = len(argv)
    (pid,) = [
        p.pid
        for p in psutil.Process(run.pid).children()
        if any(p.cmdline()[i : i + n] == list(argv) for i in range(len(p.cmdline())))
    ]
    return pid


def restarted_pid(lines: list[str], name: str) -> int:
    pattern = re.compile(rf"^fleetdeck: {re.escape(name)} restarted \(pid (\d+), restart 1\)$")
    match = wait_until(lambda: next(filter(None, (pattern.match(x.rstrip()) for x in lines)), None), 90, name)
    return int(match[1])


def test_the_run_command_serves_the_fleet_restarts_a_killed_process_and_stops_on_sigint(tmp_path):
    port = free_port("tcp")
    udp, tcp = free_port_base(2, 1, "udp"), free_port_base(2, 10, "tcp")
    # The run's own defaults: no Redis, database or keystore of the test run.
    own = ("REDIS_URL", "DATABASE_URL", "FLEETDECK_KEYSTORE")
    env = {key: value for key, value in os.environ.items() if key not in own}
    env.update({"FLEETDECK_VAR_DIR": str(tmp_path / "var"), "PYTHONUNBUFFERED": "1"})
    argv = [sys.executable, "-m", "webapp.run", "--port", str(port), "-n", "2", "--speedup", "4"]
    argv += ["--udp-base", str(udp), "--tcp-base", str(tcp), "--control-port", str(free_port("tcp"))]
    run = subprocess.Popen(
        argv, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        start_new_session=True,
    )  # fmt: skip
    lines: list[str] = []
    stdout = run.stdout
    assert stdout is not None
    reader = threading.Thread(target=lambda: lines.extend(iter(stdout.readline, "")), daemon=True)
    reader.start()
    children: list[psutil.Process] = []
    try:
        token = wait_until(lambda: next((m[1] for m in map(TOKEN.search, lines) if m), None), 120,
                           "the banner with the API token")  # fmt: skip
        assert any(PASSWORD.search(line) for line in lines), "the first run prints the generated password"
        api = f"http://127.0.0.1:{port}/api/drones"
        drones = wait_until(lambda: len(get_json(api, token)) == 2 and get_json(api, token), 90, "two drones")
        assert {d["info"]["droneId"] for d in drones} == {"drone01", "drone02"}
        assert all(d["info"]["state"] == "ready" for d in drones), drones
        web, worker = child_pid(run, "-m", "daphne"), child_pid(run, "-m", "celery")
        bridge, drone01 = (
            child_pid(run, "manage.py", "fleet_bridge"),
            child_pid(run, "-m", "agent", "drone01"),
        )
        others = [web, worker, child_pid(run, "-m", "agent.sim"), child_pid(run, "-m", "agent", "drone02")]

        os.kill(bridge, signal.SIGKILL)
        assert restarted_pid(lines, "bridge") != bridge
        arm = {"mode": "action", "cmd": "arm"}
        wait_until(lambda: post_status(f"{api}/drone02/cmd", token, arm) == 200, 90, "commands sent again")

        os.kill(drone01, signal.SIGKILL)
        assert restarted_pid(lines, "drone01") != drone01
        since_ms = time.time() * 1000
        wait_until(
            lambda: (get_json(f"{api}/drone01", token).get("telem") or {}).get("timestamp", 0) > since_ms,
            90,
            "telemetry of the new drone01 through the API",
        )
        assert all(psutil.pid_exists(pid) for pid in others), "the other processes ran on"
        assert f"fleetdeck: bridge (pid {bridge}) killed by SIGKILL; restarting it in 1 s\n" in lines
        children = psutil.Process(run.pid).children(recursive=True)
        assert len(children) >= 6  # redis, web, bridge, worker, simulator, agents
    finally:
        run.send_signal(signal.SIGINT)  # to the run process alone, as a supervisor would send it
        try:
            run.wait(60)
        except subprocess.TimeoutExpired:
            os.killpg(run.pid, signal.SIGKILL)
            raise
    output = "".join(lines)
    assert run.returncode == 0, output[-4000:]
    assert "fleetdeck: stopped (" in output
    survivors = [c for c in children if c.is_running() and c.status() != psutil.STATUS_ZOMBIE]
    assert survivors == [], output[-4000:]
    # What the run left on disk is its user's alone, and the private Redis' password was not shown.
    var = tmp_path / "var"
    modes = {str(p.relative_to(var)): stat.S_IMODE(p.stat().st_mode) for p in [var, *var.rglob("*")]}
    assert modes.pop(".") == 0o700, modes
    assert "operator.json" in modes and "db.sqlite3" in modes, modes
    # The simulated fleet's keys are in the ground's keystore, var/keys (docs/deployment.md).
    assert {"keys/ground.key", "keys/drones/drone01.key", "keys/drones/drone02.key"} <= set(modes), modes
    directories = {name for name in modes if (var / name).is_dir()}
    assert {modes.pop(name) for name in directories} == {0o700}, directories
    assert set(modes.values()) == {0o600}, modes
    assert "Redis: redis://:***@127.0.0.1:" in output
