"""Run the real simulator (``python -m agent.sim``) on free loopback ports for integration tests."""

from __future__ import annotations

import json
import os
import select
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agent.mavlink.vehicle import VehicleState

REPO = Path(__file__).resolve().parents[3]
SPEEDUP = 10.0


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Simulator:
    autopilot: str
    udp_port: int
    tcp_port: int
    control_port: int
    process: subprocess.Popen
    banner: list[str] = field(default_factory=list)

    def url(self, transport: str) -> str:
        if transport == "udp":
            return f"udp://127.0.0.1:{self.udp_port}"
        return f"tcp://127.0.0.1:{self.tcp_port}"

    def control(self, request: dict[str, Any]) -> dict[str, Any]:
        with socket.create_connection(("127.0.0.1", self.control_port), timeout=5.0) as s:
            s.sendall((json.dumps(request) + "\n").encode())
            reply = b""
            while not reply.endswith(b"\n"):
                chunk = s.recv(4096)
                if not chunk:
                    break
                reply += chunk
        return json.loads(reply)

    def fault(self, fault: str, **params: Any) -> None:
        reply = self.control({"vehicle": 0, "fault": fault, **params})
        assert reply.get("ok") is True, reply

    def true_state(self) -> dict[str, Any]:
        return self.control({"vehicle": 0, "query": "state"})

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


def start_simulator(autopilot: str, *, speedup: float = SPEEDUP, seed: int = 1) -> Simulator:
    udp, tcp, control = free_port(socket.SOCK_DGRAM), free_port(), free_port()
    command = [
        sys.executable, "-m", "agent.sim", "-n", "1", "--autopilot", autopilot,
        "--speedup", str(speedup), "--seed", str(seed), "--udp-base", str(udp),
        "--tcp-base", str(tcp), "--control-port", str(control), "--bind", "127.0.0.1",
    ]  # fmt: skip
    process = subprocess.Popen(
        command,
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    sim = Simulator(autopilot, udp, tcp, control, process)
    deadline = time.monotonic() + 15.0
    while time.monotonic() < deadline and not sim.banner:
        if process.poll() is not None:
            raise RuntimeError(f"simulator exited {process.returncode}: {process.stderr.read()}")
        ready, _, _ = select.select([process.stdout], [], [], 0.2)
        if ready:
            sim.banner.append(process.stdout.readline())
    if not sim.banner:
        sim.stop()
        raise RuntimeError("simulator printed no vehicle line within 15 s")
    # The control socket may open a moment after the banner.
    while time.monotonic() < deadline:
        try:
            sim.true_state()
            break
        except OSError:
            time.sleep(0.1)
    return sim


def wait_for(
    get_state: Callable[[], VehicleState],
    predicate: Callable[[VehicleState], bool],
    timeout_s: float,
    what: str,
) -> VehicleState:
    deadline = time.monotonic() + timeout_s
    state = get_state()
    while time.monotonic() < deadline:
        state = get_state()
        if predicate(state):
            return state
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}; last state {state}")
