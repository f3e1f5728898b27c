"""var/ and the files in it are readable by their owner alone, also under a permissive umask; the
settings make the SQLite database private in a fresh interpreter, as every process starts."""

from __future__ import annotations

import json
import os
import sqlite3
import stat
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.support.settings import run_with_settings
from webapp.private_files import NotPrivate, private_dir, private_file, private_sqlite, write_private


def mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.fixture(autouse=True)
def permissive_umask() -> Iterator[None]:
    """A umask that makes world-readable files by default, as most desktop systems have."""
    previous = os.umask(0o022)
    yield
    os.umask(previous)


def test_a_new_var_directory_and_its_parents_are_created_private(tmp_path: Path) -> None:
    var = private_dir(tmp_path / "install" / "var")
    assert mode(var) == 0o700


def test_an_existing_var_directory_readable_by_others_is_tightened(tmp_path: Path) -> None:
    var = tmp_path / "var"
    var.mkdir(mode=0o755)
    os.chmod(var, 0o755)
    private_dir(var)
    assert mode(var) == 0o700


def test_a_new_file_is_private_and_an_existing_one_keeps_its_content(tmp_path: Path) -> None:
    created = private_file(tmp_path / "new")
    assert mode(created) == 0o600 and created.read_bytes() == b""
    old = tmp_path / "old"
    old.write_text("kept")
    os.chmod(old, 0o644)
    private_file(old)
    assert mode(old) == 0o600 and old.read_text() == "kept"


def test_written_files_are_private_from_the_first_byte(tmp_path: Path) -> None:
    path = tmp_path / "operator.json"
    path.write_text("{}")
    os.chmod(path, 0o644)  # left by an earlier version
    write_private(path, '{"password": "x"}')
    assert mode(path) == 0o600 and json.loads(path.read_text()) == {"password": "x"}


def test_sqlite_gives_its_write_ahead_log_the_private_mode_of_the_database(tmp_path: Path) -> None:
    database = tmp_path / "var" / "db.sqlite3"
    private_sqlite(database, tmp_path / "var")
    connection = sqlite3.connect(database)
    connection.execute("PRAGMA journal_mode=WAL")
    connection.execute("CREATE TABLE t (x)")
    connection.execute("INSERT INTO t VALUES (1)")
    connection.commit()
    companions = [database.with_name(database.name + s) for s in ("-wal", "-shm")]
    assert all(p.exists() for p in companions)
    assert {p.name: mode(p) for p in [database, *companions]} == {
        "db.sqlite3": 0o600,
        "db.sqlite3-wal": 0o600,
        "db.sqlite3-shm": 0o600,
    }
    connection.close()


def test_a_database_outside_var_leaves_its_existing_directory_alone(tmp_path: Path) -> None:
    shared = tmp_path / "srv"
    shared.mkdir()
    os.chmod(shared, 0o755)
    private_sqlite(shared / "fleet.db", tmp_path / "var")
    assert mode(shared) == 0o755
    assert mode(shared / "fleet.db") == 0o600
    assert not (tmp_path / "var").exists()


def test_a_readable_file_that_cannot_be_changed_is_refused_by_name() -> None:
    # The kernel refuses chmod on /proc files to everyone, root included: the same refusal as on a
    # file of another user's.
    path = Path("/proc/self/status")
    with pytest.raises(NotPrivate, match=r"^/proc/self/status can be read by other users \(mode 444\)"):
        private_file(path)


def test_the_settings_make_a_fresh_var_and_its_database_private(tmp_path: Path) -> None:
    var = tmp_path / "var"
    code = (
        "import os; os.umask(0o022); import django; django.setup(); "
        "from django.db import connection; connection.cursor().execute('CREATE TABLE t (x)')"
    )
    result = run_with_settings(
        code,
        tmp_path,
        {"FLEETDECK_VAR_DIR": str(var)},
        inherit=lambda name: name not in ("DATABASE_URL", "FLEETDECK_VAR_DIR"),
    )
    assert result.returncode == 0, result.stderr
    assert mode(var) == 0o700
    files = {p.name: mode(p) for p in var.iterdir()}
    assert files["db.sqlite3"] == 0o600
    assert set(files.values()) == {0o600}, files


def test_the_settings_tighten_a_var_left_readable_by_an_earlier_version(tmp_path: Path) -> None:
    var = tmp_path / "var"
    var.mkdir()
    (var / "db.sqlite3").write_bytes(b"")
    os.chmod(var, 0o755)
    os.chmod(var / "db.sqlite3", 0o644)
    result = run_with_settings(
        "import django; django.setup()",
        tmp_path,
        {"FLEETDECK_VAR_DIR": str(var)},
        inherit=lambda name: name not in ("DATABASE_URL", "FLEETDECK_VAR_DIR"),
    )
    assert result.returncode == 0, result.stderr
    assert (mode(var), mode(var / "db.sqlite3")) == (0o700, 0o600)
