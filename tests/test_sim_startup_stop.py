"""A stop at any moment of the simulator's start-up ends it cleanly: exit status 0, one line, no
traceback, never a hang.

The simulators run the way the launcher runs them (its supervisor: own session, stop signals held
until the simulator handles them), all at once, each signalled at a different moment: before its
interpreter has started, during its imports (pymavlink's among them), and once it listens.
"""

from __future__ import annotations

import io
import re
import signal
import sys
import time

from agent.launch.supervisor import Child, Supervisor
from tests.isolation import free_port, free_port_base
from tests.support.stops import exit_statuses

#: (seconds after its start, or None for "after its ready line", signal)
MOMENTS = (
    (0.0, signal.SIGINT),
    (0.03, signal.SIGTERM),
    (0.1, signal.SIGINT),
    (0.25, signal.SIGINT),
    (0.5, signal.SIGTERM),
    (None, signal.SIGINT),
    (None, signal.SIGTERM),
)
READY = "control "
STOP_WAIT_S = 10.0


def _simulator(index: int, udp_base: int, tcp_base: int) -> Child:
    argv = [sys.executable, "-m", "agent.sim", "-n", "1", "--speedup", "5"]
    argv += ["--udp-base", str(udp_base + index), "--tcp-base", str(tcp_base + 10 * index)]
    argv += ["--control-port", str(free_port("tcp"))]
    return Child(f"sim{index}", argv, stage=1, hold_signals=True)


def test_a_stop_at_any_moment_of_start_up_ends_the_simulator_cleanly() -> None:
    out = io.StringIO()
    supervisor = Supervisor(out=out, grace_s=STOP_WAIT_S)
    count = len(MOMENTS)
    udp, tcp = free_port_base(count, 1, "udp"), free_port_base(count, 10, "tcp")
    sims = [_simulator(i, udp, tcp) for i in range(count)]
    try:
        started = time.monotonic()
        for sim in sims:
            supervisor.start(sim)
        pending = list(zip(sims, MOMENTS, strict=True))
        deadline = time.monotonic() + 120
        while pending:
            assert time.monotonic() < deadline, f"never reached: {[s.name for s, _ in pending]}"
            lines = out.getvalue().splitlines()
            for sim, (delay_s, sig) in list(pending):
                due = (
                    time.monotonic() >= started + delay_s
                    if delay_s is not None
                    else any(line.startswith(f"{sim.name} ") and READY in line for line in lines)
                )
                if due:
                    assert sim.process is not None
                    sim.process.send_signal(sig)
                    pending.remove((sim, (delay_s, sig)))
            time.sleep(0.005)
        ended = exit_statuses(sims, STOP_WAIT_S)
    finally:
        supervisor.stop_all()
    text = out.getvalue()
    assert ended == {sim.name: 0 for sim in sims}, text[-6000:]
    assert "Traceback" not in text, text[-6000:]
    for sim, (_, sig) in zip(sims, MOMENTS, strict=True):
        own = [line for line in text.splitlines() if line.startswith(f"{sim.name} ")]
        pattern = re.compile(rf"^{sim.name} +\| agent\.sim: stopped by {sig.name}( during start-up)?$")
        assert own and pattern.match(own[-1]), (sim.name, own[-3:])
