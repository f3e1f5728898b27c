"""Fleet files and CLI flags: good ones start the simulator, bad ones exit 2 naming the key."""

from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path

import pytest

from agent.sim.config import ConfigError, load_fleet

ROOT = Path(__file__).resolve().parents[3]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_cli(*args: str, timeout: float = 10) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "agent.sim", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def test_it_reads_the_simulator_part_of_a_fleet_file(tmp_path):
    fleet = tmp_path / "fleet.yml"
    fleet.write_text(
        """
- simulator:
    showGUI: false
    coords: {lat: 40.633490, lon: -8.660815, alt: 8.2}
    battery: {preset: jmavsim}
    faults: [{at_s: 30, type: battery_drop, fraction: 0.3}]
  fleetman: {id: drone01, takeoffAltitude: 5}
- simulator:
    autopilot: ardupilot
    coords: {lat: 40.633347, lon: -8.660358, alt: 8.4}
  fleetman: {id: drone02}
"""
    )
    v = load_fleet(fleet)
    assert [x.autopilot for x in v] == ["px4", "ardupilot"]
    assert v[0].battery.floor_fraction == 0.51 and v[0].faults[0].params == {"fraction": 0.3}
    assert (v[1].lat, v[1].alt) == (40.633347, 8.4)


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("- simulator: {coords: {lat: 123}}", "[0].simulator.coords.lat"),
        ("- simulator: {autopilot: inav}", "[0].simulator.autopilot"),
        ("- simulator: {battery: {floor_fraction: 2}}", "[0].simulator.battery.floor_fraction"),
        ("- simulator: {faults: [{type: gps_loss, at_s: 3}]}", "[0].simulator.faults[0].duration_s"),
        ("- simulator: {colour: red}", "[0].simulator.colour"),
        ("- simulator: {ready_after_s: -1}", "[0].simulator.ready_after_s"),
        ("- simulator: {ready_after_s: soon}", "[0].simulator.ready_after_s"),
        ("{not: a list}", "non-empty list"),
    ],
)
def test_a_bad_fleet_file_names_the_key(tmp_path, text, key):
    fleet = tmp_path / "bad.yml"
    fleet.write_text(text)
    with pytest.raises(ConfigError, match=key.replace("[", r"\[").replace("]", r"\]")):
        load_fleet(fleet)


def test_the_readiness_delay_defaults_to_the_firmwares_and_the_cli_sets_it_where_the_file_does_not(
    tmp_path,
):
    from agent.sim.__main__ import build_parser, config_from_args
    from agent.sim.personalities import PERSONALITIES

    assert (PERSONALITIES["px4"].READY_S, PERSONALITIES["ardupilot"].READY_S) == (35.0, 40.0)
    fleet = tmp_path / "fleet.yml"
    fleet.write_text("- simulator: {ready_after_s: 12.5}\n- simulator: {autopilot: ardupilot}\n")
    assert [v.ready_after_s for v in load_fleet(fleet)] == [12.5, None]
    cfg = config_from_args(build_parser().parse_args(["-c", str(fleet), "--ready-after", "2"]))
    assert [v.ready_after_s for v in cfg.vehicles] == [12.5, 2.0]
    cfg = config_from_args(build_parser().parse_args(["-n", "2"]))
    assert [v.ready_after_s for v in cfg.vehicles] == [None, None]


def test_the_cli_exits_2_with_one_line_on_bad_config(tmp_path):
    fleet = tmp_path / "bad.yml"
    fleet.write_text("- simulator: {battery: {full_drain_s: -1}}\n")
    res = run_cli("-c", str(fleet))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "full_drain_s" in lines[0] and "bad.yml" in lines[0]
    res = run_cli("--speedup", "0")
    assert res.returncode == 2 and "--speedup" in res.stderr
    res = run_cli("--ready-after", "601")
    assert res.returncode == 2 and "--ready-after" in res.stderr
    assert run_cli("-c", str(tmp_path / "missing.yml")).returncode == 2


def test_the_cli_prints_one_line_per_vehicle_and_stops_on_sigterm():
    proc = subprocess.Popen(
        [sys.executable, "-m", "agent.sim", "-n", "3", "--autopilot", "ardupilot", "--tcp-base", "0",
         "--udp-base", str(free_udp_port())],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert proc.stdout is not None
        lines = [proc.stdout.readline() for _ in range(4)]
    finally:
        proc.terminate()
        proc.wait(timeout=5)
    assert [ln.split()[1] for ln in lines[:3]] == ["0", "1", "2"]
    assert (
        "autopilot=ardupilot" in lines[0]
        and f"udp=127.0.0.1:{int(lines[0].split('udp=127.0.0.1:')[1].split()[0]) + 1}" in lines[1]
    )
    assert lines[3].startswith("control 127.0.0.1:")
    assert proc.returncode == 0
