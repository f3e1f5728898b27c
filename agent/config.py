"""The drone agent's configuration (the keys of docs/agent.md), read from YAML.

A file may set any subset of the keys; the rest keep their defaults. Everything is
validated against :data:`CONFIG_SCHEMA` before the agent touches the flight controller, so a typo
("telemetryRate") or a dangerous value (a negative takeoff altitude) stops the agent at start with
one line naming the file and the key, instead of surfacing mid-flight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from jsonschema import Draft202012Validator

from agent.protocol.schemas import LINK_LOSS_ACTIONS
from agent.yamlfile import read_yaml

_TOPIC = {"type": "string", "pattern": r"^/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$"}

#: Connection strings accepted for ``port``: udp://[host][:port], tcp://host:port,
#: serial:///dev/device[:baud] (MAVSDK's URL forms).
PORT_PATTERN = (
    r"^(udp://[A-Za-z0-9_.-]*(:[0-9]{1,5})?"
    r"|tcp://[A-Za-z0-9_.-]+:[0-9]{1,5}"
    r"|serial://(/[A-Za-z0-9_.-]+)+(:[0-9]{3,7})?)$"
)

DEFAULTS: dict[str, Any] = {
    "port": "udp://:14540",
    "telemetryTopic": "/telem",
    "commandTopic": "/cmd",
    "statusTopic": "/status",
    "telemetryRateMs": 1000,
    "acceptanceRadius": 0.5,
    "takeoffAltitude": 15.0,
    "returnAltitude": 15.0,
    "maxSpeed": 5.0,
    "heartbeatTopic": "/ground_heartbeat",
    "sensorTopic": "/sensors",
    "linkLossTimeoutS": 15.0,
    "linkLossAction": "return",
    "connectTimeoutS": 10.0,
    "commandTtlMs": 5000,
    "clockToleranceMs": 2000,
    "keyFile": None,
    "groundKeyFile": None,
    "signatureWindowMs": 10000,
}

CONFIG_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {
        "port": {"type": "string", "pattern": PORT_PATTERN},
        "telemetryTopic": _TOPIC,
        "commandTopic": _TOPIC,
        "statusTopic": _TOPIC,
        "heartbeatTopic": _TOPIC,
        "sensorTopic": _TOPIC,
        # 10 ms (100 Hz) is far above what a ground station can use; one minute is the other end.
        "telemetryRateMs": {"type": "integer", "minimum": 10, "maximum": 60_000},
        "acceptanceRadius": {"type": "number", "exclusiveMinimum": 0, "maximum": 100},
        "takeoffAltitude": {"type": "number", "exclusiveMinimum": 0, "maximum": 1_000},
        "returnAltitude": {"type": "number", "minimum": 0, "maximum": 1_000},
        "maxSpeed": {"type": "number", "exclusiveMinimum": 0, "maximum": 50},
        # 0 disables the link-loss action.
        "linkLossTimeoutS": {"type": "number", "minimum": 0, "maximum": 3_600},
        "linkLossAction": {"enum": list(LINK_LOSS_ACTIONS)},
        "connectTimeoutS": {"type": "number", "exclusiveMinimum": 0, "maximum": 3_600},
        # A command older than commandTtlMs + clockToleranceMs by this drone's clock is refused
        # (agent/protocol/freshness.py); 0 disables the check (the ground's still applies).
        "commandTtlMs": {"type": "integer", "minimum": 0, "maximum": 600_000},
        "clockToleranceMs": {"type": "integer", "minimum": 0, "maximum": 600_000},
        # This drone's key file and the ground's public keys (agent/protocol/keystore.py); a
        # relative path is relative to the configuration file. Without both the agent cannot
        # sign nor verify, and does not start (docs/deployment.md).
        "keyFile": {"type": ["string", "null"], "minLength": 1},
        "groundKeyFile": {"type": ["string", "null"], "minLength": 1},
        # How far a message's signature stamp may be from this drone's clock (a recorded message
        # played back later is refused), ms.
        "signatureWindowMs": {"type": "integer", "minimum": 1000, "maximum": 600_000},
    },
    "additionalProperties": False,
}


class ConfigError(ValueError):
    """A configuration that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class AgentConfig:
    """The validated configuration, with units in the attribute names."""

    port: str
    telemetry_topic: str
    command_topic: str
    status_topic: str
    heartbeat_topic: str
    sensor_topic: str
    telemetry_rate_ms: int
    acceptance_radius_m: float
    takeoff_altitude_m: float
    return_altitude_m: float
    max_speed_mps: float
    link_loss_timeout_s: float
    link_loss_action: str
    connect_timeout_s: float
    command_ttl_ms: int
    clock_tolerance_ms: int
    key_file: Path | None = None
    ground_key_file: Path | None = None
    signature_window_ms: int = 10_000

    @classmethod
    def from_mapping(cls, values: dict[str, Any], base: Path | None = None) -> AgentConfig:
        """Build from wire-named keys (already validated and merged with the defaults); relative
        paths are taken relative to ``base``."""
        return cls(
            port=values["port"],
            telemetry_topic=values["telemetryTopic"],
            command_topic=values["commandTopic"],
            status_topic=values["statusTopic"],
            heartbeat_topic=values["heartbeatTopic"],
            sensor_topic=values["sensorTopic"],
            telemetry_rate_ms=int(values["telemetryRateMs"]),
            acceptance_radius_m=float(values["acceptanceRadius"]),
            takeoff_altitude_m=float(values["takeoffAltitude"]),
            return_altitude_m=float(values["returnAltitude"]),
            max_speed_mps=float(values["maxSpeed"]),
            link_loss_timeout_s=float(values["linkLossTimeoutS"]),
            link_loss_action=values["linkLossAction"],
            connect_timeout_s=float(values["connectTimeoutS"]),
            command_ttl_ms=int(values["commandTtlMs"]),
            clock_tolerance_ms=int(values["clockToleranceMs"]),
            key_file=_path(values["keyFile"], base),
            ground_key_file=_path(values["groundKeyFile"], base),
            signature_window_ms=int(values["signatureWindowMs"]),
        )


_VALIDATOR = Draft202012Validator(CONFIG_SCHEMA)


def _path(value: str | None, base: Path | None) -> Path | None:
    if value is None:
        return None
    path = Path(value)
    return path if base is None or path.is_absolute() else base / path


def validate_config(values: Any, source: str = "configuration", base: Path | None = None) -> AgentConfig:
    """Merge ``values`` over the defaults and validate; raises :class:`ConfigError`."""
    if values is None:
        values = {}
    if not isinstance(values, dict):
        raise ConfigError(f"{source}: must be a mapping of keys to values, not {type(values).__name__}")
    for key, value in values.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"{source}: key {key}: must be a finite number, not {value}")
    errors = sorted(_VALIDATOR.iter_errors(values), key=lambda e: [str(p) for p in e.absolute_path])
    if errors:
        error = errors[0]
        if error.validator == "additionalProperties":
            unknown = sorted(str(k) for k in set(error.instance) - set(CONFIG_SCHEMA["properties"]))
            raise ConfigError(
                f"{source}: unknown key {', '.join(unknown)} (known keys: {', '.join(DEFAULTS)})"
            )
        key = ".".join(str(p) for p in error.absolute_path) or "?"
        raise ConfigError(f"{source}: key {key}: {error.message}")
    return AgentConfig.from_mapping({**DEFAULTS, **values}, base)


def load_config(path: str | Path | None) -> AgentConfig:
    """Read a YAML file (or only the defaults when ``path`` is None)."""
    if path is None:
        return validate_config({})
    source = str(path)
    values = read_yaml(path, ConfigError)
    return validate_config(values, source, Path(path).resolve().parent)
