"""The checks ``./fleetdeck test`` runs before pytest, called as the script defines them."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: A Django app whose model has no migration yet: what a forgotten ``makemigrations`` leaves.
_DRIFT_APP = {
    "drift_app/__init__.py": "",
    "drift_app/migrations/__init__.py": "",
    "drift_app/models.py": (
        "from django.db import models\n\n\n"
        "class Waypoint(models.Model):\n"
        "    name = models.CharField(max_length=20)\n"
    ),
    "drift_settings.py": (
        'from webapp.settings import *  # noqa\n\nINSTALLED_APPS = [*INSTALLED_APPS, "drift_app"]\n'
    ),
}


def _check_migrations(tmp_path: Path, settings_module: str) -> subprocess.CompletedProcess[str]:
    env = {
        **os.environ,
        "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
        "PYTHONPATH": f"{tmp_path}{os.pathsep}{ROOT}",
        "DJANGO_SETTINGS_MODULE": settings_module,
        "DATABASE_URL": f"sqlite:///{tmp_path / 'db.sqlite3'}",
    }
    return _call("check_migrations", env, timeout_s=120)


def _call(function: str, env: dict[str, str], timeout_s: float) -> subprocess.CompletedProcess[str]:
    """Run one of the script's functions, as ``./fleetdeck test`` calls it."""
    return subprocess.run(
        ["bash", "-c", f"source ./fleetdeck && {function}"],
        cwd=ROOT,
        env=env,
        check=False,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


def test_the_models_of_the_project_have_their_migrations(tmp_path: Path) -> None:
    done = _check_migrations(tmp_path, "webapp.settings")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "No changes detected" in done.stdout


def test_a_model_without_its_migration_fails_naming_the_model_and_the_fix(tmp_path: Path) -> None:
    for name, text in _DRIFT_APP.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    done = _check_migrations(tmp_path, "drift_settings")
    assert done.returncode == 1, done.stdout + done.stderr
    assert "Create model Waypoint" in done.stdout
    assert "a model change has no migration" in done.stderr
    assert "manage.py makemigrations" in done.stderr
    assert not (tmp_path / "drift_app" / "migrations" / "0001_initial.py").exists(), (
        "--dry-run writes nothing"
    )


#: Whole modules to a process, in the collection's order (tests/module_order.py sorts it).
LOADSCOPE = ["--dist", "loadscope", "--no-loadscope-reorder"]


def _xdist_options(workers: str | None) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k != "FLEETDECK_TEST_WORKERS"}
    if workers is not None:
        env["FLEETDECK_TEST_WORKERS"] = workers
    return _call("xdist_options", env, timeout_s=30)


def test_the_tests_run_in_one_process_more_than_the_cores_at_most_four_unless_told() -> None:
    processes = min(len(os.sched_getaffinity(0)) + 1, 4)
    default = _xdist_options(None)
    assert default.returncode == 0, default.stderr
    assert default.stdout.split() == ["-n", str(processes), *LOADSCOPE]
    assert _xdist_options("3").stdout.split() == ["-n", "3", *LOADSCOPE]
    serial = _xdist_options("1")
    assert (serial.returncode, serial.stdout) == (0, "")


def test_a_number_of_workers_that_is_not_one_is_refused_naming_it() -> None:
    done = _xdist_options("two")
    assert done.returncode == 2
    assert "FLEETDECK_TEST_WORKERS=two is not a number of processes" in done.stderr
