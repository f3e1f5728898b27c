"""Beat's scheduler keeps its state in a private directory, made when missing (a PostgreSQL
deployment has no var/ until then)."""

from __future__ import annotations

import stat
from pathlib import Path

from webapp.beat import PrivateScheduler
from webapp.celery import app


def test_the_schedule_file_directory_is_made_private_when_missing(tmp_path: Path) -> None:
    where = tmp_path / "var" / "beat"
    scheduler = PrivateScheduler(app=app, schedule_filename=str(where / "celerybeat-schedule"), lazy=False)
    try:
        assert stat.S_IMODE(where.stat().st_mode) == 0o700
        assert any(where.iterdir()), "the schedule was written there"
    finally:
        scheduler.close()
