"""The sandbox process's entry point: the only code that runs there besides the mission's.

Started by the supervisor (:mod:`missions.sandbox.process`) with a clean environment, no inherited
descriptor but the pipe (stdin: from the supervisor, stdout: to it) and stderr, in a session of its
own. It reads the ``init`` frame, compiles the mission, then locks itself down before running one
line of it: CPU seconds and address space limited, no file may be written, and no new descriptor of
any kind can be opened (``RLIMIT_NOFILE`` at the lowest free number), so even code that escaped
RestrictedPython can open no file and no socket; all it can do is talk to its supervisor.
"""

from __future__ import annotations

import math
import os
import resource
import sys
import threading
from typing import Any

from missions.dsl.verbs import namespace
from missions.sandbox import protocol
from missions.sandbox.guards import guard_globals
from missions.sandbox.policy import MissionSourceError, compile_mission
from missions.sandbox.runtime import Runtime

#: Exit statuses the supervisor maps to causes (a signal of the OS is a negative return code).
EXIT_OK, EXIT_MEMORY, EXIT_INTERNAL, EXIT_PROTOCOL = 0, 3, 4, 5
#: Each subroutine's thread stack: deep enough for the recursion limit, small enough for many.
STACK_BYTES = 2 * 1024 * 1024
RECURSION_LIMIT = 1000


def lock_down(limits: dict[str, Any]) -> None:
    """Apply the limits the mission runs under; irreversible (hard limits lowered too)."""
    cpu = max(1, math.ceil(float(limits["cpu_s"])))
    # SIGXCPU at the soft limit ends the process (its default action); SIGKILL 2 s later if not.
    resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 2))
    memory = int(limits["memory_mb"]) * 1024 * 1024
    resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
    resource.setrlimit(resource.RLIMIT_FSIZE, (0, 0))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    lowest_free = os.dup(0)
    os.close(lowest_free)
    resource.setrlimit(resource.RLIMIT_NOFILE, (lowest_free, lowest_free))
    threading.stack_size(STACK_BYTES)
    sys.setrecursionlimit(RECURSION_LIMIT)


def _thread_died(args: threading.ExceptHookArgs) -> None:
    os._exit(EXIT_MEMORY if issubclass(args.exc_type, MemoryError) else EXIT_INTERNAL)


def main() -> None:
    rfile, wfile = sys.stdin.buffer, sys.stdout.buffer
    # Nothing but frames may reach the pipe: a stray print of this process goes to stderr.
    sys.stdout = sys.stderr
    threading.excepthook = _thread_died
    try:
        init = protocol.read_frame(rfile, protocol.MAX_SUPERVISOR_FRAME, frozenset({"init"}))
        if init is None:
            os._exit(EXIT_OK)
        limits = init["limits"]
        lock_down(limits)
        runtime = Runtime(rfile, wfile, limits)
        try:
            code = compile_mission(init["source"])
        except MissionSourceError as exc:
            first = exc.problems[0]
            cause = "security" if first.kind == "security" else "script"
            runtime.send(
                {"t": "fail", "cause": cause, "detail": str(first), "line": first.line, "sub": "main"}
            )
            os._exit(EXIT_OK)
        scope = guard_globals() | namespace(runtime)
        runtime.send({"t": "ready"})
        threading.Thread(target=runtime.trace_loop, name="trace", daemon=True).start()
        runtime.start(lambda: exec(code, scope), name="main")
        runtime.serve()
    except MemoryError:
        os._exit(EXIT_MEMORY)
    except protocol.ProtocolViolation:
        os._exit(EXIT_PROTOCOL)
    except BaseException:
        os._exit(EXIT_INTERNAL)
    os._exit(EXIT_OK)  # the supervisor closed the pipe: it is gone or done with this mission
