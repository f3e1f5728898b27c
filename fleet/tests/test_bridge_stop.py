"""A stop at any moment of the bridge's start-up ends it cleanly, the way the ground station's
supervisor runs it (own session, stop signals held until the bridge handles them): exit status 0,
no traceback, its alive key cleared — never a bridge that goes on running after its stop."""

from __future__ import annotations

import io
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import redis

from agent.launch.supervisor import Child, Supervisor
from fleet.bridge import keys
from fleet.tests.support import unique_topics
from tests.support.fleet import ROOT
from tests.support.keys import run_keystore

STOP_WAIT_S = 20.0


@pytest.mark.parametrize(
    "moment",
    [(0.0, signal.SIGINT), (0.5, signal.SIGTERM), (1.5, signal.SIGINT), (None, signal.SIGINT)],
    ids=["at-start", "during-django-set-up", "during-imports", "once-alive"],
)
def test_a_stop_at_any_moment_of_start_up_ends_the_bridge_cleanly(
    moment: tuple[float | None, signal.Signals],
    bridge_redis_url: str,
    rdb: redis.Redis,
    migrated_db: Path,
    tmp_path: Path,
) -> None:
    """``moment``: seconds after the start (None: once its alive key is set), and the signal."""
    delay_s, sig = moment
    db = tmp_path / "bridge.sqlite3"
    shutil.copy(migrated_db, db)
    rdb.delete(keys.ALIVE)
    env = {
        **os.environ,
        "REDIS_URL": bridge_redis_url,
        "DATABASE_URL": f"sqlite:///{db}",
        "FLEETDECK_KEYSTORE": str(run_keystore().root),
        **{f"FLEETDECK_TOPIC_{kind.upper()}": topic for kind, topic in unique_topics().items()},
    }
    out = io.StringIO()
    supervisor = Supervisor(out=out, grace_s=STOP_WAIT_S, env=env)
    bridge = Child("bridge", [sys.executable, str(ROOT / "manage.py"), "fleet_bridge"], hold_signals=True)
    try:
        started = time.monotonic()
        supervisor.start(bridge)
        assert bridge.process is not None
        if delay_s is None:
            deadline = started + 90
            while not rdb.exists(keys.ALIVE):
                assert bridge.process.poll() is None, out.getvalue()
                assert time.monotonic() < deadline, out.getvalue()
                time.sleep(0.05)
        else:
            time.sleep(max(0.0, started + delay_s - time.monotonic()))
        bridge.process.send_signal(sig)
        try:
            status: int | str = bridge.process.wait(STOP_WAIT_S)
        except subprocess.TimeoutExpired:
            status = "still running"
    finally:
        supervisor.stop_all()
    text = out.getvalue()
    assert status == 0, text[-6000:]
    assert "Traceback" not in text, text[-6000:]
    assert not rdb.exists(keys.ALIVE)
