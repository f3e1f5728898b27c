"""Ground-station settings of seed Table 4.8, read from ``FLEETDECK_*`` environment variables.

The seed's example file (Example 22: critical 0.15, low 0.30, timeout 15000 ms, temperature timeout
10000 ms, no return on critical battery) disagrees with its own Table 4.8; the defaults here are the
table's, because the table is the reference and the example is one deployment's overrides.

Parsing is strict, like healthchecks' ``envbool()``: a value the parser does not understand raises
:class:`SettingsError` naming the variable and the value instead of falling back to a default.
Unset or empty means "use the default". Framework-free: the Django settings wrap this.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

PREFIX = "FLEETDECK_"
#: ``FLEETDECK_SENSOR_TIMEOUT_<TYPE>_MS``: one variable per sensor type (seed
#: ``fleetman.sensor.<type>.timeout``); the type is lower-cased to match the sensor messages.
SENSOR_TIMEOUT_PATTERN = re.compile(r"^FLEETDECK_SENSOR_TIMEOUT_([A-Z][A-Z0-9_]{0,31})_MS$")

# ROS 2 name rules: a node name is one token; a topic is tokens joined by "/", optionally absolute.
_NODE_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_TOPIC_NAME = re.compile(r"^/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")
_TRUE = frozenset({"1", "true", "yes", "on"})
_FALSE = frozenset({"0", "false", "no", "off"})


class SettingsError(ValueError):
    """An environment variable holds a value the ground station cannot use."""

    def __init__(self, variable: str, value: str, expected: str):
        self.variable = variable
        self.value = value
        super().__init__(f"environment variable {variable}={value!r} is not {expected}")


@dataclass(frozen=True)
class FleetSettings:
    """Everything the bridge and the status updater need to know; defaults run on a laptop."""

    #: ROS 2 node name of the bridge (``fleetman.ros2.node``).
    node_name: str = "ground"
    #: Topics (``fleetman.ros2.topic.*``); relative names resolve to ``/cmd`` etc. in the root namespace.
    cmd_topic: str = "cmd"
    telem_topic: str = "telem"
    status_topic: str = "status"
    sensors_topic: str = "sensors"
    #: Not in Table 4.8: the agent's link-loss watchdog (issue 2) listens for the ground's heartbeat.
    heartbeat_topic: str = "ground_heartbeat"
    heartbeat_period_ms: int = 1000
    #: Battery fractions (0-1): at or below ``battery_critical`` the drone is in error and cannot be
    #: used; at or below ``battery_low`` the operator is warned.
    battery_critical: float = 0.05
    battery_low: float = 0.15
    #: Milliseconds without a message from the drone's agent before it is considered timed out.
    drone_timeout_ms: int = 5000
    #: Per sensor type timeouts in ms; a type that is absent (or 0) never times out.
    sensor_timeouts_ms: Mapping[str, int] = field(default_factory=lambda: MappingProxyType({}))
    #: Whether a drone reaching critical battery during a mission is sent home.
    return_on_critical_battery: bool = True
    #: Not in Table 4.8: messages stamped further than this from the ground clock are rejected
    #: (counted by the bridge); 0 disables the check, for fleets whose clocks are not synchronised.
    max_clock_skew_ms: int = 30_000
    #: Not in Table 4.8: how often the bridge runs the drone and sensor monitors (seed §4.2.7).
    monitor_period_ms: int = 500
    #: Not in Table 4.8: the most drones the ground station keeps. A message from a new drone
    #: beyond it is dropped (``dropped.<kind>.fleet_full``): anyone who can publish on the topics
    #: could otherwise register drones by the million and exhaust the bridge's memory and Redis.
    max_drones: int = 10_000

    def __post_init__(self) -> None:
        if not 0 <= self.battery_critical <= self.battery_low <= 1:
            raise ValueError(
                f"battery thresholds must satisfy 0 <= critical ({self.battery_critical}) "
                f"<= low ({self.battery_low}) <= 1"
            )
        # Freeze the mapping so a shared settings object cannot be changed behind the updater's back.
        object.__setattr__(self, "sensor_timeouts_ms", MappingProxyType(dict(self.sensor_timeouts_ms)))

    def sensor_timeout_ms(self, sensor_type: str) -> int:
        """Timeout of one sensor type; 0 means the sensor never times out."""
        return self.sensor_timeouts_ms.get(sensor_type, 0)

    @classmethod
    def from_environ(cls, environ: Mapping[str, str]) -> FleetSettings:
        """Build the settings from ``FLEETDECK_*`` variables; raises :class:`SettingsError`."""
        env = _Reader(environ)
        defaults = cls()
        timeouts = {
            match.group(1).lower(): env.integer(name, 0, minimum=0)
            for name in sorted(environ)
            if (match := SENSOR_TIMEOUT_PATTERN.match(name))
        }
        for name in environ:
            if name.startswith(f"{PREFIX}SENSOR_TIMEOUT_") and not SENSOR_TIMEOUT_PATTERN.match(name):
                raise SettingsError(name, environ[name], "named FLEETDECK_SENSOR_TIMEOUT_<TYPE>_MS")
        critical = env.fraction("FLEETDECK_BATTERY_CRITICAL", defaults.battery_critical)
        low = env.fraction("FLEETDECK_BATTERY_LOW", defaults.battery_low)
        if critical > low:
            raise SettingsError(
                "FLEETDECK_BATTERY_CRITICAL",
                str(critical),
                f"at most FLEETDECK_BATTERY_LOW ({low})",
            )
        return cls(
            node_name=env.name("FLEETDECK_ROS_NODE", defaults.node_name, _NODE_NAME, "a ROS 2 node name"),
            cmd_topic=env.topic("FLEETDECK_TOPIC_CMD", defaults.cmd_topic),
            telem_topic=env.topic("FLEETDECK_TOPIC_TELEM", defaults.telem_topic),
            status_topic=env.topic("FLEETDECK_TOPIC_STATUS", defaults.status_topic),
            sensors_topic=env.topic("FLEETDECK_TOPIC_SENSORS", defaults.sensors_topic),
            heartbeat_topic=env.topic("FLEETDECK_TOPIC_HEARTBEAT", defaults.heartbeat_topic),
            heartbeat_period_ms=env.integer(
                "FLEETDECK_HEARTBEAT_PERIOD_MS", defaults.heartbeat_period_ms, minimum=1
            ),
            battery_critical=critical,
            battery_low=low,
            drone_timeout_ms=env.integer("FLEETDECK_DRONE_TIMEOUT_MS", defaults.drone_timeout_ms, minimum=1),
            sensor_timeouts_ms=timeouts,
            return_on_critical_battery=env.boolean(
                "FLEETDECK_MISSION_RETURN_ON_CRITICAL_BATTERY", defaults.return_on_critical_battery
            ),
            max_clock_skew_ms=env.integer(
                "FLEETDECK_MAX_CLOCK_SKEW_MS", defaults.max_clock_skew_ms, minimum=0
            ),
            monitor_period_ms=env.integer(
                "FLEETDECK_MONITOR_PERIOD_MS", defaults.monitor_period_ms, minimum=1
            ),
            max_drones=env.integer("FLEETDECK_MAX_DRONES", defaults.max_drones, minimum=1),
        )


class _Reader:
    """The strict per-type parsers, bound to one environment."""

    def __init__(self, environ: Mapping[str, str]):
        self._environ = environ

    def _raw(self, name: str) -> str | None:
        value = self._environ.get(name)
        if value is None or value.strip() == "":
            return None
        return value.strip()

    def name(self, name: str, default: str, pattern: re.Pattern[str], expected: str) -> str:
        value = self._raw(name)
        if value is None:
            return default
        if not pattern.match(value):
            raise SettingsError(name, value, expected)
        return value

    def topic(self, name: str, default: str) -> str:
        return self.name(name, default, _TOPIC_NAME, "a ROS 2 topic name (letters, digits, _ and /)")

    def integer(self, name: str, default: int, *, minimum: int) -> int:
        value = self._raw(name)
        if value is None:
            return default
        try:
            number = int(value, 10)
        except ValueError:
            raise SettingsError(name, value, "an integer") from None
        if number < minimum:
            raise SettingsError(name, value, f"an integer of at least {minimum}")
        return number

    def fraction(self, name: str, default: float) -> float:
        value = self._raw(name)
        if value is None:
            return default
        try:
            number = float(value)
        except ValueError:
            raise SettingsError(name, value, "a number between 0 and 1") from None
        # NaN fails both comparisons, so it is refused here too.
        if not 0 <= number <= 1:
            raise SettingsError(name, value, "a number between 0 and 1")
        return number

    def boolean(self, name: str, default: bool) -> bool:
        value = self._raw(name)
        if value is None:
            return default
        if value.lower() in _TRUE:
            return True
        if value.lower() in _FALSE:
            return False
        raise SettingsError(name, value, "a boolean (use 1/true/yes/on or 0/false/no/off)")
