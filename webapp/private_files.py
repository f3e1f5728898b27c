"""Directories and files that only the user running Fleetdeck may read.

``var/`` holds the SQLite database (sessions, password hashes, API token digests), the saved
operator password and the run files. It is made 0700 wherever it is created, and an existing one
that others can read is tightened; the files Fleetdeck writes are created 0600, never widened
afterwards. Framework-free: the settings and the run script both need it before Django is set up.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

__all__ = ["NotPrivate", "private_dir", "private_file", "private_sqlite", "write_private"]

#: SQLite's companions of a database file: they hold its latest writes and take its mode.
SQLITE_COMPANIONS = ("-wal", "-shm", "-journal")


class NotPrivate(RuntimeError):
    """A path others can read could not be made private (it belongs to another user)."""


def _restrict(path: Path, mode: int) -> None:
    current = stat.S_IMODE(path.stat().st_mode)
    if current & 0o077 == 0:
        return
    try:
        os.chmod(path, mode)
    except PermissionError:
        raise NotPrivate(
            f"{path} can be read by other users (mode {current:o}) and is not ours to change: "
            f"chmod {mode:o} it as its owner, or point FLEETDECK_VAR_DIR elsewhere"
        ) from None


def private_dir(path: Path) -> Path:
    """``path`` as a directory with mode 0700, created if missing (parents too)."""
    path.mkdir(mode=0o700, parents=True, exist_ok=True)
    _restrict(path, 0o700)
    return path


def private_file(path: Path) -> Path:
    """``path`` as a file with mode 0600: created empty if missing, tightened if others can read it."""
    os.close(os.open(path, os.O_RDONLY | os.O_CREAT, 0o600))
    _restrict(path, 0o600)
    return path


def write_private(path: Path, text: str) -> None:
    """Write ``text`` to ``path``, a file only this user can read, not even for a moment."""
    with os.fdopen(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600), "w") as out:
        out.write(text)
    _restrict(path, 0o600)


def private_sqlite(database: Path, var_dir: Path) -> None:
    """The SQLite ``database`` file and its companions 0600, created private in a private
    ``var_dir`` when it lives there; another directory is created 0700 when missing and otherwise
    left as its owner set it. SQLite gives the companions it creates the mode of the database file,
    so creating that one private is enough for the rest."""
    if database.parent.absolute() == var_dir.absolute():
        private_dir(var_dir)
    else:
        database.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    private_file(database)
    for suffix in SQLITE_COMPANIONS:
        companion = database.with_name(database.name + suffix)
        if companion.exists():
            _restrict(companion, 0o600)
