"""The drone a mission holds, as mission code sees it: live data, never a stale copy.

``d = assign(ANY)`` gives a :class:`Drone`: a handle the supervisor resolves to the drone the mission
holds now (after ``replace(d)`` the same ``d`` is the replacement). Each attribute read asks the
supervisor for the drone's latest data: ``id``, ``state``, ``armed``, ``cmd`` (with ``cmd.target``),
``position`` (``lat``, ``lon``, ``alt`` above mean sea level, ``relative_alt`` above home), ``home``,
``battery`` (fraction 0-1), ``heading``, ``speed``, ``sensor.<type>``. One read is one consistent
snapshot: ``p = d.position`` then ``p.lat``, ``p.lon`` come from the same telemetry message.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from missions.dsl.errors import MissionFailure
from missions.dsl.geo import Coordinates, Locatable
from missions.dsl.link import Link
from missions.dsl.units import Angle, Distance, Speed


class Verb:
    """A mission verb (``move``, ``home`` …): callable, and comparable with a drone's current
    command (``d.cmd == move`` is true while ``d`` moves, by ``move`` or to a place)."""

    __slots__ = ("_fn", "_wire", "name")

    def __init__(self, name: str, fn: Callable[..., Any], wire: frozenset[str]):
        self.name, self._fn, self._wire = name, fn, wire

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self._fn(*args, **kwargs)

    def matches(self, wire_cmd: str | None) -> bool:
        return wire_cmd in self._wire

    def __repr__(self) -> str:
        return f"<verb {self.name}>"


def _coordinates(data: dict[str, Any] | None, heading: float | None = None) -> Coordinates | None:
    if not data:
        return None
    return Coordinates(
        data["lat"],
        data["lon"],
        data.get("alt"),
        heading=heading or 0.0,
        relative_alt=data.get("relative_alt"),
    )


class CurrentCommand(Locatable):
    """What a drone executes now: ``name`` (the wire command: ``move``, ``goto``, ``takeoff`` …, or
    None when idle, which is falsy), ``description``, and ``target`` (the coordinates of a move, the
    altitude of a takeoff, else None)."""

    __slots__ = ("_data", "_drone")

    def __init__(self, drone: str, data: dict[str, Any] | None):
        self._drone, self._data = drone, data or {}

    @property
    def name(self) -> str | None:
        return self._data.get("name")

    @property
    def description(self) -> str | None:
        return self._data.get("description")

    # The DSL's name for a command's destination: a property here, the method target(dist, angle)
    # on every other place (a command's place is its target, see _locate).
    @property
    def target(self) -> Coordinates | Distance | None:  # type: ignore[override]
        params = self._data.get("params") or {}
        if self.name in ("goto", "move") and "lat" in params and "lon" in params:
            return Coordinates(params["lat"], params["lon"], params.get("alt"))
        if self.name == "takeoff" and params.get("alt") is not None:
            return Distance(params["alt"])
        return None

    def _locate(self) -> Coordinates:
        target = self.target
        if not isinstance(target, Coordinates):
            what = self.name or "no command"
            raise MissionFailure(
                f"{self._drone}'s current command ({what}) has no target place", cause="cmd_parse"
            )
        return target

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Verb):
            return other.matches(self.name)
        if other is None or isinstance(other, str):
            return self.name == other
        return NotImplemented

    def __hash__(self) -> int:
        return hash(self.name)

    def __bool__(self) -> bool:
        return self.name is not None

    def __repr__(self) -> str:
        return f"<command {self.name or 'none'}>"


class Sensors:
    """The latest reading of each sensor the drone carries: ``d.sensor.temperature``;
    ``"temperature" in d.sensor``. Reading a sensor the drone does not report fails the mission
    with cause ``sensor``."""

    __slots__ = ("_drone", "_values")

    def __init__(self, drone: str, values: dict[str, Any]):
        self._drone, self._values = drone, values

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        if name not in self._values:
            have = ", ".join(sorted(self._values)) or "none"
            raise MissionFailure(
                f"{self._drone} has no {name} reading (sensor lost or never attached; it reports: {have})",
                cause="sensor",
            )
        return self._values[name]

    def __contains__(self, name: object) -> bool:
        return name in self._values

    def __repr__(self) -> str:
        return f"<sensors {', '.join(sorted(self._values)) or 'none'}>"


class Drone(Locatable):
    __slots__ = ("_handle", "_link")

    def __init__(self, link: Link, handle: int):
        self._link, self._handle = link, handle

    @property
    def handle(self) -> int:
        """The mission's number for this drone (stays the same across ``replace``)."""
        return self._handle

    def _data(self) -> dict[str, Any]:
        return self._link.call("drone", handle=self._handle)

    @property
    def id(self) -> str:
        return self._data()["id"]

    @property
    def state(self) -> str:
        return self._data()["state"]

    @property
    def armed(self) -> bool:
        return bool(self._data()["armed"])

    @property
    def cmd(self) -> CurrentCommand:
        data = self._data()
        return CurrentCommand(data["id"], data.get("cmd"))

    @property
    def position(self) -> Coordinates | None:
        data = self._data()
        return _coordinates(data.get("position"), data.get("heading"))

    @property
    def home(self) -> Coordinates | None:
        return _coordinates(self._data().get("home"))

    @property
    def battery(self) -> float | None:
        return self._data().get("battery")

    @property
    def heading(self) -> Angle | None:
        heading = self._data().get("heading")
        return None if heading is None else Angle(heading)

    @property
    def speed(self) -> Speed | None:
        speed = self._data().get("speed")
        return None if speed is None else Speed(speed)

    @property
    def sensor(self) -> Sensors:
        data = self._data()
        return Sensors(data["id"], data.get("sensors") or {})

    def _locate(self) -> Coordinates:
        data = self._data()
        position = _coordinates(data.get("position"), data.get("heading"))
        if position is None:
            raise MissionFailure(f"{data['id']} has sent no position yet", cause="cmd_parse")
        return position

    def __repr__(self) -> str:
        return f"<drone #{self._handle}>"
