"""The errors mission code meets, each naming the mission cause it ends the mission with.

:class:`MissionFailure` and its subclasses derive from ``BaseException``: a mission's
``except Exception:`` does not swallow them, and the sandbox records every one the moment it is
raised (the hook set by :func:`set_failure_hook`), so a mission that catches one anyway still ends
with it. :class:`UnitError` is an ordinary ``TypeError``: mixing units in arithmetic is a bug in the
mission's code, which fails it with cause ``script`` unless the code handles it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

_hook: Callable[[MissionFailure], None] | None = None


def set_failure_hook(hook: Callable[[MissionFailure], None] | None) -> None:
    """The sandbox's callback for every :class:`MissionFailure` created (one per process)."""
    global _hook  # noqa: PLW0603 -- one mission per sandbox process
    _hook = hook


class MissionFailure(BaseException):
    """Ends the mission with ``cause``; ``detail`` names what was wrong."""

    cause: ClassVar[str] = "unexpected"

    def __init__(self, detail: str, *, cause: str | None = None):
        super().__init__(detail)
        self.detail = detail
        if cause is not None:
            self.cause = cause  # type: ignore[misc]  # an instance may carry a cause of the engine's
        if _hook is not None:
            _hook(self)


class CommandParseError(MissionFailure):
    """A DSL call with a bad argument: wrong unit, out of range, wrong type, missing."""

    cause = "cmd_parse"


class SecurityViolation(MissionFailure):
    """Mission code reached for something the sandbox forbids."""

    cause = "security"


class SubroutineLimit(MissionFailure):
    cause = "subroutine_limit"


class LogLimit(MissionFailure):
    cause = "log_limit"


class MissionStopped(BaseException):
    """Raised in a subroutine that is stopped (``stop(h)``, or the mission ends): not a failure."""


class UnitError(TypeError):
    """Arithmetic that mixes units (a distance plus an angle)."""
