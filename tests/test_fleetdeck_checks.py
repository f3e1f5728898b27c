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
    return subprocess.run(
        ["bash", "-c", "source ./fleetdeck && check_migrations"],
        cwd=ROOT,
        env=env,
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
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
