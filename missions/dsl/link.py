"""What the DSL needs from the sandbox: a way to ask the supervisor (one method, so the verbs stay
independent of how the pipe works)."""

from __future__ import annotations

from typing import Any, Protocol


class Link(Protocol):
    def call(self, op: str, **args: Any) -> Any:
        """Ask the supervisor (``missions.sandbox.protocol.OPS``); raises the mission's failure
        when it refuses."""
        ...
