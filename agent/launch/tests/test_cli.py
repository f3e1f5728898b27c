from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def _launch(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "agent.launch", *args], capture_output=True, text=True, timeout=30, check=False
    )


def test_a_bad_fleet_file_exits_2_with_one_line_naming_the_key(tmp_path: Path) -> None:
    path = tmp_path / "fleet.yml"
    path.write_text("- fleetman:\n    id: drone01\n    takeoffAltitude: -5\n")
    result = _launch("-c", str(path))
    assert result.returncode == 2
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith(f"launcher: {path}: [0].fleetman: key takeoffAltitude")


def test_config_and_count_are_mutually_exclusive(tmp_path: Path) -> None:
    result = _launch("-c", str(tmp_path / "fleet.yml"), "-n", "2")
    assert result.returncode == 2
    assert "not allowed with argument" in result.stderr


def test_a_nonsense_speedup_is_refused() -> None:
    result = _launch("-n", "1", "--speedup", "-3")
    assert result.returncode == 2
    assert "--speedup: must be in (0, 1000]" in result.stderr


def test_a_nonsense_readiness_delay_is_refused() -> None:
    result = _launch("-n", "1", "--ready-after", "-1")
    assert result.returncode == 2
    assert "--ready-after: must be in [0, 600] s" in result.stderr
