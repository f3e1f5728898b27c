"""Celery processes of a ground station for end-to-end tests: mission workers and beat, on the
ground's SQLite file and Redis database, as ``docs/missions.md`` deploys them."""

from __future__ import annotations

import os
import signal
import sys
from itertools import count
from pathlib import Path

from tests.ros_probe import wait_until
from tests.support.fleet import ManagedProcess
from tests.support.ground import GroundStation

#: Short enough that a test sees a dead worker's mission end within seconds.
MISSION_ENV = {
    "FLEETDECK_MISSION_HEARTBEAT_TTL_S": "3",
    "FLEETDECK_MISSION_REAP_PERIOD_S": "1",
    "FLEETDECK_MISSION_DISPATCH_PERIOD_S": "0.5",
    "FLEETDECK_MISSION_WALL_S": "300",
    "FLEETDECK_MISSION_COMMAND_TIMEOUT_S": "120",
}
_names = count(1)


def celery_env(ground: GroundStation, var_dir: Path, **extra: str) -> dict[str, str]:
    return {
        "REDIS_URL": ground.redis_url,
        "DATABASE_URL": ground.database_url,
        "FLEETDECK_VAR_DIR": str(var_dir),
        **MISSION_ENV,
        **extra,
    }


class MissionWorker(ManagedProcess):
    """``celery -A webapp worker --pool threads -Q missions``; ready once it says so."""

    def __init__(self, ground: GroundStation, var_dir: Path, slots: int = 32, **env: str):
        name = f"worker{next(_names)}"
        argv = [sys.executable, "-m", "celery", "-A", "webapp", "worker", "--pool", "threads"]
        argv += ["--concurrency", str(slots), "-Q", "missions", "-n", f"{name}@%h", "--loglevel", "INFO"]
        argv += ["--without-gossip", "--without-mingle", "--without-heartbeat"]
        super().__init__(f"celery-{name}", argv, celery_env(ground, var_dir, **env))
        wait_until(self._ready, 90, f"{name} ready")

    def _ready(self) -> bool:
        if self.proc.poll() is not None:
            raise AssertionError(f"{self.name} exited with {self.proc.returncode}:\n{self.output()}")
        return " ready." in self.output()

    @property
    def pid(self) -> int:
        return self.proc.pid

    def kill(self) -> None:
        """SIGKILL, as a crash or a lost host: nothing of it runs on."""
        self.stop(signal.SIGKILL)


class Housekeeper(ManagedProcess):
    """Beat and a worker of the ``housekeeping`` queue only: the reaper, the scheduler, the purge."""

    def __init__(self, ground: GroundStation, var_dir: Path):
        argv = [sys.executable, "-m", "celery", "-A", "webapp", "worker", "-B", "--pool", "threads"]
        argv += ["--concurrency", "4", "-Q", "housekeeping", "-n", f"housekeeper{os.getpid()}@%h"]
        argv += ["--loglevel", "INFO", "--without-gossip", "--without-mingle", "--without-heartbeat"]
        super().__init__("celery-housekeeper", argv, celery_env(ground, var_dir))
        wait_until(lambda: " ready." in self.output(), 90, "the housekeeper ready")
