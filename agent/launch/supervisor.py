"""Run a set of child processes as one unit: prefixed output, one dies -> all stop, clean Ctrl-C.

Each child runs in its own session so that the terminal's Ctrl-C reaches only the launcher, which
then stops the children in order (agents and sensors before the simulator they talk to): SIGINT,
a grace period, then SIGABRT for stragglers and SIGKILL if even that does not end them. Children run
with ``PYTHONFAULTHANDLER`` set, so a Python child that hangs prints every thread's stack when it is
aborted: the one record of where it hung. On Linux every child also gets SIGTERM if the launcher
itself dies abruptly, so no orphan keeps a port or a ROS 2 domain busy.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TextIO

#: How long an aborted child gets to print its stacks and die before it is killed.
ABORT_WAIT_S = 3.0


def _prepare_child() -> None:
    """Runs in the child before exec: default SIGINT/SIGTERM (a launcher started in the background
    inherits SIGINT *ignored*, and ignored signals survive exec), and death with the launcher."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            pr_set_pdeathsig = 1
            ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)


@dataclass
class Child:
    """One process to run. ``stage`` orders the shutdown: higher stages stop first."""

    name: str
    argv: list[str]
    stage: int = 0
    process: subprocess.Popen[bytes] | None = None
    reader: threading.Thread | None = field(default=None, repr=False)

    @property
    def pid(self) -> int | None:
        return self.process.pid if self.process else None

    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None


class Supervisor:
    """Starts children, forwards their output line by line as ``name | line``, stops them all."""

    def __init__(self, out: TextIO | None = None, grace_s: float = 10.0, env: dict[str, str] | None = None):
        self.out = out or sys.stdout
        self.grace_s = grace_s
        self.env = dict(os.environ if env is None else env)
        self.env.setdefault("PYTHONFAULTHANDLER", "1")
        self.children: list[Child] = []
        self._lock = threading.Lock()
        self._width = 10

    def say(self, line: str) -> None:
        """Print one line of the launcher's own output, never interleaved with a child's line."""
        with self._lock:
            self.out.write(line + "\n")
            self.out.flush()

    def start(self, child: Child) -> Child:
        self._width = max(self._width, len(child.name))
        child.process = subprocess.Popen(
            child.argv,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            env=self.env,
            start_new_session=True,
            preexec_fn=_prepare_child,  # noqa: PLW1509 -- signal dispositions and one prctl, no locks
        )
        child.reader = threading.Thread(target=self._forward, args=(child,), daemon=True)
        child.reader.start()
        self.children.append(child)
        return child

    def _forward(self, child: Child) -> None:
        assert child.process is not None and child.process.stdout is not None
        for raw in iter(child.process.stdout.readline, b""):
            self.say(f"{child.name:<{self._width}} | {raw.decode(errors='replace').rstrip()}")
        child.process.stdout.close()

    def first_exited(self) -> Child | None:
        """A child that has stopped on its own, if any."""
        return next(
            (c for c in self.children if c.process is not None and c.process.poll() is not None), None
        )

    def wait(self, stop: threading.Event, poll_s: float = 0.2) -> Child | None:
        """Block until ``stop`` is set (returns None) or a child exits (returns it)."""
        while not stop.wait(poll_s):
            exited = self.first_exited()
            if exited is not None:
                return exited
        return None

    def stop_all(self) -> dict[str, int]:
        """Stop every child, highest stage first; returns each child's exit status."""
        for stage in sorted({c.stage for c in self.children}, reverse=True):
            group = [c for c in self.children if c.stage == stage]
            self._stop_group(group)
        for child in self.children:
            if child.reader is not None:
                child.reader.join(2.0)
        return {c.name: c.process.returncode for c in self.children if c.process is not None}

    def _stop_group(self, group: Sequence[Child]) -> None:
        for child in group:
            if child.running():
                assert child.process is not None
                with contextlib.suppress(ProcessLookupError):
                    child.process.send_signal(signal.SIGINT)
        deadline = time.monotonic() + self.grace_s
        for child in group:
            assert child.process is not None
            try:
                child.process.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                self.say(
                    f"launcher: {child.name} (pid {child.pid}) still running "
                    f"{self.grace_s:g} s after SIGINT: aborting it (a Python child prints its stacks)"
                )
                self._abort(child)

    @staticmethod
    def _abort(child: Child) -> None:
        assert child.process is not None
        child.process.send_signal(signal.SIGABRT)
        try:
            child.process.wait(ABORT_WAIT_S)
        except subprocess.TimeoutExpired:
            child.process.kill()
            child.process.wait()
