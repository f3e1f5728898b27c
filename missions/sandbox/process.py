"""Starting and ending a mission's sandbox process (the supervisor's side of the pipe).

The child is a fresh Python interpreter in isolated mode (no ``PYTHON*`` variables, no ``site``,
no current directory on the path), in a new session (its own process group, killed whole), started
with a clean environment (no Redis URL, no database URL, no secret of the worker's), in ``/``, with
no inherited descriptor but its three standard streams: stdin and stdout are the pipe, stderr is
kept (its last few kilobytes) for the worker's log when the child dies unexpectedly.
"""

from __future__ import annotations

import contextlib
import io
import os
import signal
import subprocess
import sys
import threading
from collections import deque
from pathlib import Path
from typing import Any

import RestrictedPython

from fleet.domain.env import env_int
from missions.sandbox import protocol

ROOT = Path(__file__).resolve().parents[2]
#: Where the child finds its code: the repository and RestrictedPython's installation. Nothing else:
#: the interpreter runs without ``site`` (``-S``), so no ``.pth`` hook of the virtualenv runs there.
CHILD_PATH = [str(ROOT), str(Path(RestrictedPython.__file__).resolve().parents[1])]
#: The child's whole environment.
CHILD_ENV = {"PATH": os.defpath, "LANG": "C.UTF-8", "LC_ALL": "C.UTF-8", "MALLOC_ARENA_MAX": "2"}
_BOOTSTRAP = f"import sys; sys.path[:0] = {CHILD_PATH!r}; from missions.sandbox.child import main; main()"
STDERR_TAIL = 8 * 1024


class SandboxProcess:
    """One sandbox process, started at once; it waits for its ``init`` frame (:meth:`begin`)."""

    def __init__(self) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-I", "-S", "-B", "-c", _BOOTSTRAP],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            env=CHILD_ENV,
            cwd="/",
            close_fds=True,
            start_new_session=True,
        )
        assert self.proc.stdin and self.proc.stdout and self.proc.stderr
        self._stdin, self._stdout = self.proc.stdin, self.proc.stdout
        self._wlock = threading.Lock()
        self._stderr = bytearray()
        self._stderr_thread = threading.Thread(target=self._drain_stderr, name="sandbox-stderr", daemon=True)
        self._stderr_thread.start()

    def begin(self, init: dict[str, Any]) -> bool:
        """Hand the waiting child its mission (source and limits); False if it is gone."""
        return self.send({"t": "init", **init})

    def alive(self) -> bool:
        return self.proc.poll() is None

    @property
    def pid(self) -> int:
        return self.proc.pid

    def send(self, message: dict[str, Any]) -> bool:
        """Write a frame; False when the child is gone (its pipe closed)."""
        with self._wlock:
            try:
                protocol.write_frame(self._stdin, message)
            except (BrokenPipeError, ValueError, OSError):
                return False
        return True

    def read(self) -> dict[str, Any] | None:
        """The child's next message (None once it closed its end); raises ProtocolViolation."""
        return protocol.read_frame(self._stdout, protocol.MAX_CHILD_FRAME, protocol.CHILD_MESSAGES)

    def _drain_stderr(self) -> None:
        stream = self.proc.stderr
        assert isinstance(stream, io.BufferedReader)  # Popen's default buffering
        while chunk := stream.read1(4096):
            self._stderr += chunk
            del self._stderr[:-STDERR_TAIL]

    def stderr_tail(self) -> str:
        return self._stderr.decode("utf-8", "replace")

    def close_input(self) -> None:
        """Tell the child the supervisor is done with it: it exits when it reads the end."""
        with self._wlock, contextlib.suppress(OSError):  # already closed: the same thing
            self._stdin.close()

    def wait(self, timeout_s: float) -> int | None:
        try:
            return self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def kill(self) -> int:
        """SIGKILL the child's whole process group (anything it may have started too)."""
        if self.proc.returncode is None:  # once reaped, the number may already be another's
            with contextlib.suppress(ProcessLookupError):  # the group is gone already
                os.killpg(self.proc.pid, signal.SIGKILL)
        code = self.proc.wait()
        self.close_input()
        self._stdout.close()
        self._stderr_thread.join(1)
        return code


class Spares:
    """Sandbox processes started ahead of time, so that a mission does not wait for an interpreter
    to start and import the DSL (most of a sandbox's start-up): :meth:`take` hands one out and
    starts its successor in the background. A spare is an ordinary sandbox that has not yet read its
    ``init`` frame: no mission code, no limit applied yet, the same clean environment; one whose
    supervisor process dies reads the end of its input and exits."""

    def __init__(self, count: int):
        self._count = count
        self._lock = threading.Lock()
        self._spares: deque[SandboxProcess] = deque()
        self._starting = 0

    def fill(self) -> None:
        """Start the spares now, in the background."""
        threading.Thread(target=self._refill, name="sandbox-spares", daemon=True).start()

    def take(self) -> SandboxProcess:
        with self._lock:
            while self._spares:
                box = self._spares.popleft()
                if box.alive():
                    break
                box.kill()
            else:
                box = None
        self.fill()
        return box if box is not None else SandboxProcess()

    def _refill(self) -> None:
        with self._lock:
            missing = max(0, self._count - len(self._spares) - self._starting)
            self._starting += missing
        for _ in range(missing):
            box = SandboxProcess()
            with self._lock:
                self._spares.append(box)
                self._starting -= 1


_spares: Spares | None = None
_spares_lock = threading.Lock()


def spares() -> Spares:
    """This process's spare sandboxes (``FLEETDECK_MISSION_SPARES`` of them, 1 by default, 0 for
    none), made on first use."""
    global _spares  # noqa: PLW0603 -- one pool per worker process
    with _spares_lock:
        if _spares is None:
            _spares = Spares(env_int("FLEETDECK_MISSION_SPARES", 1, os.environ, minimum=0, maximum=16))
        return _spares


def start_sandbox(init: dict[str, Any]) -> SandboxProcess:
    """A sandbox running ``init``'s mission: a spare when one is ready."""
    box = spares().take()
    box.begin(init)
    return box
