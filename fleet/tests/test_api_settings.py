"""The API's settings from the environment: a bad throttle rate stops the process by name."""

from __future__ import annotations

import subprocess
from pathlib import Path

from tests.support.settings import run_with_settings

_PRINT = (
    "from django.conf import settings as s; "
    "print(s.REST_FRAMEWORK['DEFAULT_THROTTLE_RATES']['drone-commands'], s.FLEETDECK_CMD_WAIT_MAX_S)"
)


def _settings(tmp_path: Path, **env: str) -> subprocess.CompletedProcess[str]:
    return run_with_settings(_PRINT, tmp_path, env, inherit=lambda name: not name.startswith("FLEETDECK_CMD"))


def test_api_command_throttle_defaults_to_30_per_second(tmp_path: Path) -> None:
    result = _settings(tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["30/second", "60.0"]


def test_api_command_throttle_is_read_from_the_environment(tmp_path: Path) -> None:
    result = _settings(tmp_path, FLEETDECK_CMD_THROTTLE="100/minute", FLEETDECK_CMD_WAIT_MAX_S="5")
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["100/minute", "5.0"]


def test_api_a_bad_command_throttle_is_refused_by_name(tmp_path: Path) -> None:
    result = _settings(tmp_path, FLEETDECK_CMD_THROTTLE="lots")
    assert result.returncode != 0
    assert "FLEETDECK_CMD_THROTTLE='lots' is not a rate" in result.stderr
