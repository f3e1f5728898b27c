"""Mission verbs' arguments → wire commands (``docs/messages.md``), validated. Pure functions.

Each builder takes the DSL's arguments (quantities or bare numbers in base units), checks them —
the unit of each, and the range the wire schema (:mod:`agent.protocol.schemas`, the one definition)
gives its parameter — and returns the command body. A bad argument raises
:class:`CommandParseError` naming the verb and the argument as the mission wrote it, so the author
reads ``move: forward must be a distance (e.g. 5 * m), not 3 s (a duration)``, not a schema path.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from agent.geo import normalize_deg
from agent.protocol.schemas import COMMAND_MODES, COMMAND_PARAMETERS
from missions.dsl.errors import CommandParseError
from missions.dsl.units import describe, is_number, to_degrees, to_dps, to_metres, to_mps

Body = dict[str, Any]

#: How long a verb waits: until the command's terminal status, or only until it started (the
#: offboard setpoints that hold until another command replaces them).
UNTIL: dict[str, str] = {cmd: "end" for cmd in COMMAND_MODES} | {
    "velocity_ned": "start",
    "velocity_body": "start",
    "attitude": "start",
    "attitude_rate": "start",
}
#: Terminal states that mean the command did what it was asked; ``cancel``/``stop`` mean another
#: command replaced it (the verb returns False); ``failure`` fails the mission.
DONE_STATES = frozenset({"finish", "success", "start"})


def body(cmd: str, **params: Any) -> Body:
    return {"mode": COMMAND_MODES[cmd], "cmd": cmd, **params}


def check_range(verb: str, cmd: str, param: str, value: float, *, what: str, unit: str) -> float:
    """``value`` if the wire schema accepts it for ``cmd``'s ``param``, else cmd_parse naming
    ``what`` (the argument as the mission wrote it)."""
    schema = COMMAND_PARAMETERS[cmd][param]
    for option in schema.get("anyOf", [schema]):
        if option.get("type") == "number":
            schema = option
    low, high = schema.get("minimum"), schema.get("maximum")
    above = schema.get("exclusiveMinimum")
    if (
        (low is not None and value < low)
        or (high is not None and value > high)
        or (above is not None and value <= above)
    ):
        bounds = f"more than {_with(above, unit)}" if above is not None else f"at least {_with(low, unit)}"
        if high is not None:
            bounds += f" and at most {_with(high, unit)}"
        raise CommandParseError(f"{verb}: {what} must be {bounds}, not {_with(value, unit)}")
    return value


def _with(value: float, unit: str) -> str:
    return f"{value:g} {unit}".rstrip()


def takeoff(alt: Any) -> Body:
    if alt is None:
        return body("takeoff")
    return body(
        "takeoff",
        alt=check_range("takeoff", "takeoff", "alt", to_metres(alt, "takeoff: alt"), what="alt", unit="m"),
    )


def home(alt: Any) -> Body:
    if alt is None:
        return body("return")
    return body(
        "return", alt=check_range("home", "return", "alt", to_metres(alt, "home: alt"), what="alt", unit="m")
    )


def speed_param(verb: str, cmd: str, speed: Any) -> dict[str, float]:
    if speed is None:
        return {}
    return {
        "speed": check_range(verb, cmd, "speed", to_mps(speed, f"{verb}: speed"), what="speed", unit="m/s")
    }


def relative_move(offsets: dict[str, Any], speed: Any) -> Body:
    """``move`` by directions: ``forward``/``backward``, ``right``/``left``, ``up``/``down``."""
    metres = {name: to_metres(value, f"move: {name}") for name, value in offsets.items() if value is not None}
    x = metres.get("right", 0.0) - metres.get("left", 0.0)
    y = metres.get("forward", 0.0) - metres.get("backward", 0.0)
    z = metres.get("up", 0.0) - metres.get("down", 0.0)
    if not metres:
        raise CommandParseError(
            "move: give a direction and a distance (forward=10 * m …) or a place (lat/lon, to)"
        )
    if x == y == z == 0:
        raise CommandParseError("move: the directions add up to no movement")
    params = {
        "x": check_range("move", "move", "x", x, what="right/left", unit="m"),
        "y": check_range("move", "move", "y", y, what="forward/backward", unit="m"),
        "z": check_range("move", "move", "z", z, what="up/down", unit="m"),
    }
    return body("move", **params, **speed_param("move", "move", speed))


def goto(lat: float, lon: float, alt_amsl: float | None, yaw: Any, speed: Any, *, keep_yaw: bool) -> Body:
    """``move`` to a place: ``alt_amsl`` above mean sea level (None: keep the current altitude);
    ``keep_yaw`` omits ``yaw`` (keep the heading), ``yaw=None`` faces the target."""
    params: Body = {
        "lat": check_range("move", "goto", "lat", lat, what="lat", unit="°"),
        "lon": check_range("move", "goto", "lon", lon, what="lon", unit="°"),
    }
    if alt_amsl is not None:
        params["alt"] = check_range(
            "move", "goto", "alt", alt_amsl, what="alt", unit="m above mean sea level"
        )
    if not keep_yaw:
        params["yaw"] = None if yaw is None else normalize_deg(to_degrees(yaw, "move: yaw"))
    return body("goto", **params, **speed_param("move", "goto", speed))


def turn(degrees: float) -> Body:
    return body("turn", deg=check_range("turn", "turn", "deg", degrees, what="the turn", unit="°"))


#: Offboard setpoints: each parameter's converter and unit.
_OFFBOARD: dict[str, dict[str, tuple[Callable[[Any, str], float], str]]] = {
    "position_ned": {
        "north": (to_metres, "m"),
        "east": (to_metres, "m"),
        "down": (to_metres, "m"),
        "yaw": (to_degrees, "°"),
    },
    "velocity_ned": {
        "north": (to_mps, "m/s"),
        "east": (to_mps, "m/s"),
        "down": (to_mps, "m/s"),
        "yaw": (to_degrees, "°"),
    },
    "velocity_body": {
        "forward": (to_mps, "m/s"),
        "right": (to_mps, "m/s"),
        "down": (to_mps, "m/s"),
        "yaw": (to_dps, "°/s"),
    },
    "attitude": {"roll": (to_degrees, "°"), "pitch": (to_degrees, "°"), "yaw": (to_degrees, "°")},
    "attitude_rate": {"roll": (to_dps, "°/s"), "pitch": (to_dps, "°/s"), "yaw": (to_dps, "°/s")},
}
OFFBOARD_SETPOINTS = tuple(_OFFBOARD)


def thrust(verb: str, value: Any) -> float:
    if not is_number(value):
        raise CommandParseError(f"{verb}: thrust must be a number from 0 to 1, not {describe(value)}")
    return check_range(verb, verb, "thrust", float(value), what="thrust", unit="")


def offboard(cmd: str, given: dict[str, Any]) -> Body:
    """An offboard setpoint from the mission's keyword arguments."""
    fields = _OFFBOARD[cmd]
    allowed = set(fields) | ({"thrust"} if cmd in ("attitude", "attitude_rate") else set())
    unknown = sorted(set(given) - allowed)
    if unknown:
        raise CommandParseError(
            f"{cmd}: unknown argument {', '.join(unknown)} (takes {', '.join(sorted(allowed))})"
        )
    params: Body = {}
    for name, value in given.items():
        if value is None:
            continue
        if name == "thrust":
            params[name] = thrust(cmd, value)
            continue
        convert, unit = fields[name]
        number = convert(value, f"{cmd}: {name}")
        if convert is to_degrees and name == "yaw":  # a heading, not a rate: within ±360
            number = normalize_deg(number)
        params[name] = check_range(cmd, cmd, name, number, what=name, unit=unit)
    return body(cmd, **params)
