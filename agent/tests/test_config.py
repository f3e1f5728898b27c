"""Agent configuration: the defaults of docs/agent.md, partial files, and every kind of bad file."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from agent.config import DEFAULTS, ConfigError, load_config

ROOT = Path(__file__).resolve().parents[2]


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "cfg.yml"
    path.write_text(text, encoding="utf-8")
    return path


def test_it_uses_the_documented_defaults_without_a_file() -> None:
    config = load_config(None)
    assert config.port == "udp://:14540"
    assert (config.telemetry_topic, config.command_topic, config.status_topic) == (
        "/telem",
        "/cmd",
        "/status",
    )
    assert config.telemetry_rate_ms == 1000
    assert config.acceptance_radius_m == 0.5
    assert (config.takeoff_altitude_m, config.return_altitude_m, config.max_speed_mps) == (15.0, 15.0, 5.0)
    assert config.heartbeat_topic == "/ground_heartbeat"
    assert (config.link_loss_timeout_s, config.link_loss_action) == (15.0, "return")
    assert config.connect_timeout_s == 10.0


def test_a_file_setting_every_original_key_loads(tmp_path: Path) -> None:
    path = _write(
        tmp_path,
        "port: serial:///dev/ttyACM0\ntelemetryTopic: /telem\ncommandTopic: /cmd\nstatusTopic: /status\n"
        "telemetryRateMs: 1000\nacceptanceRadius: 0.5\ntakeoffAltitude: 15.0\nreturnAltitude: 15.0\n"
        "maxSpeed: 5.0\n",
    )
    assert load_config(path).port == "serial:///dev/ttyACM0"


def test_a_partial_file_merges_with_the_defaults(tmp_path: Path) -> None:
    config = load_config(_write(tmp_path, "telemetryRateMs: 200\ntakeoffAltitude: 3\nlinkLossAction: land\n"))
    assert config.telemetry_rate_ms == 200
    assert config.takeoff_altitude_m == 3.0
    assert config.link_loss_action == "land"
    assert config.max_speed_mps == DEFAULTS["maxSpeed"]


def test_an_empty_file_is_all_defaults(tmp_path: Path) -> None:
    assert load_config(_write(tmp_path, "")) == load_config(None)


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("telemetryRate: 200\n", ["telemetryRate", "unknown key"]),
        ("telemetryRateMs: fast\n", ["telemetryRateMs", "not of type 'integer'"]),
        ("telemetryRateMs: 0\n", ["telemetryRateMs"]),
        ("telemetryRateMs: true\n", ["telemetryRateMs"]),
        ("takeoffAltitude: -5\n", ["takeoffAltitude"]),
        ("returnAltitude: -1\n", ["returnAltitude"]),
        ("acceptanceRadius: 0\n", ["acceptanceRadius"]),
        ("maxSpeed: 500\n", ["maxSpeed"]),
        ("maxSpeed: .nan\n", ["maxSpeed", "finite"]),
        ("linkLossAction: panic\n", ["linkLossAction"]),
        ("linkLossTimeoutS: -1\n", ["linkLossTimeoutS"]),
        ("connectTimeoutS: 0\n", ["connectTimeoutS"]),
        ("port: http://drone\n", ["port"]),
        ("commandTopic: 'not a topic'\n", ["commandTopic"]),
        ("- port\n", ["must be a mapping"]),
        ("port: [unclosed\n", ["invalid YAML", "line"]),
    ],
)
def test_a_bad_file_names_the_file_and_the_key(tmp_path: Path, text: str, words: list[str]) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    message = str(info.value)
    assert message.startswith(str(path))
    for word in words:
        assert word in message
    assert "\n" not in message


def test_an_unreadable_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read the file"):
        load_config(tmp_path / "missing.yml")


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["drone01", "-c", "BAD"], "maxSpeed"),
        (["drone01", "-c", "MISSING"], "cannot read the file"),
        (["drone 01"], "invalid DRONE_ID"),
    ],
)
def test_the_cli_prints_one_line_and_exits_with_status_2(
    tmp_path: Path, args: list[str], expected: str
) -> None:
    bad = _write(tmp_path, "maxSpeed: -1\n")
    args = [str(bad) if a == "BAD" else str(tmp_path / "nope.yml") if a == "MISSING" else a for a in args]
    result = subprocess.run(
        [sys.executable, "-m", "agent", *args],
        check=False,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1
    assert expected in lines[0]
