"""The fleet launcher end to end: the real simulator, agents and sensors, seen over ROS 2."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import IO

from agent.protocol import validate
from tests.isolation import free_port, free_port_base
from tests.ros_probe import RosProbe, wait_until

ROOT = Path(__file__).resolve().parents[1]
PID_ROW = re.compile(r"^launcher: (\S+)\s.*\s(simulator|agent|temperature sensor)\s+(\d+)$")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _collect(stream: IO[str], lines: list[str]) -> None:
    for line in stream:
        lines.append(line)


def test_it_launches_a_fleet_that_flies_on_ros2_and_stops_every_child_on_ctrl_c() -> None:
    argv = [sys.executable, "-m", "agent.launch", "-n", "2", "--speedup", "5", "--sensor", "--grace", "10"]
    argv += ["--udp-base", str(free_port_base(2, 1, "udp")), "--tcp-base", str(free_port_base(2, 10, "tcp"))]
    argv += ["--control-port", str(free_port("tcp"))]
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
                    lambda d=drone: [m for m in probe.messages("/telem") if m.get("droneId") == d],
                    60,
                    f"telemetry of {drone}",
                )
                assert validate("telemetry", telemetry[-1]) == telemetry[-1]
                reading = wait_until(
                    lambda d=drone: [m for m in probe.messages("/sensors") if m.get("droneId") == d],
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
            pids = [int(pid) for _, _, pid in rows]
            assert all(_alive(pid) for pid in pids)

            launcher.send_signal(signal.SIGINT)
            assert launcher.wait(60) == 0, "".join(lines)[-3000:]
            reader.join(5)
            assert not [pid for pid in pids if _alive(pid)], "children left running after Ctrl-C"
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
