"""Ground-station settings (docs/configuration.md, fleet), read from ``FLEETDECK_*`` variables.

Parsing is strict (``fleet.domain.env``): a value the parser does not understand raises
:class:`SettingsError` naming the variable and the value instead of falling back to a default.
Unset or empty means "use the default". Framework-free: the Django settings wrap this.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from fleet.domain.env import SettingsError, env_bool, env_fraction, env_int, env_matching

PREFIX = "FLEETDECK_"
#: How far the clocks of the ground's own processes may disagree (the web process that stamps a
#: command, the bridge that checks its age): one host, or hosts synchronised by NTP.
GROUND_CLOCK_TOLERANCE_MS = 500
#: ``FLEETDECK_SENSOR_TIMEOUT_<TYPE>_MS``: one variable per sensor type; the type is lower-cased to
#: match the sensor messages.
SENSOR_TIMEOUT_PATTERN = re.compile(r"^FLEETDECK_SENSOR_TIMEOUT_([A-Z][A-Z0-9_]{0,31})_MS$")

# ROS 2 name rules: a node name is one token; a topic is tokens joined by "/", optionally absolute.
_NODE_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_TOPIC_NAME = re.compile(r"^/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")


@dataclass(frozen=True)
class FleetSettings:
    """Everything the bridge and the status updater need to know; defaults run on a laptop."""

    #: ROS 2 node name of the bridge.
    node_name: str = "ground"
    #: Topics; relative names resolve to ``/cmd`` etc. in the root namespace.
    cmd_topic: str = "cmd"
    telem_topic: str = "telem"
    status_topic: str = "status"
    sensors_topic: str = "sensors"
    #: The agent's link-loss watchdog listens for the ground's heartbeat.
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
    #: Messages stamped further than this from the ground clock are rejected
    #: (counted by the bridge); 0 disables the check, for fleets whose clocks are not synchronised.
    max_clock_skew_ms: int = 30_000
    #: How long a command is valid after the ground accepted it. The bridge does
    #: not publish an older one (a command queued while it was down is not replayed when it comes
    #: back): it fails it with reason ``expired`` (agent/protocol/freshness.py).
    command_ttl_ms: int = 5_000
    #: How often the bridge runs the drone and sensor monitors.
    monitor_period_ms: int = 500
    #: The most drones the ground station keeps. A message from a new drone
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
        defaults = cls()
        timeouts = {
            match.group(1).lower(): env_int(name, 0, environ, minimum=0)
            for name in sorted(environ)
            if (match := SENSOR_TIMEOUT_PATTERN.match(name))
        }
        for name in environ:
            if name.startswith(f"{PREFIX}SENSOR_TIMEOUT_") and not SENSOR_TIMEOUT_PATTERN.match(name):
                raise SettingsError(name, environ[name], "named FLEETDECK_SENSOR_TIMEOUT_<TYPE>_MS")
        critical = env_fraction("FLEETDECK_BATTERY_CRITICAL", defaults.battery_critical, environ)
        low = env_fraction("FLEETDECK_BATTERY_LOW", defaults.battery_low, environ)
        if critical > low:
            raise SettingsError(
                "FLEETDECK_BATTERY_CRITICAL",
                str(critical),
                f"at most FLEETDECK_BATTERY_LOW ({low})",
            )
        return cls(
            node_name=env_matching(
                "FLEETDECK_ROS_NODE", defaults.node_name, _NODE_NAME, "a ROS 2 node name", environ
            ),
            cmd_topic=_topic("FLEETDECK_TOPIC_CMD", defaults.cmd_topic, environ),
            telem_topic=_topic("FLEETDECK_TOPIC_TELEM", defaults.telem_topic, environ),
            status_topic=_topic("FLEETDECK_TOPIC_STATUS", defaults.status_topic, environ),
            sensors_topic=_topic("FLEETDECK_TOPIC_SENSORS", defaults.sensors_topic, environ),
            heartbeat_topic=_topic("FLEETDECK_TOPIC_HEARTBEAT", defaults.heartbeat_topic, environ),
            heartbeat_period_ms=env_int(
                "FLEETDECK_HEARTBEAT_PERIOD_MS", defaults.heartbeat_period_ms, environ, minimum=1
            ),
            battery_critical=critical,
            battery_low=low,
            drone_timeout_ms=env_int(
                "FLEETDECK_DRONE_TIMEOUT_MS", defaults.drone_timeout_ms, environ, minimum=1
            ),
            sensor_timeouts_ms=timeouts,
            return_on_critical_battery=env_bool(
                "FLEETDECK_MISSION_RETURN_ON_CRITICAL_BATTERY", defaults.return_on_critical_battery, environ
            ),
            max_clock_skew_ms=env_int(
                "FLEETDECK_MAX_CLOCK_SKEW_MS", defaults.max_clock_skew_ms, environ, minimum=0
            ),
            command_ttl_ms=env_int("FLEETDECK_COMMAND_TTL_MS", defaults.command_ttl_ms, environ, minimum=100),
            monitor_period_ms=env_int(
                "FLEETDECK_MONITOR_PERIOD_MS", defaults.monitor_period_ms, environ, minimum=1
            ),
            max_drones=env_int("FLEETDECK_MAX_DRONES", defaults.max_drones, environ, minimum=1),
        )


def _topic(name: str, default: str, environ: Mapping[str, str]) -> str:
    return env_matching(name, default, _TOPIC_NAME, "a ROS 2 topic name (letters, digits, _ and /)", environ)
