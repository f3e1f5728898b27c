"""Real processes for integration tests and benchmarks: the simulator, agents and a ground probe.

Nothing here is a fake: the simulator and the agents run as the same CLIs a user starts, on free
loopback ports, and :class:`GroundProbe` is a real rclpy node on this run's ROS_DOMAIN_ID.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import yaml

from agent.protocol.schemas import COMMAND_MODES
from agent.sim.control import request as control_request
from tests.isolation import free_port, free_port_base
from tests.ros_probe import RosProbe, wait_until
from tests.support.keys import agent_key_config, drone_signer, ground_signer

ROOT = Path(__file__).resolve().parents[2]
#: Boot readiness delay of simulated vehicles in tests (sim seconds): the firmware takes 35-40 s,
#: which would only slow the suite; tests of the delay itself pass their own.
TEST_READY_AFTER_S = 3.0
Message = dict[str, Any]
COMMANDS, STATUS, TELEMETRY, SENSORS, HEARTBEAT = "/cmd", "/status", "/telem", "/sensors", "/ground_heartbeat"
_command_ids = itertools.count(1)


def distance_m(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    """Haversine distance, kept independent of the code under test on purpose."""
    r = 6_371_000.0
    p1, p2 = math.radians(lat1), math.radians(lat2)
    dp, dl = p2 - p1, math.radians(lon2 - lon1)
    a = math.sin(dp / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
    return 2 * r * math.asin(math.sqrt(a))


class ManagedProcess:
    """A child process whose output is kept for the failure message and which is always stopped."""

    def __init__(self, name: str, argv: list[str], env: dict[str, str] | None = None):
        self.name = name
        self.log_path = Path(os.environ.get("FLEETDECK_TEST_LOGS", "/tmp")) / f"{name}-{os.getpid()}.log"
        self._log = self.log_path.open("w")
        self.proc = subprocess.Popen(
            argv, cwd=ROOT, stdout=self._log, stderr=subprocess.STDOUT, env={**os.environ, **(env or {})}
        )

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def stop(self, sig: int = signal.SIGINT, timeout_s: float = 10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self._log.close()
        return self.proc.returncode


class Simulator(ManagedProcess):
    """``python -m agent.sim`` with every vehicle on its own free ports and a control socket."""

    def __init__(
        self,
        autopilots: list[str],
        speedup: float = 4.0,
        seed: int = 1,
        config: Path | None = None,
        ready_after_s: float = TEST_READY_AFTER_S,
    ):
        self.autopilots = autopilots
        if len(autopilots) == 1:
            self.ports = [(free_port("udp"), free_port("tcp"))]
        else:  # vehicle i on base+i (UDP) and base+10*i (TCP): blocks known to be free
            count = len(autopilots)
            udp_base, tcp_base = free_port_base(count, 1, "udp"), free_port_base(count, 10, "tcp")
            self.ports = [(udp_base + i, tcp_base + 10 * i) for i in range(count)]
        self.control_port = free_port("tcp")
        argv = [sys.executable, "-m", "agent.sim", "--speedup", str(speedup), "--seed", str(seed)]
        argv += ["--control-port", str(self.control_port), "--bind", "127.0.0.1"]
        argv += ["--ready-after", str(ready_after_s)]
        if config is not None:
            argv += ["-c", str(config)]
        else:
            argv += ["-n", str(len(autopilots)), "--autopilot", autopilots[0]]
        # Vehicle i listens on base+i (UDP) and base+10*i (TCP).
        udp, tcp = self.ports[0]
        argv += ["--udp-base", str(udp), "--tcp-base", str(tcp)]
        super().__init__(f"sim-{udp}", argv)
        wait_until(self._control_ready, 20, f"the simulator's control socket\n{self.output()}")

    def fc_url(self, index: int = 0) -> str:
        """The flight-controller URL an agent uses, by the autopilot's own SITL convention."""
        return self.url("udp" if self.autopilots[index] == "px4" else "tcp", index)

    def url(self, transport: str, index: int = 0) -> str:
        """Every vehicle is reachable over both transports."""
        udp, tcp = self.ports[index]
        return f"udp://127.0.0.1:{udp}" if transport == "udp" else f"tcp://127.0.0.1:{tcp}"

    def _control_ready(self) -> bool:
        if self.proc.poll() is not None:
            raise AssertionError(f"simulator exited with {self.proc.returncode}:\n{self.output()}")
        with contextlib.suppress(OSError):
            control_request(self.control_port, {"query": "time"}, timeout=0.5)
            return True
        return False

    def control(self, request: Message) -> Message:
        """One request on the control socket; raises when the simulator answers ok: false."""
        reply = control_request(self.control_port, request)
        if not reply.get("ok"):
            raise AssertionError(f"simulator refused {request}: {reply}")
        return reply

    def truth(self, vehicle: int = 0) -> Message:
        """The simulator's true state of a vehicle: the ground truth tests compare against."""
        return self.control({"vehicle": vehicle, "query": "state"})

    def fault(self, vehicle: int = 0, **fault: Any) -> Message:
        return self.control({"vehicle": vehicle, **fault})


class Agent(ManagedProcess):
    """``python -m agent DRONE_ID -c cfg.yml`` with the given configuration."""

    def __init__(self, drone_id: str, config: Message, tmp: Path):
        self.drone_id = drone_id
        self.config_path = tmp / f"{drone_id}.yml"
        self.config_path.write_text(yaml.safe_dump({**agent_key_config(drone_id), **config}))
        super().__init__(
            f"agent-{drone_id}", [sys.executable, "-m", "agent", drone_id, "-c", str(self.config_path)]
        )


class GroundProbe(RosProbe):
    """A ROS 2 node playing the ground: sends commands, records every status and telemetry message."""

    def __init__(self) -> None:
        super().__init__()
        for topic in (STATUS, TELEMETRY, SENSORS):
            self.subscribe(topic)
        for topic in (COMMANDS, HEARTBEAT):
            # The agent subscribes once its node is up: seconds of imports on a loaded machine.
            self.wait_for_subscribers(topic, timeout_s=60.0)

    @property
    def statuses(self) -> list[Message]:
        return self.messages(STATUS)

    # Sending: signed as the ground signs (agent/protocol/signing.py) ----------------------------
    def publish_raw(self, data: str, drone_id: str = "drone01") -> None:
        """``data`` as the body of a command the ground signed for ``drone_id``."""
        self.publish(COMMANDS, drone_signer(drone_id).seal("command", data))

    def send(self, drone_id: str, cmd: str, mode: str | None = None, **params: Any) -> str:
        """Publish a command with a fresh cmdId and return that id."""
        cmd_id = f"t{next(_command_ids)}"
        message = {"droneId": drone_id, "timestamp": int(time.time() * 1000), "cmdId": cmd_id,
                   "mode": mode or COMMAND_MODES[cmd], "cmd": cmd, **params}  # fmt: skip
        self.publish_raw(json.dumps(message), drone_id)
        return cmd_id

    def heartbeat(self) -> None:
        body = json.dumps({"source": "ground", "timestamp": int(time.time() * 1000)})
        self.publish(HEARTBEAT, ground_signer().seal("heartbeat", body))

    # Reading -------------------------------------------------------------------------------------
    def statuses_of(self, cmd_id: str) -> list[Message]:
        return [s for s in self.statuses if s.get("cmdId") == cmd_id]

    def states_of(self, cmd_id: str) -> list[str]:
        return [s["state"] for s in self.statuses_of(cmd_id)]

    def wait_state(self, cmd_id: str, state: str, timeout_s: float = 60) -> Message:
        """Wait for a status of ``cmd_id`` in ``state``; fails at once on an unexpected failure."""

        def found() -> Message | None:
            for s in self.statuses_of(cmd_id):
                if s["state"] == state:
                    return s
                if s["state"] == "failure" and state != "failure":
                    raise AssertionError(f"command {cmd_id} failed: {s}")
            return None

        return wait_until(found, timeout_s, f"{state} of command {cmd_id}; got {self.states_of(cmd_id)}")

    def answer(self, cmd_id: str, timeout_s: float = 10) -> Message:
        """The first success or failure status of ``cmd_id``."""
        return wait_until(
            lambda: next((s for s in self.statuses_of(cmd_id) if s["state"] in ("success", "failure")), None),
            timeout_s,
            f"an answer to command {cmd_id}",
        )

    def arm_when_ready(self, drone_id: str, timeout_s: float = 60) -> None:
        """Arm as an operator does after a (re)boot: retry while the autopilot is still initialising."""
        wait_until(
            lambda: self.answer(self.send(drone_id, "arm"))["state"] == "success",
            timeout_s,
            f"{drone_id} to accept an arm",
            interval_s=1,
        )

    def system_states(self, drone_id: str) -> list[str]:
        return [
            s["state"] for s in self.statuses if s.get("component") == "system" and s["droneId"] == drone_id
        ]

    def wait_system(self, drone_id: str, state: str, timeout_s: float = 30) -> None:
        wait_until(lambda: state in self.system_states(drone_id), timeout_s,
                   f"system status {state}; got {self.system_states(drone_id)}")  # fmt: skip

    def latest(self, drone_id: str) -> Message | None:
        return next((t for t in reversed(self.messages(TELEMETRY)) if t["droneId"] == drone_id), None)

    def wait_telemetry(
        self, drone_id: str, predicate: Callable[[Message], bool], timeout_s: float, what: str
    ) -> Message:
        def check() -> Message | None:
            t = self.latest(drone_id)
            return t if t is not None and predicate(t) else None

        return wait_until(
            check, timeout_s, f"telemetry of {drone_id} where {what}; last {self.latest(drone_id)}"
        )


@contextlib.contextmanager
def flying_stack(
    tmp: Path, autopilot: str = "px4", drone_id: str = "drone01", speedup: float = 4.0, **config: Any
) -> Iterator[tuple[Simulator, Agent, GroundProbe]]:
    """A simulator with one vehicle, its agent and a ground probe, torn down whatever happens."""
    sim = Simulator([autopilot], speedup=speedup)
    agent = probe = None
    try:
        agent = Agent(drone_id, {"port": sim.fc_url(), "telemetryRateMs": 200, "maxSpeed": 5,
                                 "takeoffAltitude": 3, **config}, tmp)  # fmt: skip
        probe = GroundProbe()
        probe.wait_telemetry(
            drone_id,
            lambda t: t["home"] is not None and t["gpsInfo"]["fixType"] in ("fix_3d", "fix_dgps"),
            60,
            "a 3D fix and a home position",
        )
        yield sim, agent, probe
    except BaseException:
        # pytest shows captured output of failing tests: the processes' logs explain most failures.
        for proc in (agent, sim):
            if proc is not None:
                print(f"----- {proc.name} -----\n{proc.output()[-6000:]}")
        raise
    finally:
        if probe is not None:
            probe.close()
        if agent is not None:
            agent.stop()
        sim.stop()
