"""Simulator configuration: the schema, its defaults and a strict parser.

A bad value raises :class:`ConfigError` naming the key path (``[1].simulator.battery.floor_fraction``)
so ``python -m agent.sim`` can exit 2 with one line instead of a traceback. The fleet file (docs/simulator.md)
is a list of ``{simulator: {...}, fleetman: {...}}``; only ``simulator`` is read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from agent.yamlfile import read_yaml

AUTOPILOTS = ("px4", "ardupilot")
FAULT_TYPES = (
    "battery_drop",
    "gps_loss",
    "link_loss",
    "reboot",
    "rc_takeover",
    "health_fail",
    "wind",
)
HEALTH_CHECKS = ("gyro", "accel", "mag", "baro", "gps", "battery", "rc", "ekf", "motors")

#: Default spawn (near Instituto de Telecomunicações, Aveiro).
DEFAULT_LAT = 40.633490
DEFAULT_LON = -8.660815
DEFAULT_ALT = 8.2
#: Spacing of the default spawn grid (10 vehicles a row).
SPAWN_SPACING_M = 3.0
#: Longest boot readiness delay a vehicle may be given (sim seconds).
MAX_READY_AFTER_S = 600.0


class ConfigError(ValueError):
    """A configuration value is wrong; the message starts with the key path."""


@dataclass(frozen=True)
class BatteryConfig:
    """Linear drain while armed (jMAVSim style) plus an optional drain per metre flown."""

    #: Seconds armed to drain from 100 % to 0 % (jMAVSim default: 60).
    full_drain_s: float = 1200.0
    #: The level never drops below this fraction while draining (jMAVSim default: 0.51).
    floor_fraction: float = 0.0
    #: Fraction drained per metre travelled (0.0002 drains 20 % over a kilometre).
    drain_per_m: float = 0.0
    #: Back to ``start_fraction`` once landed and disarmed, as jMAVSim does.
    reset_after_landing: bool = False
    start_fraction: float = 1.0
    cells: int = 4


#: ``battery: {preset: jmavsim}`` gives jMAVSim's stock behaviour.
BATTERY_PRESETS = {
    "jmavsim": BatteryConfig(full_drain_s=60.0, floor_fraction=0.51, reset_after_landing=True),
    "seed_mission": BatteryConfig(full_drain_s=180.0, floor_fraction=0.38, reset_after_landing=True),
}


@dataclass(frozen=True)
class FaultSpec:
    """One fault: ``type`` plus its parameters; ``at_s`` is sim seconds after start (config faults)."""

    type: str
    at_s: float = 0.0
    params: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class VehicleConfig:
    autopilot: str = "px4"
    lat: float = DEFAULT_LAT
    lon: float = DEFAULT_LON
    alt: float = DEFAULT_ALT
    sysid: int | None = None
    battery: BatteryConfig = field(default_factory=BatteryConfig)
    faults: tuple[FaultSpec, ...] = ()
    wind_speed_mps: float = 0.0
    wind_direction_deg: float = 0.0
    #: Overrides of the personality's parameters (e.g. ``MIS_TAKEOFF_ALT``).
    params: dict[str, float] = field(default_factory=dict)
    #: Sim seconds after boot before the estimator has a position and arming can pass; None is
    #: the personality's firmware-like default (PX4 35 s, ArduPilot 40 s).
    ready_after_s: float | None = None


@dataclass(frozen=True)
class SimConfig:
    vehicles: tuple[VehicleConfig, ...] = (VehicleConfig(),)
    speedup: float = 1.0
    seed: int = 0
    udp_base: int = 14540
    tcp_base: int = 5760
    control_port: int = 0
    bind: str = "127.0.0.1"
    #: Where the UDP stream is sent (the companion computer).
    udp_host: str = "127.0.0.1"
    #: Fixed physics step in simulated seconds.
    step_s: float = 0.02


# --- small strict parsers -------------------------------------------------------------------------


def _number(value: Any, key: str, lo: float | None = None, hi: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"{key}: must be a number, got {value!r}")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise ConfigError(f"{key}: must be in [{lo}, {hi}], got {value!r}")
    return float(value)


def _int(value: Any, key: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ConfigError(f"{key}: must be an integer in [{lo}, {hi}], got {value!r}")
    return value


def _mapping(value: Any, key: str, allowed: set[str]) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigError(f"{key}: must be a mapping, got {type(value).__name__}")
    for k in value:
        if k not in allowed:
            raise ConfigError(f"{key}.{k}: unknown key (allowed: {', '.join(sorted(allowed))})")
    return value


def parse_battery(raw: Any, key: str) -> BatteryConfig:
    fields = {f for f in BatteryConfig.__dataclass_fields__} | {"preset"}
    data = _mapping(raw, key, fields)
    base = BatteryConfig()
    if "preset" in data:
        preset = data["preset"]
        if preset not in BATTERY_PRESETS:
            raise ConfigError(f"{key}.preset: must be one of {', '.join(BATTERY_PRESETS)}, got {preset!r}")
        base = BATTERY_PRESETS[preset]
    out: dict[str, Any] = {}
    for k, v in data.items():
        sub = f"{key}.{k}"
        if k == "preset":
            continue
        if k == "full_drain_s":
            out[k] = _number(v, sub, 1e-3)
        elif k in ("floor_fraction", "start_fraction") or k == "drain_per_m":
            out[k] = _number(v, sub, 0.0, 1.0)
        elif k == "reset_after_landing":
            if not isinstance(v, bool):
                raise ConfigError(f"{sub}: must be true or false, got {v!r}")
            out[k] = v
        elif k == "cells":
            out[k] = _int(v, sub, 1, 14)
    return replace(base, **out)


def parse_fault(raw: Any, key: str, need_at: bool) -> FaultSpec:
    """Validate one fault (from the fleet file or the control socket)."""
    if not isinstance(raw, dict):
        raise ConfigError(f"{key}: must be a mapping, got {type(raw).__name__}")
    ftype = raw.get("type", raw.get("fault"))
    if ftype not in FAULT_TYPES:
        raise ConfigError(f"{key}.type: must be one of {', '.join(FAULT_TYPES)}, got {ftype!r}")
    at_s = 0.0
    if "at_s" in raw:
        at_s = _number(raw["at_s"], f"{key}.at_s", 0.0)
    elif need_at:
        raise ConfigError(f"{key}.at_s: required (sim seconds after start)")
    params = {k: v for k, v in raw.items() if k not in ("type", "fault", "at_s", "vehicle")}
    allowed = {
        "battery_drop": {"fraction"},
        "gps_loss": {"duration_s", "clear"},
        "link_loss": {"duration_s", "clear"},
        "reboot": {"force"},
        "rc_takeover": {"duration_s", "clear"},
        "health_fail": {"check", "duration_s", "clear"},
        "wind": {"speed_mps", "direction_deg"},
    }[ftype]
    for k in params:
        if k not in allowed:
            raise ConfigError(f"{key}.{k}: unknown key for {ftype} (allowed: {', '.join(sorted(allowed))})")
    clear = params.get("clear", False)
    if not isinstance(clear, bool):
        raise ConfigError(f"{key}.clear: must be true or false, got {clear!r}")
    if "duration_s" in params:
        params["duration_s"] = _number(params["duration_s"], f"{key}.duration_s", 0.0)
    if ftype == "battery_drop":
        if "fraction" not in params:
            raise ConfigError(f"{key}.fraction: required for battery_drop (0..1)")
        params["fraction"] = _number(params["fraction"], f"{key}.fraction", 0.0, 1.0)
    elif ftype in ("gps_loss", "link_loss") and not clear and "duration_s" not in params:
        raise ConfigError(f"{key}.duration_s: required for {ftype}")
    elif ftype == "health_fail":
        check = params.get("check")
        if check not in HEALTH_CHECKS:
            raise ConfigError(f"{key}.check: must be one of {', '.join(HEALTH_CHECKS)}, got {check!r}")
    elif ftype == "wind":
        params["speed_mps"] = _number(params.get("speed_mps"), f"{key}.speed_mps", 0.0, 50.0)
        params["direction_deg"] = _number(params.get("direction_deg", 0.0), f"{key}.direction_deg", -360, 360)
    elif ftype == "reboot" and not isinstance(params.get("force", False), bool):
        raise ConfigError(f"{key}.force: must be true or false, got {params['force']!r}")
    return FaultSpec(type=ftype, at_s=at_s, params=params)


def parse_vehicle(raw: Any, key: str, index: int, default_autopilot: str) -> VehicleConfig:
    allowed = {
        "showGUI",
        "coords",
        "autopilot",
        "battery",
        "faults",
        "wind",
        "params",
        "sysid",
        "ready_after_s",
    }
    data = _mapping(raw, key, allowed)
    lat, lon, alt = default_spawn(index)
    if "coords" in data:
        coords = _mapping(data["coords"], f"{key}.coords", {"lat", "lon", "alt"})
        lat = _number(coords.get("lat", lat), f"{key}.coords.lat", -90.0, 90.0)
        lon = _number(coords.get("lon", lon), f"{key}.coords.lon", -180.0, 180.0)
        alt = _number(coords.get("alt", alt), f"{key}.coords.alt", -500.0, 9000.0)
    autopilot = data.get("autopilot", default_autopilot)
    if autopilot not in AUTOPILOTS:
        raise ConfigError(f"{key}.autopilot: must be one of {', '.join(AUTOPILOTS)}, got {autopilot!r}")
    faults_raw = data.get("faults") or []
    if not isinstance(faults_raw, list):
        raise ConfigError(f"{key}.faults: must be a list")
    faults = tuple(parse_fault(f, f"{key}.faults[{i}]", need_at=True) for i, f in enumerate(faults_raw))
    wind = _mapping(data.get("wind"), f"{key}.wind", {"speed_mps", "direction_deg"})
    params = _mapping(data.get("params"), f"{key}.params", set(data.get("params") or {}))
    for k, v in params.items():
        _number(v, f"{key}.params.{k}")
    sysid = data.get("sysid")
    if sysid is not None:
        sysid = _int(sysid, f"{key}.sysid", 1, 254)
    ready_after_s = data.get("ready_after_s")
    if ready_after_s is not None:
        ready_after_s = parse_ready_after(ready_after_s, f"{key}.ready_after_s")
    return VehicleConfig(
        autopilot=autopilot,
        lat=lat,
        lon=lon,
        alt=alt,
        sysid=sysid,
        battery=parse_battery(data.get("battery"), f"{key}.battery"),
        faults=faults,
        wind_speed_mps=_number(wind.get("speed_mps", 0.0), f"{key}.wind.speed_mps", 0.0, 50.0),
        wind_direction_deg=_number(wind.get("direction_deg", 0.0), f"{key}.wind.direction_deg", -360, 360),
        params={k: float(v) for k, v in params.items()},
        ready_after_s=ready_after_s,
    )


def parse_ready_after(value: Any, key: str) -> float:
    """A boot readiness delay in sim seconds, 0..600."""
    return _number(value, key, 0.0, MAX_READY_AFTER_S)


def default_spawn(index: int, lat: float = DEFAULT_LAT, lon: float = DEFAULT_LON, alt: float = DEFAULT_ALT):
    """Vehicle ``index`` on a grid a few metres apart, 10 a row, east then north of the origin."""
    north = (index // 10) * SPAWN_SPACING_M
    east = (index % 10) * SPAWN_SPACING_M
    dlat = math.degrees(north / 6378137.0)
    dlon = math.degrees(east / (6378137.0 * math.cos(math.radians(lat))))
    return lat + dlat, lon + dlon, alt


def load_fleet(path: str | Path, default_autopilot: str = "px4") -> tuple[VehicleConfig, ...]:
    """Read the ``simulator`` part of every entry of a fleet file (docs/simulator.md)."""
    p = Path(path)
    raw = read_yaml(p, ConfigError)
    if not isinstance(raw, list) or not raw:
        raise ConfigError(f"{p}: must be a non-empty list of {{simulator: ..., fleetman: ...}} entries")
    vehicles = []
    for i, entry in enumerate(raw):
        if not isinstance(entry, dict):
            raise ConfigError(f"{p}: [{i}]: must be a mapping")
        for k in entry:
            if k not in ("simulator", "fleetman"):
                raise ConfigError(f"{p}: [{i}].{k}: unknown key (allowed: fleetman, simulator)")
        try:
            vehicles.append(parse_vehicle(entry.get("simulator"), f"[{i}].simulator", i, default_autopilot))
        except ConfigError as exc:
            raise ConfigError(f"{p}: {exc}") from None
    return tuple(vehicles)


def default_fleet(
    n: int,
    autopilot: str = "px4",
    lat: float | None = None,
    lon: float | None = None,
    alt: float | None = None,
    *,
    ready_after_s: float | None = None,
) -> tuple[VehicleConfig, ...]:
    """``n`` vehicles on the default grid, optionally around another origin and with another boot
    readiness delay (``None``: the personality's)."""
    origin = (
        lat if lat is not None else DEFAULT_LAT,
        lon if lon is not None else DEFAULT_LON,
        alt if alt is not None else DEFAULT_ALT,
    )
    out = []
    for i in range(n):
        vlat, vlon, valt = default_spawn(i, *origin)
        out.append(
            VehicleConfig(autopilot=autopilot, lat=vlat, lon=vlon, alt=valt, ready_after_s=ready_after_s)
        )
    return tuple(out)
