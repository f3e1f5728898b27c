"""Status messages (docs/messages.md, docs/reference.md) and the one log line that goes with each.

Every status about a command echoes the command's ``cmdId`` when it had one, so the ground matches
completion without guessing from the command name.
"""

from __future__ import annotations

from typing import Any

from agent.protocol import now_ms

#: What the log calls each command ("Start go to ...", docs/reference.md, the event log).
_LOG_NAMES = {
    "goto": "go to",
    "return": "return to launch",
    "position_ned": "position ned",
    "velocity_ned": "velocity ned",
    "velocity_body": "velocity body",
    "attitude_rate": "attitude rate",
    "start_offboard": "start offboard",
    "stop_offboard": "stop offboard",
}


def command_status(
    drone_id: str, command: str, state: str, cmd_id: str | None = None, **extra: Any
) -> dict[str, Any]:
    """A command status: ``command`` is the name the command was sent with."""
    message: dict[str, Any] = {
        "droneId": drone_id,
        "timestamp": now_ms(),
        "command": command,
        "state": state,
    }
    if cmd_id is not None:
        message["cmdId"] = cmd_id
    message.update({k: v for k, v in extra.items() if v is not None})
    return message


def system_status(drone_id: str, state: str, **extra: Any) -> dict[str, Any]:
    """A system status (component ``system``): an event the agent did not ask for."""
    message: dict[str, Any] = {
        "droneId": drone_id,
        "timestamp": now_ms(),
        "component": "system",
        "state": state,
    }
    message.update({k: v for k, v in extra.items() if v is not None})
    return message


def describe_target(command: str, coords: dict[str, float] | None) -> str:
    """``go to 40.633579, -8.660825 at 10.56m``: a command and its target, for log lines."""
    name = _LOG_NAMES.get(command, command)
    if coords is None:
        return name
    return f"{name} {coords['lat']:.6f}, {coords['lon']:.6f} at {coords['alt']:.2f}m"


def log_line(message: dict[str, Any], target: dict[str, float] | None = None) -> str:
    """One human line per status, e.g. ``drone01 - Start takeoff with altitude 3.0m``."""
    drone, state = message["droneId"], message["state"]
    if "component" in message:
        text = {
            "connect": "Flight controller system connected",
            "disconnect": "Flight controller disconnected",
            "disarm": "Auto disarmed",
            "return": "Automatic return to launch",
            "stop_offboard": "Offboard stopped by the autopilot",
            "start_manual": "Manual control started",
            "stop_manual": "Manual control stopped",
            "link_loss": f"Ground link lost, action: {message.get('action')}",
        }.get(state, state)
        return f"{drone} - {text}"
    subject = describe_target(message["command"], target or message.get("coords"))
    if "altitude" in message:
        subject += f" with altitude {float(message['altitude']):.1f}m"
    verb = {"success": "Success on", "failure": "Failure on", "queued": "Queued"}.get(
        state, state.capitalize()
    )
    line = f"{drone} - {verb} {subject}"
    if "reason" in message:
        line += f": {message['reason']}"
    if "cmdId" in message:
        line += f" [{message['cmdId']}]"
    return line
