"""Mission statuses and the causes a mission ends with: one table, the only place they are defined.

Every cause knows the final status it gives the mission and the human message shown with it. The
fleet bridge asks missions to end with :class:`fleet.domain.events.MissionEndCause` values; they are
causes of this table under the same names (:func:`from_fleet`).
"""

from __future__ import annotations

from enum import StrEnum

from fleet.domain.events import MissionEndCause


class MissionStatus(StrEnum):
    """Where a mission is in its life: ``pending`` until its code starts, ``running``, then one of
    the three final statuses."""

    PENDING = "pending"
    RUNNING = "running"
    FINISHED = "finished"
    FAILED = "failed"
    CANCELLED = "cancelled"

    @property
    def final(self) -> bool:
        return self in _FINAL


_FINAL = frozenset({MissionStatus.FINISHED, MissionStatus.FAILED, MissionStatus.CANCELLED})


class Cause(StrEnum):
    """Why a mission ended. ``status`` and ``message`` come from :data:`CAUSES`."""

    SUCCESS = "success"
    USER = "user"
    MANUAL = "manual"
    RETURN = "return"
    REQUIREMENTS = "requirements"
    CMD_EXEC = "cmd_exec"
    CMD_PARSE = "cmd_parse"
    PLUGIN_ERROR = "plugin_error"
    PLUGIN_PARAM = "plugin_param"
    PLUGIN_MISSING = "plugin_missing"
    PLUGIN_DISABLED = "plugin_disabled"
    TIMEOUT = "timeout"
    SENSOR = "sensor"
    SCRIPT = "script"
    REVOKED = "revoked"
    DRONE_ERROR = "drone_error"
    SECURITY = "security"
    IRREPLACEABLE = "irreplaceable"
    UNEXPECTED = "unexpected"
    LINK_LOSS = "link_loss"
    CPU_LIMIT = "cpu_limit"
    MEMORY_LIMIT = "memory_limit"
    WALL_LIMIT = "wall_limit"
    SUBROUTINE_LIMIT = "subroutine_limit"
    LOG_LIMIT = "log_limit"
    RECURSION_LIMIT = "recursion_limit"

    @property
    def status(self) -> MissionStatus:
        return CAUSES[self][0]

    @property
    def message(self) -> str:
        return CAUSES[self][1]


_F, _C = MissionStatus.FAILED, MissionStatus.CANCELLED

#: The final status and the message of every cause.
CAUSES: dict[Cause, tuple[MissionStatus, str]] = {
    Cause.SUCCESS: (MissionStatus.FINISHED, "success"),
    Cause.USER: (_C, "user request"),
    Cause.MANUAL: (_C, "manual mode activated"),
    Cause.RETURN: (_C, "automatic return to launch detected"),
    Cause.REQUIREMENTS: (_F, "not enough drones to fulfil the mission's requirements"),
    Cause.CMD_EXEC: (_F, "failure in command execution"),
    Cause.CMD_PARSE: (_F, "failure in command parsing"),
    Cause.PLUGIN_ERROR: (_F, "plugin encountered an error"),
    Cause.PLUGIN_PARAM: (_F, "illegal or missing plugin input parameter"),
    Cause.PLUGIN_MISSING: (_F, "plugin is not loaded"),
    Cause.PLUGIN_DISABLED: (_F, "plugin is not enabled"),
    Cause.TIMEOUT: (_F, "drone timeout"),
    Cause.SENSOR: (_F, "sensor timeout"),
    Cause.SCRIPT: (_F, "error in the mission script"),
    Cause.REVOKED: (_F, "referenced revoked drone"),
    Cause.DRONE_ERROR: (_F, "drone entered error state"),
    Cause.SECURITY: (_F, "mission script broke a sandbox rule (forbidden name, attribute or import)"),
    Cause.IRREPLACEABLE: (_F, "requested replacement of a drone that cannot be replaced"),
    Cause.UNEXPECTED: (_F, "unexpected exception"),
    Cause.LINK_LOSS: (_F, "a drone lost its link to the ground and acted on its own"),
    Cause.CPU_LIMIT: (_F, "CPU time limit exceeded"),
    Cause.MEMORY_LIMIT: (_F, "memory limit exceeded"),
    Cause.WALL_LIMIT: (_F, "wall-clock time limit exceeded"),
    Cause.SUBROUTINE_LIMIT: (_F, "too many subroutines running at once"),
    Cause.LOG_LIMIT: (_F, "mission log size limit exceeded"),
    Cause.RECURSION_LIMIT: (_F, "recursion too deep"),
}


def from_fleet(cause: MissionEndCause) -> Cause:
    """The mission cause of a fleet-side request to end a mission (same names by design)."""
    return Cause(cause.value)
