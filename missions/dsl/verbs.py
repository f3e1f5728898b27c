"""The verbs of the mission language, bound to one sandbox's link to its supervisor.

:func:`namespace` returns every name mission code sees besides the builtins: the verbs (commands,
assignment, concurrency, log, plugins), the units, headings, directions, sensors and ``ANY``. Every
command verb blocks until the drone reports the command's end (or its start, for offboard setpoints
that hold until replaced) and returns True, or False when another command of the mission replaced it;
a failure ends the mission with cause ``cmd_exec``.
"""

from __future__ import annotations

import threading
from typing import Any

from agent.geo import angle_difference_deg
from missions.dsl import commands
from missions.dsl.directions import DIRECTIONS, Direction
from missions.dsl.drone import Drone, Verb
from missions.dsl.errors import CommandParseError
from missions.dsl.geo import Locatable, as_coordinates, bearing, distance, point, target
from missions.dsl.requirements import ANY, COMMON_SENSORS, SensorType, requirements, sensor
from missions.dsl.units import (
    UNITS,
    Heading,
    Quantity,
    describe,
    is_number,
    to_degrees,
    to_metres,
    to_seconds,
)
from missions.sandbox.runtime import Handle, Runtime

#: ``yaw`` not given: keep the heading (``yaw=None`` faces the target).
_KEEP = object()
_MOVE_DIRECTIONS = ("forward", "backward", "right", "left", "up", "down")


class Channel:
    """``channel.<name>``: a variable shared by the mission's subroutines; reading one that was never
    set waits until a subroutine sets it."""

    _mission_writable = True

    def __init__(self, runtime: Runtime):
        object.__setattr__(self, "_runtime", runtime)
        object.__setattr__(self, "_values", {})
        object.__setattr__(self, "_cond", threading.Condition())

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        with self._cond:
            self._runtime.block_until(lambda: name in self._values, self._cond)
            return self._values[name]

    def __setattr__(self, name: str, value: Any) -> None:
        with self._cond:
            self._values[name] = value
            self._cond.notify_all()

    def __repr__(self) -> str:
        return "<channel>"


class _Print:
    """``print`` in mission code writes a line to the mission log."""

    def __init__(self, runtime: Runtime):
        self._runtime = runtime

    def _call_print(self, *objects: Any, sep: str = " ", end: str = "\n", file: Any = None) -> None:
        text = str(sep).join(str(o) for o in objects) + str(end)
        self._runtime.log(text[:-1] if text.endswith("\n") else text)

    def __call__(self) -> str:
        return ""  # RestrictedPython's ``printed``: the log has it, not the code


def namespace(runtime: Runtime) -> dict[str, Any]:  # noqa: PLR0915 -- one closure per verb
    """Every DSL name for mission code running on ``runtime``."""

    def drone_arg(verb: str, d: Any) -> Drone:
        if not isinstance(d, Drone):
            raise CommandParseError(
                f"{verb}: the first argument must be a drone (from assign), not {describe(d)}"
            )
        return d

    def send(d: Drone, body: dict[str, Any]) -> bool:
        state = runtime.call("command", handle=d.handle, body=body, until=commands.UNTIL[body["cmd"]])
        return state in commands.DONE_STATES

    def simple(name: str, cmd: str) -> Verb:
        def verb(d: Any) -> bool:
            return send(drone_arg(name, d), commands.body(cmd))

        return Verb(name, verb, frozenset({cmd}))

    def takeoff(d: Any, alt: Any = None) -> bool:
        return send(drone_arg("takeoff", d), commands.takeoff(alt))

    def home(d: Any, alt: Any = None) -> bool:
        return send(drone_arg("home", d), commands.home(alt))

    def move(
        d: Any,
        direction: Any = None,
        dist: Any = None,
        *,
        lat: Any = None,
        lon: Any = None,
        alt: Any = None,
        height: Any = None,
        to: Any = None,
        yaw: Any = _KEEP,
        speed: Any = None,
        **offsets: Any,
    ) -> bool:
        d = drone_arg("move", d)
        unknown = sorted(set(offsets) - set(_MOVE_DIRECTIONS))
        if unknown:
            raise CommandParseError(f"move: unknown argument {', '.join(unknown)}")
        if direction is not None:
            if not isinstance(direction, Direction) or dist is None:
                raise CommandParseError("move: write move(d, forward, 10 * m) or move(d, forward=10 * m)")
            if direction.name in offsets:
                raise CommandParseError(f"move: {direction.name} is given twice")
            offsets[direction.name] = dist
        place = lat is not None or lon is not None or to is not None
        if place and any(v is not None for v in offsets.values()):
            raise CommandParseError("move: give directions (forward=…) or a place (lat/lon or to), not both")
        if not place:
            if alt is not None or height is not None or yaw is not _KEEP:
                raise CommandParseError("move: alt, height and yaw go with a place (lat/lon or to)")
            return send(d, commands.relative_move(offsets, speed))
        return send(d, goto_body(d, lat=lat, lon=lon, to=to, alt=alt, height=height, yaw=yaw, speed=speed))

    def goto_body(
        d: Drone, *, lat: Any, lon: Any, to: Any, alt: Any, height: Any, yaw: Any, speed: Any
    ) -> dict:
        if to is not None and (lat is not None or lon is not None):
            raise CommandParseError("move: give lat/lon or to, not both")
        if to is None and (lat is None or lon is None):
            raise CommandParseError("move: give both lat and lon")
        if alt is not None and height is not None:
            raise CommandParseError("move: give alt (above mean sea level) or height (above home), not both")
        where = as_coordinates(to if to is not None else {"lat": lat, "lon": lon}, "move: to")
        amsl = to_metres(alt, "move: alt") if alt is not None else where.alt_m()
        home_place = d.home
        if height is not None:
            home_alt = None if home_place is None else home_place.alt_m()
            if home_alt is None:
                raise CommandParseError("move: height needs the drone's home, which it has not reported yet")
            amsl = home_alt + to_metres(height, "move: height")
        elif (
            amsl is not None
            and home_place is not None
            and (home_alt := home_place.alt_m()) is not None
            and amsl < home_alt
        ):
            raise CommandParseError(
                f"move: alt {amsl:g} m above mean sea level is below the drone's home "
                f"({home_alt:g} m); use height= for metres above home"
            )
        return commands.goto(
            where.lat, where.lon, amsl, None if yaw is _KEEP else yaw, speed, keep_yaw=yaw is _KEEP
        )

    def turn(d: Any, how: Any = None, *, by: Any = None, to: Any = None) -> bool:
        d = drone_arg("turn", d)
        if sum(x is not None for x in (how, by, to)) != 1:
            raise CommandParseError("turn: give one of turn(d, 90 * deg), turn(d, by=…), turn(d, to=…)")
        if how is not None:
            if isinstance(how, Heading | Locatable):
                to = how
            else:
                by = how
        if by is not None:
            if isinstance(by, Direction):
                if by.turn_deg is None:
                    raise CommandParseError(f"turn: a drone cannot turn {by.name}")
                degrees = by.turn_deg
            elif isinstance(by, Heading):
                raise CommandParseError(
                    f"turn: by takes an angle; to turn to {by!r} write turn(d, to={by!r})"
                )
            else:
                degrees = to_degrees(by, "turn: by")
            return send(d, commands.turn(degrees))
        if isinstance(to, Locatable | dict):
            goal = bearing(d, as_coordinates(to, "turn: to")).deg
        else:
            goal = to_degrees(to, "turn: to")
        heading = d.heading
        if heading is None:
            raise CommandParseError("turn: to needs the drone's heading, which it has not reported yet")
        return send(d, commands.turn(angle_difference_deg(heading.deg, goal)))

    def offboard_verb(cmd: str) -> Verb:
        def verb(d: Any, **setpoint: Any) -> bool:
            return send(drone_arg(cmd, d), commands.offboard(cmd, setpoint))

        return Verb(cmd, verb, frozenset({cmd}))

    # -- assignment --------------------------------------------------------------------------------
    def assign(*args: Any, lat: Any = None, lon: Any = None) -> Any:
        wanted = requirements(args, lat, lon)
        handles = runtime.call("assign", requirements=wanted)
        drones = tuple(Drone(runtime, h["handle"]) for h in handles)
        return drones[0] if len(drones) == 1 else drones

    def revoke(*drones: Any) -> None:
        for d in drones:
            runtime.call("revoke", handle=drone_arg("revoke", d).handle)

    def replace(d: Any) -> Drone:
        d = drone_arg("replace", d)
        runtime.call("replace", handle=d.handle)
        return d

    # -- concurrency -------------------------------------------------------------------------------
    def run(*fns: Any) -> Any:
        if not fns:
            raise CommandParseError("run: give the functions to run (e.g. run(lambda: patrol(d)))")
        handles = tuple(runtime.start(fn) for fn in fns)
        return handles[0] if len(handles) == 1 else handles

    def wait(*things: Any) -> None:
        if not things:
            raise CommandParseError("wait: give subroutines (from run) or drones")
        for thing in things:
            if isinstance(thing, Handle):
                runtime.wait_for(thing)
            elif isinstance(thing, Drone):
                runtime.call("telemetry", handle=thing.handle)
            else:
                raise CommandParseError(
                    f"wait takes subroutines (from run) or drones, not {describe(thing)}; "
                    "use sleep(t) for a time"
                )

    def stop(*handles: Any) -> None:
        for h in handles:
            if not isinstance(h, Handle):
                raise CommandParseError(f"stop takes subroutines (from run), not {describe(h)}")
            h._sub.stop()

    def sleep(t: Any) -> None:
        seconds = to_seconds(t, "sleep")
        if seconds < 0:
            raise CommandParseError(f"sleep: the time must not be negative, not {seconds:g} s")
        runtime.sleep(seconds)

    def log(*parts: Any) -> None:
        runtime.log(" ".join(str(p) for p in parts))

    # -- plugins -----------------------------------------------------------------------------------
    def enable(name: Any, **params: Any) -> None:
        if not isinstance(name, str):
            raise CommandParseError(f"enable: the plugin's name must be text, not {describe(name)}")
        values = {k: v.value if isinstance(v, Quantity) else v for k, v in params.items()}
        for key, value in values.items():
            if not (is_number(value) or isinstance(value, str | bool)):
                raise CommandParseError(f"enable: parameter {key} must be a number, text or a boolean")
        runtime.call("enable", name=name, params=values)

    def disable(name: Any) -> None:
        if not isinstance(name, str):
            raise CommandParseError(f"disable: the plugin's name must be text, not {describe(name)}")
        runtime.call("disable", name=name)

    names: dict[str, Any] = {
        "arm": simple("arm", "arm"),
        "disarm": simple("disarm", "disarm"),
        "land": simple("land", "land"),
        "hold": simple("hold", "cancel"),
        "cancel": simple("cancel", "cancel"),
        "start_offboard": simple("start_offboard", "start_offboard"),
        "stop_offboard": simple("stop_offboard", "stop_offboard"),
        "takeoff": Verb("takeoff", takeoff, frozenset({"takeoff"})),
        "home": Verb("home", home, frozenset({"return"})),
        "move": Verb("move", move, frozenset({"move", "goto"})),
        "turn": Verb("turn", turn, frozenset({"turn"})),
        **{cmd: offboard_verb(cmd) for cmd in commands.OFFBOARD_SETPOINTS},
        "assign": assign,
        "revoke": revoke,
        "replace": replace,
        "run": run,
        "wait": wait,
        "stop": stop,
        "sleep": sleep,
        "log": log,
        "enable": enable,
        "disable": disable,
        "distance": distance,
        "bearing": bearing,
        "target": target,
        "point": point,
        "sensor": sensor,
        "ANY": ANY,
        "channel": Channel(runtime),
        "_print_": lambda _getattr=None: _Print(runtime),
        "_trace_": runtime.trace_hook(),
        **UNITS,
        **DIRECTIONS,
        **{name: SensorType(name) for name in COMMON_SENSORS},
    }
    return names
