"""The fleet launcher end to end: the real simulator, agents and sensors, seen over ROS 2."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from functools import partial
from pathlib import Path
from typing import IO, Any

from agent.protocol import validate
from tests.isolation import free_port, free_port_base
from tests.ros_probe import RosProbe, wait_until
from tests.support.keys import agent_key_yaml

ROOT = Path(__file__).resolve().parents[1]
PID_ROW = re.compile(r"^launcher: (\S+)\s.*\s(simulator|agent|temperature sensor)\s+(\d+)$")
RESTARTED = re.compile(r"^launcher: drone01 restarted \(pid (\d+), restart 1\)$")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _collect(stream: IO[str], lines: list[str]) -> None:
    for line in stream:
        lines.append(line)


@contextmanager
def _listening() -> Iterator[int]:
    """A TCP port held by a listening socket, as another program would hold it."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen(1)
        yield sock.getsockname()[1]


def _run(argv: list[str], **kwargs: Any) -> subprocess.CompletedProcess[str]:
    return subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=60, check=False, **kwargs)


def _telemetry_since(probe: RosProbe, drone: str, since_ms: float) -> list[dict[str, object]]:
    return [m for m in probe.messages("/telem") if m.get("droneId") == drone and m["timestamp"] > since_ms]


def _sensor_readings(probe: RosProbe, drone: str) -> list[dict[str, object]]:
    return [m for m in probe.messages("/sensors") if m.get("droneId") == drone]


def test_it_launches_a_fleet_restarts_a_killed_agent_and_stops_every_child_on_ctrl_c(tmp_path: Path) -> None:
    udp, tcp = free_port_base(2, 1, "udp"), free_port_base(2, 10, "tcp")
    ports = ["--udp-base", str(udp), "--tcp-base", str(tcp)]
    argv = [sys.executable, "-m", "agent.launch", "-n", "2", "--speedup", "5", "--sensor", "--grace", "10"]
    argv += [*ports, "--control-port", str(free_port("tcp"))]
    lines: list[str] = []
    with RosProbe() as probe:
        probe.subscribe("/telem")
        probe.subscribe("/sensors")
        launcher = subprocess.Popen(
            argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        assert launcher.stdout is not None
        reader = threading.Thread(target=_collect, args=(launcher.stdout, lines), daemon=True)
        reader.start()
        try:
            for drone in ("drone01", "drone02"):
                telemetry = wait_until(
                    partial(_telemetry_since, probe, drone, 0), 60, f"telemetry of {drone}"
                )
                assert validate("telemetry", telemetry[-1]) == telemetry[-1]
                reading = wait_until(
                    partial(_sensor_readings, probe, drone),
                    60,
                    f"a temperature reading of {drone}",
                )
                assert reading[-1]["type"] == "temperature"
            rows = [m.groups() for m in map(PID_ROW.match, (line.rstrip() for line in lines)) if m]
            roles = sorted((name, role) for name, role, _ in rows)
            assert roles == [
                ("-", "simulator"),
                ("drone01", "agent"),
                ("drone01", "temperature sensor"),
                ("drone02", "agent"),
                ("drone02", "temperature sensor"),
            ]
            pid = {(name, role): int(pid) for name, role, pid in rows}
            assert all(_alive(p) for p in pid.values())

            # A second fleet on the same ports (as a second launcher, in another ROS domain, would
            # try) is refused before anything starts; so is an agent on a port this fleet's holds.
            second = _run([sys.executable, "-m", "agent.launch", "-n", "2", *ports])
            assert second.returncode == 2, second.stdout + second.stderr
            assert second.stderr.splitlines() == [
                f"launcher: --udp-base {udp}: UDP 127.0.0.1:{udp} is already in use; "
                "choose another --udp-base, or leave it out to pick free ports"
            ]
            (tmp_path / "agent.yml").write_text(f"port: udp://127.0.0.1:{udp}\n{agent_key_yaml('drone09')}")
            intruder = _run([sys.executable, "-m", "agent", "drone09", "-c", str(tmp_path / "agent.yml")])
            assert intruder.returncode == 2, intruder.stderr
            assert intruder.stderr.strip().endswith(
                f"UDP 127.0.0.1:{udp} is already in use by another process"
            )

            # One agent killed: it is restarted and flies again; everything else runs on untouched.
            os.kill(pid["drone01", "agent"], signal.SIGKILL)
            restarted = wait_until(
                lambda: next((m for m in map(RESTARTED.match, (x.rstrip() for x in lines)) if m), None),
                60,
                "drone01 restarted",
            )
            since_ms = time.time() * 1000
            new_pid = int(restarted[1])
            assert new_pid != pid["drone01", "agent"] and _alive(new_pid)
            wait_until(
                lambda: _telemetry_since(probe, "drone01", since_ms), 60, "telemetry of the new drone01"
            )
            assert _telemetry_since(probe, "drone02", since_ms)
            assert all(_alive(p) for key, p in pid.items() if key != ("drone01", "agent"))
            assert (
                f"launcher: drone01 (pid {pid['drone01', 'agent']}) killed by SIGKILL; restarting it in 1 s\n"
                in lines
            )

            launcher.send_signal(signal.SIGINT)
            assert launcher.wait(60) == 0, "".join(lines)[-3000:]
            reader.join(5)
            assert not [p for p in [*pid.values(), new_pid] if _alive(p)], (
                "children left running after Ctrl-C"
            )
            (summary,) = [line for line in lines if line.startswith("launcher: stopped (")]
            statuses = dict(
                item.rsplit(" ", 1) for item in summary.strip()[len("launcher: stopped (") : -1].split(", ")
            )
            assert statuses == dict.fromkeys(
                ["sim", "drone01", "drone01.temp", "drone02", "drone02.temp"], "0"
            ), "every child must stop by itself on SIGINT (-6 or -9: it was aborted; its stacks are above)"
        except AssertionError as exc:
            raise AssertionError(f"{exc}\n--- launcher output ---\n{''.join(lines)[-4000:]}") from None
        finally:
            if launcher.poll() is None:
                launcher.kill()
                launcher.wait()


def test_when_the_simulator_cannot_listen_no_agent_starts_and_the_launcher_says_why() -> None:
    udp, tcp = free_port_base(1, 1, "udp"), free_port_base(1, 10, "tcp")
    argv = [sys.executable, "-m", "agent.launch", "-n", "1", "--udp-base", str(udp), "--tcp-base", str(tcp)]
    with _listening() as control_port:
        result = _run([*argv, "--control-port", str(control_port)])
    output = result.stdout + result.stderr
    assert result.returncode == 1, output
    assert (
        "launcher: sim could not start: it exited with status 1: agent.sim: cannot listen on control port "
        f"127.0.0.1:{control_port}: Address already in use; stopping the fleet\n"
    ) in output
    assert "drone01" not in output  # no agent was started
    assert output.rstrip().endswith("launcher: stopped (sim 1)")
