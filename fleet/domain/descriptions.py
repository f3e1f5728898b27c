"""Human text of commands, command statuses, system statuses and ground events (docs/reference.md,
the event log), in one table-driven place so the log, the API's ``currentCommand`` and the browser
agree.

Shapes:

- a command is its name plus, when known, its *target* (``go to 40.633579, -8.660825 at 10.56m``),
  kept on every line so one goto can be told from the next, and its *start detail*
  (``takeoff with altitude 3.0m``), shown only when it starts or is queued and in ``currentCommand``:
  "Finish takeoff", "Finish return to launch" but "Finish go to <target>";
- a command status line is ``<Verb> <command>``: "Start", "Finish", "Cancel", "Stop", "Queued",
  "Success on", "Failure on" (with ``: <reason>`` when the agent gave one);
- ``currentCommand.description`` is the command capitalised: "Takeoff with altitude 3.0m".
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping
from datetime import UTC, datetime, tzinfo
from enum import StrEnum
from typing import Any

from agent.protocol import schemas


class LogLevel(StrEnum):
    """The log levels (``loglevel`` filter values of ``GET /api/drones/logs``)."""

    INFO = "info"
    WARN = "warn"
    ERROR = "error"


#: Spoken name of every command of the protocol.
COMMAND_NAMES: dict[str, str] = {
    "arm": "arm",
    "disarm": "disarm",
    "takeoff": "takeoff",
    "land": "land",
    "goto": "go to",
    "return": "return to launch",
    "start_offboard": "start offboard",
    "stop_offboard": "stop offboard",
    "position_ned": "position ned",
    "velocity_ned": "velocity ned",
    "velocity_body": "velocity body",
    "attitude": "attitude",
    "attitude_rate": "attitude rate",
    "cancel": "cancel",
    "turn": "turn",
    "move": "move",
}

#: Verb of every command state.
COMMAND_STATE_VERBS: dict[str, str] = {
    "start": "Start",
    "stop": "Stop",
    "cancel": "Cancel",
    "finish": "Finish",
    "queued": "Queued",
    "success": "Success on",
    "failure": "Failure on",
}

#: Level of each command state: a failure is a warning, the rest information.
COMMAND_STATE_LEVELS: dict[str, LogLevel] = {
    state: LogLevel.WARN if state == "failure" else LogLevel.INFO for state in COMMAND_STATE_VERBS
}

#: Text and level of every system state (component ``system``).
SYSTEM_STATE_TEXT: dict[str, tuple[LogLevel, str]] = {
    "connect": (LogLevel.INFO, "Flight controller system connected"),
    "disconnect": (LogLevel.WARN, "Flight controller system disconnected"),
    "disarm": (LogLevel.INFO, "Auto disarmed"),
    "return": (LogLevel.WARN, "Auto return to launch"),
    "stop_offboard": (LogLevel.WARN, "Auto stopped offboard"),
    "start_manual": (LogLevel.INFO, "Start manual mode"),
    "stop_manual": (LogLevel.INFO, "Stop manual mode"),
    "link_loss": (LogLevel.WARN, "Lost link with ground station"),
}

#: What the agent did on link loss, as the end of the ``link_loss`` line.
LINK_LOSS_ACTION_TEXT: dict[str, str] = {
    "hold": "holding position",
    "return": "returning to launch",
    "land": "landing",
}

# Ground-side events (the updater's own log lines).
REGISTERED = "Registered"
TIMED_OUT = "Stopped receiving messages from drone"
HEALTH_CHECK_PASSED = "Passed health check"

#: Text of the error and warning codes kept on a drone.
ALERT_TEXT: dict[str, str] = {
    "critical_battery": "Critical battery level",
    "health_check_failed": "Failed health check",
    "low_battery": "Low battery level",
    "flight_controller_disconnected": "Flight controller disconnected",
}


def _metres(value: Any) -> str:
    # Altitudes are printed rounded to centimetres with at least one decimal ("15.0m", "10.56m");
    # adding 0.0 turns a rounded -0.0 into 0.0.
    return f"{round(float(value), 2) + 0.0}m"


def _coords(params: Mapping[str, Any]) -> str:
    text = f"{float(params['lat']):.6f}, {float(params['lon']):.6f}"
    return f"{text} at {_metres(params['alt'])}" if params.get("alt") is not None else text


def _goto_target(params: Mapping[str, Any]) -> str:
    return f" {_coords(params)}" if "lat" in params and "lon" in params else ""


def _move_target(params: Mapping[str, Any]) -> str:
    # The agent reports a move's progress as a goto with coordinates; when it
    # names the move itself, show the coordinates if given, else the requested offsets.
    if "lat" in params and "lon" in params:
        return f" to {_coords(params)}"
    offsets = [f"{axis}={_metres(params[axis])}" for axis in ("x", "y", "z") if axis in params]
    return f" by {' '.join(offsets)}" if offsets else ""


def _turn_target(params: Mapping[str, Any]) -> str:
    return f" by {round(float(params['deg']), 1) + 0.0}°" if "deg" in params else ""


def _altitude_detail(params: Mapping[str, Any]) -> str:
    return f" with altitude {_metres(params['alt'])}" if params.get("alt") is not None else ""


def _nothing(params: Mapping[str, Any]) -> str:
    return ""


_TARGETS: dict[str, Callable[[Mapping[str, Any]], str]] = {
    "goto": _goto_target,
    "move": _move_target,
    "turn": _turn_target,
}
_START_DETAILS: dict[str, Callable[[Mapping[str, Any]], str]] = {
    "takeoff": _altitude_detail,
    "return": _altitude_detail,
}


def status_params(status: Mapping[str, Any]) -> dict[str, Any]:
    """The describable parameters a status message carries: ``coords`` of a starting goto and
    ``altitude`` of a starting takeoff or return, as command parameters."""
    params: dict[str, Any] = {}
    if isinstance(status.get("coords"), Mapping):
        params.update({k: status["coords"][k] for k in ("lat", "lon", "alt") if k in status["coords"]})
    if status.get("altitude") is not None:
        params["alt"] = status["altitude"]
    return params


def command_phrase(cmd: str, params: Mapping[str, Any], *, with_start_detail: bool) -> str:
    """``go to 40.633579, -8.660825 at 10.56m``, ``takeoff with altitude 3.0m``, ``arm``."""
    # A status may name a command the protocol does not know (the agent's failure answer to an
    # unknown command): it is shown as sent, never raised on.
    phrase = COMMAND_NAMES.get(cmd, cmd.replace("_", " ")) + _TARGETS.get(cmd, _nothing)(params)
    if with_start_detail:
        phrase += _START_DETAILS.get(cmd, _nothing)(params)
    return phrase


def describe_command(cmd: str, params: Mapping[str, Any]) -> str:
    """The ``currentCommand.description`` of ``info``: "Takeoff with altitude 3.0m"."""
    phrase = command_phrase(cmd, params, with_start_detail=True)
    return phrase[0].upper() + phrase[1:]


def describe_command_status(
    state: str, cmd: str, params: Mapping[str, Any], reason: str | None = None
) -> tuple[LogLevel, str]:
    """Log level and text of a command status: "Start takeoff with altitude 3.0m",
    "Failure on takeoff: disarmed", "Cancel land", "Success on arm"."""
    phrase = command_phrase(cmd, params, with_start_detail=state in ("start", "queued"))
    text = f"{COMMAND_STATE_VERBS[state]} {phrase}"
    if reason:
        text += f": {reason}"
    return COMMAND_STATE_LEVELS[state], text


def describe_system_status(component: str, state: str, action: str | None = None) -> tuple[LogLevel, str]:
    """Log level and text of a system status ("Auto disarmed"); another component is named."""
    level, text = SYSTEM_STATE_TEXT[state]
    if state == "link_loss" and action in LINK_LOSS_ACTION_TEXT:
        text += f", {LINK_LOSS_ACTION_TEXT[action]}"
    if component != "system":
        text = f"{component}: {state.replace('_', ' ')}"
    return level, text


def describe_battery(code: str, fraction: float) -> str:
    """ "Critical battery level (4%)"."""
    return f"{ALERT_TEXT[code]} ({round(fraction * 100)}%)"


def describe_health_failure(failures: list[str]) -> str:
    """ "Failed health check: globalPos, homePos"."""
    text = ALERT_TEXT["health_check_failed"]
    return f"{text}: {', '.join(failures)}" if failures else text


def describe_reconnection(silent_ms: int) -> str:
    return f"Reconnected after {silent_ms / 1000:.1f}s without messages"


def describe_sensor_detected(sensor_type: str) -> str:
    return f"Detected {sensor_type} sensor"


def describe_sensor_lost(sensor_type: str, silent_ms: int) -> str:
    return f"Stopped receiving {sensor_type} sensor data for {silent_ms / 1000:.1f}s"


def format_log_line(at_ms: int, level: LogLevel, drone_id: str, text: str, tz: tzinfo = UTC) -> str:
    """One line of ``GET /api/drones/logs`` (docs/reference.md):
    ``2021-01-24 17:04:15,369 INFO drone01 - Registered``."""
    moment = datetime.fromtimestamp(at_ms / 1000, tz)
    return f"{moment:%Y-%m-%d %H:%M:%S},{at_ms % 1000:03d} {level.name} {drone_id} - {text}"


def _check_coverage() -> None:
    """Every command and state of the protocol must have a text: fail at import, not in the field."""
    tables: dict[str, tuple[Collection[str], Collection[str]]] = {
        "command name": (COMMAND_NAMES, schemas.COMMAND_MODES),
        "command state verb": (COMMAND_STATE_VERBS, schemas.COMMAND_STATES),
        "system state text": (SYSTEM_STATE_TEXT, schemas.SYSTEM_STATES),
        "link-loss action text": (LINK_LOSS_ACTION_TEXT, schemas.LINK_LOSS_ACTIONS),
    }
    for what, (table, protocol) in tables.items():
        if set(table) != set(protocol):
            raise RuntimeError(
                f"{what} table does not match the protocol: {sorted(set(table) ^ set(protocol))}"
            )


_check_coverage()
