"""Beat's scheduler: Celery's persistent one, its state file in a private directory it makes
when missing (``FLEETDECK_VAR_DIR`` exists by then only where the database is SQLite), and the
files of that state private too (``webapp/private_files.py``)."""

from __future__ import annotations

import os
from pathlib import Path

from celery.beat import PersistentScheduler

from webapp.private_files import private_dir, private_file


class PrivateScheduler(PersistentScheduler):
    def setup_schedule(self) -> None:
        # Set by PersistentScheduler.__init__; celery-types does not declare it.
        schedule = Path(self.schedule_filename)  # type: ignore[attr-defined]
        private_dir(schedule.parent)
        # shelve takes no file mode: the files it creates (and dbm.dumb re-creates on each sync,
        # with the mode computed when it opened them) take the umask's. Only for the open itself.
        previous = os.umask(0o077)
        try:
            super().setup_schedule()
        finally:
            os.umask(previous)
        for path in schedule.parent.glob(f"{schedule.name}*"):
            private_file(path)  # one written by an earlier version, under a permissive umask
