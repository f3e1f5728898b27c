"""Beat's scheduler: Celery's persistent one, its state file in a private directory it makes
when missing (``FLEETDECK_VAR_DIR`` exists by then only where the database is SQLite)."""

from __future__ import annotations

from pathlib import Path

from celery.beat import PersistentScheduler

from webapp.private_files import private_dir


class PrivateScheduler(PersistentScheduler):
    def setup_schedule(self) -> None:
        # Set by PersistentScheduler.__init__; celery-types does not declare it.
        private_dir(Path(self.schedule_filename).parent)  # type: ignore[attr-defined]
        super().setup_schedule()
