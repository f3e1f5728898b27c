"""``python -m agent`` start-up: no flight controller within connectTimeoutS exits with status 1, a
port another process holds with status 2."""

from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path

from tests.support.keys import agent_key_yaml

ROOT = Path(__file__).resolve().parents[2]


def _agent_on(tmp_path: Path, config: str, keys: bool = True) -> subprocess.CompletedProcess[str]:
    """``python -m agent drone01`` with ``config`` as its file (and its keys), to its end."""
    cfg = tmp_path / "cfg.yml"
    cfg.write_text(config + (agent_key_yaml("drone01") if keys else ""))
    argv = [sys.executable, "-m", "agent", "drone01", "-c", str(cfg)]
    return subprocess.run(argv, check=False, cwd=ROOT, capture_output=True, text=True, timeout=60)


def test_it_exits_with_status_1_when_no_flight_controller_answers(tmp_path: Path) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))  # a port nobody sends to
        port = sock.getsockname()[1]
    result = _agent_on(tmp_path, f"port: udp://127.0.0.1:{port}\nconnectTimeoutS: 0.5\n")
    assert result.returncode == 1
    last = result.stderr.strip().splitlines()[-1]
    assert last == f"agent: drone01: no flight controller on udp://127.0.0.1:{port} within 0.5 s"


def test_it_refuses_a_udp_port_another_listener_holds_instead_of_sharing_its_vehicle(tmp_path: Path) -> None:
    # As pymavlink's udpin binds (SO_REUSEADDR): a second such listener would bind too, and hear
    # the vehicle that talks to the first.
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as other:
        other.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        other.bind(("127.0.0.1", 0))
        port = other.getsockname()[1]
        result = _agent_on(tmp_path, f"port: udp://127.0.0.1:{port}\nconnectTimeoutS: 30\n")
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"agent: cannot open port 'udp://127.0.0.1:{port}': "
        f"UDP 127.0.0.1:{port} is already in use by another process"
    ]


def test_without_its_keys_the_agent_does_not_start_and_says_which_are_missing(tmp_path: Path) -> None:
    result = _agent_on(tmp_path, "port: udp://127.0.0.1:9\n", keys=False)
    assert result.returncode == 2
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("agent: drone01: keyFile and groundKeyFile not set: the ground refuses"), last


def test_a_key_file_that_is_not_one_stops_the_agent_naming_the_file_and_line(tmp_path: Path) -> None:
    bad = tmp_path / "drone01.key"
    bad.write_text("drone01@1 hmac-sha256 tooshort\n")
    ground = agent_key_yaml("drone01").splitlines()[1]
    result = _agent_on(tmp_path, f"port: udp://127.0.0.1:9\nkeyFile: {bad.name}\n{ground}\n", keys=False)
    assert result.returncode == 2
    assert f"{bad}:1: an hmac-sha256 secret needs 32 bytes" in result.stderr, result.stderr
