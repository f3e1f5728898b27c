"""The README's run command end to end: the whole ground station with a simulated fleet comes up,
serves the drones with the printed token, and stops every process on Ctrl-C."""

from __future__ import annotations

import json
import os
import re
import signal
import stat
import subprocess
import sys
import threading
import urllib.request

import psutil

from tests.isolation import free_port
from tests.ros_probe import wait_until
from tests.support.fleet import ROOT

TOKEN = re.compile(r"API token: ([0-9a-f]{40})")
PASSWORD = re.compile(r"Operator \(created now\): user 'operator', password '([^']+)'")


def get_json(url: str, token: str) -> object:
    request = urllib.request.Request(url, headers={"Authorization": f"Token {token}"})
    with urllib.request.urlopen(request, timeout=5) as response:
        return json.loads(response.read())


def test_the_run_command_serves_the_simulated_fleet_and_stops_everything_on_ctrl_c(tmp_path):
    port = free_port("tcp")
    env = {key: value for key, value in os.environ.items() if key not in ("REDIS_URL", "DATABASE_URL")}
    env.update({"FLEETDECK_VAR_DIR": str(tmp_path / "var"), "PYTHONUNBUFFERED": "1"})
    run = subprocess.Popen(
        [sys.executable, "-m", "webapp.run", "--port", str(port), "-n", "2", "--speedup", "4"],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        start_new_session=True,
    )  # fmt: skip
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(run.stdout.readline, "")), daemon=True)
    reader.start()
    children: list[psutil.Process] = []
    try:
        token = wait_until(lambda: next((m[1] for m in map(TOKEN.search, lines) if m), None), 120,
                           "the banner with the API token")  # fmt: skip
        assert any(PASSWORD.search(line) for line in lines), "the first run prints the generated password"
        url = f"http://127.0.0.1:{port}/api/drones"
        drones = wait_until(lambda: len(get_json(url, token)) == 2 and get_json(url, token), 90, "two drones")
        assert {d["info"]["droneId"] for d in drones} == {"drone01", "drone02"}
        assert all(d["info"]["state"] == "ready" for d in drones), drones
        children = psutil.Process(run.pid).children(recursive=True)
        assert len(children) >= 6  # redis, web, bridge, worker, launcher, simulator, agents
    finally:
        os.killpg(run.pid, signal.SIGINT)  # what Ctrl-C in the terminal does
        try:
            run.wait(60)
        except subprocess.TimeoutExpired:
            os.killpg(run.pid, signal.SIGKILL)
            raise
    output = "".join(lines)
    assert run.returncode == 0, output[-4000:]
    assert "fleetdeck: stopped" in output
    survivors = [c for c in children if c.is_running() and c.status() != psutil.STATUS_ZOMBIE]
    assert survivors == [], output[-4000:]
    # What the run left on disk is its user's alone, and the private Redis' password was not shown.
    var = tmp_path / "var"
    modes = {str(p.relative_to(var)): stat.S_IMODE(p.stat().st_mode) for p in [var, *var.rglob("*")]}
    assert modes["."] == 0o700 and modes["run"] == 0o700, modes
    assert {m for name, m in modes.items() if name not in (".", "run")} == {0o600}, modes
    assert "Redis: redis://:***@127.0.0.1:" in output
