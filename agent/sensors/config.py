"""Configuration of the temperature sensor, validated against a schema.

Keys are camelCase like the agent's (``droneId``, ``telemTopic``, ``sensorTopic``, ``rate`` in ms,
``environmentTemp``, ``heatSources``); only ``droneId`` is required. A bad file stops the sensor at
start with one line naming the file and the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from jsonschema import Draft202012Validator

from agent.protocol.schemas import DRONE_ID_PATTERN, LATITUDE, LONGITUDE
from agent.sensors.heat import HeatSource
from agent.yamlfile import read_yaml

_TOPIC = {"type": "string", "pattern": r"^/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$"}
#: Plausible air and fire temperatures in °C: beyond them the file is surely a typo.
_TEMPERATURE = {"type": "number", "minimum": -100, "maximum": 2_000}

DEFAULTS: dict[str, Any] = {
    "telemTopic": "/telem",
    "sensorTopic": "/sensors",
    "rate": 200,
    "environmentTemp": 20.0,
    "heatSources": [],
    "keyFile": None,
}

CONFIG_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {
        "droneId": {"type": "string", "pattern": DRONE_ID_PATTERN},
        "telemTopic": _TOPIC,
        "sensorTopic": _TOPIC,
        "rate": {"type": "integer", "minimum": 10, "maximum": 60_000},
        "environmentTemp": _TEMPERATURE,
        # The drone's key file (agent/protocol/keystore.py), relative to this file: the sensor
        # signs its readings with it and checks the drone's telemetry against it.
        "keyFile": {"type": ["string", "null"], "minLength": 1},
        "heatSources": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "coords": {
                        "type": "object",
                        "properties": {"lat": LATITUDE, "lon": LONGITUDE},
                        "required": ["lat", "lon"],
                        "additionalProperties": False,
                    },
                    "radius": {"type": "number", "exclusiveMinimum": 0, "maximum": 100_000},
                    "temp": _TEMPERATURE,
                },
                "required": ["coords", "radius", "temp"],
                "additionalProperties": False,
            },
        },
    },
    "required": ["droneId"],
    "additionalProperties": False,
}

_VALIDATOR = Draft202012Validator(CONFIG_SCHEMA)


class SensorConfigError(ValueError):
    """A configuration the sensor cannot use; the message names the file and the key."""


@dataclass(frozen=True)
class SensorConfig:
    """The validated configuration, units in the attribute names."""

    drone_id: str
    telem_topic: str
    sensor_topic: str
    rate_ms: int
    environment_c: float
    heat_sources: tuple[HeatSource, ...]
    key_file: Path | None = None


def _check_finite(value: Any, path: str, source: str) -> None:
    if isinstance(value, float) and not math.isfinite(value):
        raise SensorConfigError(f"{source}: key {path}: must be a finite number, not {value}")
    if isinstance(value, dict):
        for key, item in value.items():
            _check_finite(item, f"{path}.{key}" if path else str(key), source)
    elif isinstance(value, list):
        for i, item in enumerate(value):
            _check_finite(item, f"{path}.{i}", source)


def validate_sensor_config(
    values: Any, source: str = "configuration", base: Path | None = None
) -> SensorConfig:
    """Merge ``values`` over the defaults and validate; raises :class:`SensorConfigError`."""
    if not isinstance(values, dict):
        raise SensorConfigError(f"{source}: must be a mapping of keys to values, not {type(values).__name__}")
    _check_finite(values, "", source)
    errors = sorted(_VALIDATOR.iter_errors(values), key=lambda e: [str(p) for p in e.absolute_path])
    if errors:
        error = errors[0]
        where = ".".join(str(p) for p in error.absolute_path)
        if error.validator == "additionalProperties":
            unknown = ", ".join(sorted(str(k) for k in set(error.instance) - set(error.schema["properties"])))
            prefix = f"{where}." if where else ""
            raise SensorConfigError(f"{source}: unknown key {prefix}{unknown}")
        if error.validator == "required":
            missing = error.message.split("'")[1]
            key = f"{where}.{missing}" if where else missing
            raise SensorConfigError(f"{source}: key {key} is required")
        raise SensorConfigError(f"{source}: key {where or '?'}: {error.message}")
    merged = {**DEFAULTS, **values}
    return SensorConfig(
        drone_id=merged["droneId"],
        telem_topic=merged["telemTopic"],
        sensor_topic=merged["sensorTopic"],
        rate_ms=int(merged["rate"]),
        environment_c=float(merged["environmentTemp"]),
        heat_sources=tuple(
            HeatSource(
                lat_deg=float(s["coords"]["lat"]),
                lon_deg=float(s["coords"]["lon"]),
                radius_m=float(s["radius"]),
                temp_c=float(s["temp"]),
            )
            for s in merged["heatSources"]
        ),
        key_file=None if merged["keyFile"] is None else (base or Path()) / merged["keyFile"],
    )


def load_sensor_config(path: str | Path) -> SensorConfig:
    """Read and validate a YAML file."""
    source = str(path)
    values = read_yaml(path, SensorConfigError)
    return validate_sensor_config(values, source, Path(path).resolve().parent)
