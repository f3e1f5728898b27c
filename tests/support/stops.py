"""How supervised processes ended after a stop: the start-up stop tests' shared wait."""

from __future__ import annotations

import subprocess
import time
from collections.abc import Iterable

from agent.launch.supervisor import Child


def exit_statuses(children: Iterable[Child], within_s: float) -> dict[str, int | str]:
    """Each child's exit status, waiting at most ``within_s`` for all of them together;
    ``"still running"`` for one that has not ended by then (its supervisor aborts it next)."""
    deadline = time.monotonic() + within_s
    ended: dict[str, int | str] = {}
    for child in children:
        assert child.process is not None, f"{child.name} was never started"
        try:
            ended[child.name] = child.process.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            ended[child.name] = "still running"
    return ended
