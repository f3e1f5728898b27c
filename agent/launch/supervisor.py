"""Keep a set of child processes running: prefixed output, restart with back-off, clean stop.

Used by the fleet launcher (simulator, agents, sensors) and by ``./fleetdeck run`` (web server,
bridge, worker and the fleet), so both behave alike:

- **Start.** Each child runs in its own session, so that the terminal's Ctrl-C reaches only the
  supervisor, which then stops the children in order. A child with a ``ready`` line is waited for
  (:meth:`Supervisor.start_ready`): what starts after it can count on it, and a child that dies
  first is a :class:`StartFailed` naming it and its last line. A child that handles its stop
  signals itself (``hold_signals``) starts with SIGINT and SIGTERM blocked and unblocks them once
  its handlers exist (``agent.ros_spin.StopRequest``), so a stop during its start-up is handled,
  never half-done or lost.
- **Keep running** (:meth:`Supervisor.watch`). A child that exits on its own is started again after
  a back-off, and each exit and restart is logged: the other children go on. The back-off doubles
  from ``Backoff.first_s`` for every exit in a row, up to ``Backoff.cap_s``, and goes back to the
  start once a child has stayed up ``Backoff.healthy_s``. A crash loop is therefore retried for as
  long as the supervisor runs, at most every ``cap_s``, one log line per attempt: a ground station
  keeps trying to bring a process back rather than stop the others. The exception is exit status
  :data:`EXIT_CONFIG` (a bad configuration, option or port: starting it again fails the same way)
  and a child with ``restart=False``: their exit ends :meth:`~Supervisor.watch`, and the caller
  stops everything with that child's error.
- **Stop** (:meth:`Supervisor.stop_all`), highest stage first: SIGINT, ``grace_s``, then SIGABRT
  for stragglers and SIGKILL if even that does not end them. Children run with
  ``PYTHONFAULTHANDLER`` set, so a Python child that hangs prints every thread's stack when it is
  aborted: the one record of where it hung. On Linux every child also gets SIGTERM if the
  supervisor itself dies abruptly, so no orphan keeps a port or a ROS 2 domain busy. The kernel
  sends it when the *thread* that started the child ends, so :meth:`~Supervisor.start` and
  :meth:`~Supervisor.watch` (which restarts children) run in the supervisor's main thread.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol, TextIO

from agent.ros_spin import STOP_SIGNALS

#: How long an aborted child gets to print its stacks and die before it is killed.
ABORT_WAIT_S = 3.0
#: The exit status of Fleetdeck's commands (and argparse's) for a bad configuration, option or port.
EXIT_CONFIG = 2
#: How often :meth:`Supervisor.watch` looks at its children.
POLL_S = 0.2


class Stop(Protocol):
    """What tells the supervisor to stop: a ``threading.Event`` or ``agent.ros_spin.StopRequest``."""

    def is_set(self) -> bool: ...

    def wait(self, timeout: float) -> bool: ...


class StartFailed(RuntimeError):
    """A child did not come up: it exited, or did not say it was ready in time."""

    def __init__(self, child: Child, reason: str):
        super().__init__(f"{child.name} could not start: {reason}")
        self.child = child


@dataclass(frozen=True)
class Backoff:
    """When a child that exited on its own is started again (see the module docstring)."""

    first_s: float = 1.0
    cap_s: float = 30.0
    healthy_s: float = 30.0

    def delay(self, exits_in_a_row: int) -> float:
        return min(self.cap_s, self.first_s * 2 ** max(0, exits_in_a_row - 1))


def describe_status(returncode: int | None) -> str:
    """``exited with status 1``, ``killed by SIGKILL``: how a child ended, for a log line."""
    if returncode is None:
        return "is still running"
    if returncode < 0:
        with contextlib.suppress(ValueError):
            return f"killed by {signal.Signals(-returncode).name}"
    return f"exited with status {returncode}"


def _prepare_child(hold_signals: bool) -> None:
    """Runs in the child before exec: default SIGINT/SIGTERM (a supervisor started in the background
    inherits SIGINT *ignored*, and ignored signals survive exec), blocked when the child unblocks
    them itself (the mask survives exec too), and death with the supervisor."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_BLOCK if hold_signals else signal.SIG_UNBLOCK, STOP_SIGNALS)
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            pr_set_pdeathsig = 1
            ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)


@dataclass
class Child:
    """One process to run. ``stage`` orders the shutdown: higher stages stop first.

    ``ready``: the start of the output line that says the child is up (see
    :meth:`Supervisor.start_ready`). ``hold_signals``: start it with SIGINT and SIGTERM blocked; only
    for programs that unblock them once they handle them. ``restart``: start it again when it
    exits on its own.
    """

    name: str
    argv: list[str]
    stage: int = 0
    ready: str | None = None
    hold_signals: bool = False
    restart: bool = True
    process: subprocess.Popen[bytes] | None = None
    reader: threading.Thread | None = field(default=None, repr=False)
    ready_seen: threading.Event = field(default_factory=threading.Event, repr=False)
    last_line: str = ""
    started_at: float = 0.0
    #: Exits on its own since it last stayed up ``Backoff.healthy_s``.
    exits_in_a_row: int = 0
    #: When it is to be started again (monotonic clock); None while it runs.
    restart_at: float | None = None
    restarts: int = 0

    @property
    def pid(self) -> int | None:
        return self.process.pid if self.process else None

    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None


class Supervisor:
    """Starts children, forwards their output line by line as ``name | line``, keeps them running,
    stops them all. Its own lines start with ``name:`` (``launcher:``, ``fleetdeck:``)."""

    def __init__(
        self,
        out: TextIO | None = None,
        grace_s: float = 10.0,
        env: dict[str, str] | None = None,
        name: str = "launcher",
        backoff: Backoff | None = None,
    ):
        self.out = out or sys.stdout
        self.grace_s = grace_s
        self.name = name
        self.backoff = backoff or Backoff()
        self.env = dict(os.environ if env is None else env)
        self.env.setdefault("PYTHONFAULTHANDLER", "1")
        self.env.setdefault("PYTHONUNBUFFERED", "1")  # output is forwarded as it comes, line by line
        self.children: list[Child] = []
        self._lock = threading.Lock()
        self._width = 10

    def say(self, text: str) -> None:
        """Print one line of the supervisor's own, never interleaved with a child's line."""
        self._write(f"{self.name}: {text}")

    def _write(self, line: str) -> None:
        with self._lock:
            self.out.write(line + "\n")
            self.out.flush()

    # --- start -------------------------------------------------------------------------------------
    def start(self, child: Child) -> Child:
        """Start ``child`` (again, if it ran before) and forward its output."""
        if child not in self.children:
            self.children.append(child)
        self._width = max(self._width, len(child.name))
        child.ready_seen.clear()
        child.restart_at = None
        child.started_at = time.monotonic()
        child.process = subprocess.Popen(
            child.argv,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            env=self.env,
            start_new_session=True,
            # Signal dispositions, the mask and one prctl: nothing that takes a lock.
            preexec_fn=functools.partial(_prepare_child, child.hold_signals),  # noqa: PLW1509
        )
        child.reader = threading.Thread(
            target=self._forward, args=(child, child.process), name=f"output of {child.name}", daemon=True
        )
        child.reader.start()
        return child

    def start_ready(self, child: Child, stop: Stop, timeout_s: float = 60.0) -> Child:
        """Start ``child`` and wait until it prints its ``ready`` line (or ``stop`` is set); raises
        :class:`StartFailed` when it exits first or stays silent ``timeout_s``."""
        assert child.ready is not None, f"{child.name} has no ready line to wait for"
        self.start(child)
        assert child.process is not None
        deadline = time.monotonic() + timeout_s
        while not child.ready_seen.wait(POLL_S / 4):
            if stop.is_set():
                break
            if child.process.poll() is not None:
                if child.reader is not None:
                    child.reader.join(2.0)  # its last words name the reason
                said = f": {child.last_line}" if child.last_line else ""
                raise StartFailed(child, f"it {describe_status(child.process.returncode)}{said}")
            if time.monotonic() > deadline:
                raise StartFailed(child, f"it did not say it was ready within {timeout_s:g} s")
        return child

    def _forward(self, child: Child, process: subprocess.Popen[bytes]) -> None:
        assert process.stdout is not None
        for raw in iter(process.stdout.readline, b""):
            line = raw.decode(errors="replace").rstrip()
            child.last_line = line or child.last_line
            if child.ready is not None and line.startswith(child.ready):
                child.ready_seen.set()
            self._write(f"{child.name:<{self._width}} | {line}")
        process.stdout.close()

    # --- keep running ------------------------------------------------------------------------------
    def watch(self, stop: Stop, poll_s: float = POLL_S) -> Child | None:
        """Keep the children running until ``stop`` is set (returns None), restarting those that
        exit on their own; returns the first child whose exit cannot be mended by a restart."""
        while not stop.wait(poll_s):
            now = time.monotonic()
            for child in self.children:
                if child.restart_at is not None:
                    if now >= child.restart_at:
                        self.start(child)
                        child.restarts += 1
                        self.say(f"{child.name} restarted (pid {child.pid}, restart {child.restarts})")
                    continue
                if child.process is None or child.process.poll() is None:
                    continue
                if not self._schedule_restart(child, now):
                    return child
        return None

    def _schedule_restart(self, child: Child, now: float) -> bool:
        assert child.process is not None
        status = child.process.returncode
        ended = f"{child.name} (pid {child.pid}) {describe_status(status)}"
        if status == EXIT_CONFIG or not child.restart:
            why = "a configuration error" if status == EXIT_CONFIG else "not restarted"
            self.say(f"{ended}: {why}, {child.last_line or 'no output'}")
            return False
        if now - child.started_at >= self.backoff.healthy_s:
            child.exits_in_a_row = 0
        child.exits_in_a_row += 1
        delay = self.backoff.delay(child.exits_in_a_row)
        child.restart_at = now + delay
        in_a_row = f", exit {child.exits_in_a_row} in a row" if child.exits_in_a_row > 1 else ""
        self.say(f"{ended}; restarting it in {delay:g} s{in_a_row}")
        return True

    # --- all of it ---------------------------------------------------------------------------------
    def run(self, start: Callable[[], None], stop: Stop, what: str) -> int:
        """``start()`` the children, keep them running until ``stop`` is set, then stop them all,
        saying why. Returns 0 after a requested stop, 1 when they could not start
        (:class:`StartFailed`) or one failed for good."""
        failed: str | None = None
        try:
            start()
        except StartFailed as exc:
            failed = str(exc)
        if failed is None and not stop.is_set():
            self.say("press Ctrl-C to stop")
            dead = self.watch(stop)
            if dead is not None:
                failed = f"{dead.name} failed for good"
        self.say(f"{failed}; stopping {what}" if failed else f"stopping {what}")
        statuses = self.stop_all()
        self.say(f"stopped ({', '.join(f'{name} {status}' for name, status in statuses.items())})")
        return 1 if failed else 0

    # --- stop --------------------------------------------------------------------------------------
    def stop_all(self) -> dict[str, int]:
        """Stop every child, highest stage first; returns each child's exit status (the last one,
        for a child that was waiting to be restarted)."""
        for child in self.children:
            child.restart_at = None
        for stage in sorted({c.stage for c in self.children}, reverse=True):
            self._stop_group([c for c in self.children if c.stage == stage])
        for child in self.children:
            if child.reader is not None:
                child.reader.join(2.0)
        return {c.name: c.process.returncode for c in self.children if c.process is not None}

    def _stop_group(self, group: Sequence[Child]) -> None:
        running = [c for c in group if c.running()]
        for child in running:
            assert child.process is not None
            with contextlib.suppress(ProcessLookupError):
                child.process.send_signal(signal.SIGINT)
        deadline = time.monotonic() + self.grace_s
        for child in running:
            assert child.process is not None
            try:
                child.process.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                self.say(
                    f"{child.name} (pid {child.pid}) still running {self.grace_s:g} s after SIGINT: "
                    "aborting it (a Python child prints its stacks)"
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
