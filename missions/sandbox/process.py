"""Starting and ending a mission's sandbox process (the supervisor's side of the pipe).

The child is a fresh Python interpreter in isolated mode (no ``PYTHON*`` variables, no ``site``,
no current directory on the path), in a new session (its own process group, killed whole), started
with a clean environment (no Redis URL, no database URL, no secret of the worker's), in ``/``, with
no inherited descriptor but its three standard streams: stdin and stdout are the pipe, stderr is
kept (its last few kilobytes) for the worker's log when the child dies unexpectedly.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import RestrictedPython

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
    def __init__(self, init: dict[str, Any]):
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
        self.send({"t": "init", **init})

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
        assert stream is not None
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
