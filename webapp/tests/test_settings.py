"""Settings are read at import: check them in a fresh interpreter with a controlled environment."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from tests.support.settings import run_with_settings

_PRINT = (
    "import json; from django.conf import settings as s; db = s.DATABASES['default']; "
    "print(json.dumps({'engine': db['ENGINE'], 'name': str(db['NAME']), 'host': db.get('HOST'),"
    " 'layer': s.CHANNEL_LAYERS['default']['CONFIG']['hosts'], 'broker': s.CELERY_BROKER_URL,"
    " 'debug': s.DEBUG}))"
)
_CONTROLLED = {"DATABASE_URL", "REDIS_URL", "DEBUG", "SECRET_KEY", "DATABASE_POOL", "DATABASE_CONN_MAX_AGE",
               "FLEETDECK_WS_AUTH_RECHECK_S", "FLEETDECK_LOGIN_FAILURE_LIMIT", "FLEETDECK_LOGIN_LOCKOUT_S",
               "FLEETDECK_TRUSTED_PROXIES"}  # fmt: skip


def _settings(env: dict[str, str], tmp_path: Path, code: str = _PRINT) -> subprocess.CompletedProcess[str]:
    return run_with_settings(code, tmp_path, env, inherit=lambda name: name not in _CONTROLLED, timeout_s=120)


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


@pytest.mark.parametrize("value", ["0", "soon", "7200"])
def test_a_bad_websocket_recheck_period_is_refused_by_name(tmp_path: Path, value: str) -> None:
    result = _settings({"FLEETDECK_WS_AUTH_RECHECK_S": value}, tmp_path)
    assert result.returncode != 0
    assert f"FLEETDECK_WS_AUTH_RECHECK_S={value!r}" in result.stderr


_PRINT_LOCKOUT = (
    "import json; from django.conf import settings as s; print(json.dumps({'limit': s.AXES_FAILURE_LIMIT,"
    " 'lockout_s': s.AXES_COOLOFF_TIME.total_seconds(), 'proxies': s.REST_FRAMEWORK['NUM_PROXIES']}))"
)


def test_the_login_lockout_and_the_proxies_come_from_the_environment(tmp_path: Path) -> None:
    defaults = _settings({}, tmp_path, _PRINT_LOCKOUT)
    assert defaults.returncode == 0, defaults.stderr
    assert json.loads(defaults.stdout) == {"limit": 10, "lockout_s": 900, "proxies": 0}
    env = {
        "FLEETDECK_LOGIN_FAILURE_LIMIT": "5",
        "FLEETDECK_LOGIN_LOCKOUT_S": "3600",
        "FLEETDECK_TRUSTED_PROXIES": "1",
    }
    chosen = _settings(env, tmp_path, _PRINT_LOCKOUT)
    assert chosen.returncode == 0, chosen.stderr
    assert json.loads(chosen.stdout) == {"limit": 5, "lockout_s": 3600, "proxies": 1}


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("FLEETDECK_LOGIN_LOCKOUT_S", "0"),
        ("FLEETDECK_LOGIN_LOCKOUT_S", "15m"),
        ("FLEETDECK_LOGIN_LOCKOUT_S", "9999999"),
        ("FLEETDECK_LOGIN_FAILURE_LIMIT", "0"),
        ("FLEETDECK_LOGIN_FAILURE_LIMIT", "ten"),
        ("FLEETDECK_TRUSTED_PROXIES", "-1"),
    ],
)
def test_a_bad_lockout_or_proxy_setting_is_refused_by_name(tmp_path: Path, name: str, value: str) -> None:
    result = _settings({name: value}, tmp_path)
    assert result.returncode != 0
    assert f"{name}={value!r}" in result.stderr


def test_a_bad_debug_value_is_refused_by_name(tmp_path: Path) -> None:
    result = _settings({"DEBUG": "maybe"}, tmp_path)
    assert result.returncode != 0
    assert "DEBUG='maybe'" in result.stderr


def test_database_pool_needs_postgresql_and_no_persistent_connections(tmp_path: Path) -> None:
    refused = _settings({"DATABASE_POOL": "1"}, tmp_path)
    assert refused.returncode != 0
    assert "DATABASE_POOL needs a PostgreSQL DATABASE_URL" in refused.stderr
    both = _settings(
        {"DATABASE_POOL": "1", "DATABASE_CONN_MAX_AGE": "60", "DATABASE_URL": "postgres://fd@db.internal/fd"},
        tmp_path,
    )
    assert both.returncode != 0
    assert "DATABASE_POOL and DATABASE_CONN_MAX_AGE exclude each other" in both.stderr


_POOLED_QUERIES = (
    "import threading, django; django.setup(); from django.db import connection, close_old_connections\n"
    "seen = []\n"
    "def query():\n"
    "    with connection.cursor() as cursor:\n"
    "        cursor.execute('SELECT pg_backend_pid()'); seen.append(cursor.fetchone()[0])\n"
    "    connection.close()  # what Django does at the end of each request: back to the pool\n"
    "for _ in range(3):\n"
    "    threads = [threading.Thread(target=query) for _ in range(4)]\n"
    "    [t.start() for t in threads]; [t.join() for t in threads]\n"
    "print(connection.pool is not None, len(seen), len(set(seen)))\n"
)


def test_a_pooled_postgresql_connection_is_shared_by_request_threads(tmp_path: Path) -> None:
    """Twelve 'requests' in threads of their own reuse at most the pool's connections."""
    url = os.environ.get("FLEETDECK_TEST_POSTGRES_URL", "postgres://postgres@127.0.0.1:5432/test")
    env = {"DATABASE_URL": url, "DATABASE_POOL": "1", "DATABASE_POOL_MAX_SIZE": "4"}
    result = _settings(env, tmp_path, _POOLED_QUERIES)
    if result.returncode != 0 and "Connection refused" in result.stderr:
        pytest.skip(f"no PostgreSQL at {url} (set FLEETDECK_TEST_POSTGRES_URL)")
    assert result.returncode == 0, result.stderr
    pooled, queries, backends = result.stdout.split()
    assert pooled == "True"
    assert int(queries) == 12
    assert int(backends) <= 4  # connections reused across threads, never more than the pool
