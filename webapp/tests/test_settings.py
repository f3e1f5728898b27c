"""Settings are read at import: check them in a fresh interpreter with a controlled environment."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

_PRINT = (
    "import json; from django.conf import settings as s; db = s.DATABASES['default']; "
    "print(json.dumps({'engine': db['ENGINE'], 'name': str(db['NAME']), 'host': db.get('HOST'),"
    " 'layer': s.CHANNEL_LAYERS['default']['CONFIG']['hosts'], 'broker': s.CELERY_BROKER_URL,"
    " 'debug': s.DEBUG}))"
)
_CONTROLLED = {"DATABASE_URL", "REDIS_URL", "DEBUG", "SECRET_KEY"}


def _settings(env: dict[str, str], tmp_path: Path) -> subprocess.CompletedProcess[str]:
    base = {k: v for k, v in os.environ.items() if k not in _CONTROLLED}
    return subprocess.run(
        [sys.executable, "-c", _PRINT],
        env={**base, "DJANGO_SETTINGS_MODULE": "webapp.settings", "FLEETDECK_VAR_DIR": str(tmp_path), **env},
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def test_a_fresh_checkout_uses_sqlite_under_var(tmp_path: Path) -> None:
    result = _settings({}, tmp_path)
    assert result.returncode == 0, result.stderr
    values = json.loads(result.stdout)
    assert values["engine"] == "django.db.backends.sqlite3"
    assert values["name"] == str(tmp_path / "db.sqlite3")
    assert values["debug"] is True


def test_database_url_selects_postgresql(tmp_path: Path) -> None:
    result = _settings({"DATABASE_URL": "postgres://fd:pw@db.internal:5432/fleetdeck"}, tmp_path)
    assert result.returncode == 0, result.stderr
    values = json.loads(result.stdout)
    assert values["engine"] == "django.db.backends.postgresql"
    assert values["host"] == "db.internal"


def test_redis_url_feeds_the_channel_layer_and_the_celery_broker(tmp_path: Path) -> None:
    result = _settings({"REDIS_URL": "redis://127.0.0.1:7001/3"}, tmp_path)
    assert result.returncode == 0, result.stderr
    values = json.loads(result.stdout)
    assert values["layer"] == ["redis://127.0.0.1:7001/3"]
    assert values["broker"] == "redis://127.0.0.1:7001/3"


def test_production_without_a_secret_key_refuses_to_start(tmp_path: Path) -> None:
    result = _settings({"DEBUG": "false"}, tmp_path)
    assert result.returncode != 0
    assert "SECRET_KEY must be set when DEBUG is off" in result.stderr


def test_a_bad_debug_value_is_refused_by_name(tmp_path: Path) -> None:
    result = _settings({"DEBUG": "maybe"}, tmp_path)
    assert result.returncode != 0
    assert "DEBUG='maybe'" in result.stderr
