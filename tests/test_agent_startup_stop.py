"""A stop at any moment of an agent's start-up ends it cleanly: exit status 0, one line, no traceback,
never a hang.

The agents run the way the launcher runs them (its supervisor: own session, stop signals held
until the agent handles them), each on a vehicle of a real simulator, and each gets its signal at a
different moment: before its interpreter has started, during its imports, while it waits for the
flight controller, while its ROS 2 node starts, and once it runs.
"""

from __future__ import annotations

import io
import re
import signal
import sys
import threading
import time
from pathlib import Path

from agent.launch.supervisor import Child, Supervisor
from tests.isolation import free_port, free_port_base
from tests.support.keys import agent_key_yaml
from tests.support.stops import exit_statuses

#: When each agent gets its signal: so long after the start, or after a line of its own that marks a
#: step of its start-up. All of them run at once, so moments measured from its own lines stay in
#: that step however loaded the machine is.
START, WAITING, CONNECTED, RUNNING = (
    None,
    "Waiting for a flight controller",
    "system connected",
    "Agent running",
)
MOMENTS = (
    (START, 0.0, signal.SIGINT),  # its interpreter is starting
    (START, 0.03, signal.SIGTERM),
    (START, 0.1, signal.SIGINT),  # importing
    (START, 0.3, signal.SIGINT),
    (WAITING, 0.0, signal.SIGINT),  # opening the link, waiting for the flight controller
    (WAITING, 0.05, signal.SIGTERM),
    (CONNECTED, 0.0, signal.SIGINT),  # its flight controller answers; importing rclpy, starting its node
    (CONNECTED, 0.2, signal.SIGINT),
    (CONNECTED, 0.4, signal.SIGINT),
    (RUNNING, 0.0, signal.SIGINT),  # running
    (RUNNING, 0.5, signal.SIGTERM),
)
STOP_WAIT_S = 10.0


def _stop_line(name: str, anchor: str | None, sig: signal.Signals) -> re.Pattern[str]:
    """The one line an agent ends with: stopped during start-up, or stopping its running node."""
    early = rf"agent(: {name})?: stopped by {sig.name} during start-up"
    running = rf".* INFO {name} - Agent stopping"
    either = (
        early if anchor is None else {RUNNING: running, CONNECTED: f"{early}|{running}"}.get(anchor, early)
    )
    return re.compile(rf"^{name} +\| ({either})$")


def _signal_each_at_its_moment(agents: list[Child], out: io.StringIO, started: float) -> None:
    anchored: dict[str, float] = {}
    pending = list(zip(agents, MOMENTS, strict=True))
    deadline = time.monotonic() + 120
    while pending:
        assert time.monotonic() < deadline, f"never reached: {[(a.name, m[0]) for a, m in pending]}"
        lines = out.getvalue().splitlines()
        for agent, (anchor, delay_s, sig) in list(pending):
            if anchor is None:
                anchored[agent.name] = started
            elif agent.name not in anchored and any(
                line.startswith(f"{agent.name} ") and anchor in line for line in lines
            ):
                anchored[agent.name] = time.monotonic()
            if agent.name in anchored and time.monotonic() >= anchored[agent.name] + delay_s:
                assert agent.process is not None
                agent.process.send_signal(sig)
                pending.remove((agent, (anchor, delay_s, sig)))
        time.sleep(0.005)


def test_a_stop_at_any_moment_of_start_up_ends_the_agent_cleanly(tmp_path: Path) -> None:
    count = len(MOMENTS)
    udp, tcp = free_port_base(count, 1, "udp"), free_port_base(count, 10, "tcp")
    out = io.StringIO()
    supervisor = Supervisor(out=out, grace_s=STOP_WAIT_S)
    sim_argv = [sys.executable, "-m", "agent.sim", "-n", str(count), "--speedup", "5"]
    sim_argv += ["--udp-base", str(udp), "--tcp-base", str(tcp), "--control-port", str(free_port("tcp"))]
    agents: list[Child] = []
    for i in range(count):
        config = tmp_path / f"drone{i:02d}.yml"
        config.write_text(f"port: udp://127.0.0.1:{udp + i}\n{agent_key_yaml(f'drone{i:02d}')}")
        argv = [sys.executable, "-m", "agent", f"drone{i:02d}", "-c", str(config)]
        agents.append(Child(f"drone{i:02d}", argv, stage=1, hold_signals=True))
    try:
        supervisor.start_ready(Child("sim", sim_argv, ready="control "), threading.Event(), 60)
        started = time.monotonic()
        for agent in agents:
            supervisor.start(agent)
        _signal_each_at_its_moment(agents, out, started)
        ended = exit_statuses(agents, STOP_WAIT_S)
    finally:
        supervisor.stop_all()  # aborts a hung agent, which prints its stacks into the output
    text = out.getvalue()
    assert ended == {agent.name: 0 for agent in agents}, text[-6000:]
    assert "Traceback" not in text, text[-6000:]
    lines = text.splitlines()
    for agent, (anchor, _, sig) in zip(agents, MOMENTS, strict=True):
        own = [line for line in lines if line.startswith(f"{agent.name} ")]
        assert own and _stop_line(agent.name, anchor, sig).match(own[-1]), (agent.name, anchor, own[-3:])
