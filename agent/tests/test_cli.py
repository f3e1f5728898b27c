"""``python -m agent`` start-up: no flight controller within connectTimeoutS exits with status 1, a
port another process holds with status 2."""

from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _agent_on(tmp_path: Path, config: str) -> subprocess.CompletedProcess[str]:
    """``python -m agent drone01`` with ``config`` as its file, to its end."""
    cfg = tmp_path / "cfg.yml"
    cfg.write_text(config)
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
