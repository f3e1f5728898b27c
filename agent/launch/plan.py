"""What the launcher will start, computed from a fleet file (docs/simulator.md) or ``-n N``.

Pure logic, no processes: the fleet file is validated here -- the ``simulator`` part with the
simulator's own parser, the ``fleetman`` part with the agent's -- so a typo is reported before
anything starts, with the file and the key path. Each agent's ``port`` is assigned from the
simulator's port convention (PX4: UDP ``udp_base + i``; ArduPilot: TCP ``tcp_base + 10 i``), which
is why a fleet file must not set it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from agent.config import ConfigError as AgentConfigError
from agent.config import validate_config
from agent.geo import destination
from agent.protocol.keystore import Keystore
from agent.protocol.schemas import DRONE_ID_PATTERN
from agent.sim.config import AUTOPILOTS, default_spawn, parse_vehicle
from agent.sim.config import ConfigError as SimConfigError
from agent.yamlfile import read_yaml

#: MAVLink system ids run 1-254, one per vehicle.
MAX_VEHICLES = 254
DEFAULT_UDP_BASE = 14540
DEFAULT_TCP_BASE = 5760
TCP_STEP = 10

#: The default heat source of ``--sensor``: a 60 °C spot 20 m north-east of the spawn, 30 m wide,
#: so that a short flight from the spawn crosses it.
SENSOR_HEAT_OFFSET_M = 20.0
SENSOR_HEAT_RADIUS_M = 30.0
SENSOR_HEAT_TEMP_C = 60.0
SENSOR_ENVIRONMENT_C = 20.0
SENSOR_RATE_MS = 200


class LaunchError(ValueError):
    """The fleet cannot be launched as described; the message names the file and the key."""


@dataclass(frozen=True)
class DronePlan:
    """One simulated vehicle and the agent that flies it."""

    index: int
    drone_id: str
    autopilot: str
    lat: float
    lon: float
    alt: float
    #: The agent's ``port``: where it reaches this vehicle's flight controller.
    fc_port: str
    #: The agent's configuration file content (fleetman keys without ``id``, plus ``port``).
    agent_config: dict[str, Any]
    #: This vehicle's entry for the simulator's fleet file (coordinates and autopilot resolved).
    simulator: dict[str, Any]
    telemetry_topic: str
    sensor_topic: str


@dataclass(frozen=True)
class FleetPlan:
    drones: tuple[DronePlan, ...]
    udp_base: int
    tcp_base: int
    warnings: tuple[str, ...] = field(default=())


def drone_id_for(index: int, count: int) -> str:
    """``drone01``, ``drone02`` ... (three digits from 100 drones up)."""
    return f"drone{index + 1:0{max(2, len(str(count)))}d}"


def fc_port(autopilot: str, index: int, udp_base: int, tcp_base: int) -> str:
    """The agent's connection string to vehicle ``index`` under each autopilot's SITL convention."""
    if autopilot == "ardupilot":
        return f"tcp://127.0.0.1:{tcp_base + TCP_STEP * index}"
    return f"udp://127.0.0.1:{udp_base + index}"


def _check_ports(count: int, udp_base: int, tcp_base: int) -> None:
    if not 1 <= count <= MAX_VEHICLES:
        raise LaunchError(f"the fleet must have between 1 and {MAX_VEHICLES} vehicles, not {count}")
    if not 1024 <= udp_base <= 65535 - (count - 1):
        raise LaunchError(
            f"--udp-base {udp_base}: ports {udp_base}..{udp_base + count - 1} must be in 1024..65535"
        )
    last_tcp = tcp_base + TCP_STEP * (count - 1)
    if not 1024 <= tcp_base <= last_tcp <= 65535:
        raise LaunchError(f"--tcp-base {tcp_base}: ports {tcp_base}..{last_tcp} must be in 1024..65535")


def _drone(
    index: int,
    drone_id: str,
    simulator_raw: dict[str, Any],
    fleetman: dict[str, Any],
    *,
    source: str,
    default_autopilot: str,
    udp_base: int,
    tcp_base: int,
) -> DronePlan:
    key = f"[{index}].simulator"
    try:
        vehicle = parse_vehicle(simulator_raw, key, index, default_autopilot)
    except SimConfigError as exc:
        raise LaunchError(f"{source}: {exc}") from None
    port = fc_port(vehicle.autopilot, index, udp_base, tcp_base)
    agent_config = {**fleetman, "port": port}
    try:
        validated = validate_config(agent_config, f"{source}: [{index}].fleetman")
    except AgentConfigError as exc:
        raise LaunchError(str(exc)) from None
    simulator = {k: v for k, v in simulator_raw.items() if k != "showGUI"}
    simulator["coords"] = {"lat": vehicle.lat, "lon": vehicle.lon, "alt": vehicle.alt}
    simulator["autopilot"] = vehicle.autopilot
    return DronePlan(
        index=index,
        drone_id=drone_id,
        autopilot=vehicle.autopilot,
        lat=vehicle.lat,
        lon=vehicle.lon,
        alt=vehicle.alt,
        fc_port=port,
        agent_config=agent_config,
        simulator=simulator,
        telemetry_topic=validated.telemetry_topic,
        sensor_topic=validated.sensor_topic,
    )


def plan_from_entries(
    entries: Any,
    source: str = "fleet file",
    default_autopilot: str = "px4",
    udp_base: int = DEFAULT_UDP_BASE,
    tcp_base: int = DEFAULT_TCP_BASE,
) -> FleetPlan:
    """Validate a parsed fleet file: a list of ``{simulator: {...}, fleetman: {id, ...}}``.

    ``fleetman`` may be omitted (the drone gets the next default id and the agent's defaults) and
    ``simulator`` too (default spawn and ``default_autopilot``)."""
    if default_autopilot not in AUTOPILOTS:
        raise LaunchError(f"--autopilot must be one of {', '.join(AUTOPILOTS)}, not {default_autopilot!r}")
    if not isinstance(entries, list) or not entries:
        raise LaunchError(f"{source}: must be a non-empty list of {{simulator: ..., fleetman: ...}} entries")
    _check_ports(len(entries), udp_base, tcp_base)
    drones: list[DronePlan] = []
    warnings: list[str] = []
    seen: dict[str, int] = {}
    for index, entry in enumerate(entries):
        if not isinstance(entry, dict):
            raise LaunchError(f"{source}: [{index}]: must be a mapping with simulator and fleetman")
        unknown = sorted(str(k) for k in entry if k not in ("simulator", "fleetman"))
        if unknown:
            raise LaunchError(f"{source}: [{index}].{unknown[0]}: unknown key (allowed: fleetman, simulator)")
        simulator_raw = entry.get("simulator") or {}
        fleetman_raw = entry.get("fleetman") or {}
        for part, value in (("simulator", simulator_raw), ("fleetman", fleetman_raw)):
            if not isinstance(value, dict):
                raise LaunchError(
                    f"{source}: [{index}].{part}: must be a mapping, not {type(value).__name__}"
                )
        fleetman = dict(fleetman_raw)
        drone_id = fleetman.pop("id", drone_id_for(index, len(entries)))
        if not isinstance(drone_id, str) or not re.match(DRONE_ID_PATTERN, drone_id):
            raise LaunchError(
                f"{source}: [{index}].fleetman.id: {drone_id!r} is not a drone id "
                "(1-64 letters, digits, '_', '.' or '-')"
            )
        if drone_id in seen:
            raise LaunchError(
                f"{source}: [{index}].fleetman.id: {drone_id} is already used by entry [{seen[drone_id]}]"
            )
        seen[drone_id] = index
        if "port" in fleetman:
            raise LaunchError(
                f"{source}: [{index}].fleetman.port: set automatically by the launcher; remove it"
            )
        if "showGUI" in simulator_raw:
            warnings.append(
                f"{source}: [{index}].simulator.showGUI is ignored: the bundled simulator has no GUI"
            )
        drones.append(
            _drone(
                index,
                drone_id,
                simulator_raw,
                fleetman,
                source=source,
                default_autopilot=default_autopilot,
                udp_base=udp_base,
                tcp_base=tcp_base,
            )
        )
    return FleetPlan(tuple(drones), udp_base, tcp_base, tuple(warnings))


def plan_from_file(path: str | Path, **options: Any) -> FleetPlan:
    """Read and validate a fleet YAML file; see :func:`plan_from_entries` for ``options``."""
    source = str(path)
    entries = read_yaml(path, LaunchError)
    return plan_from_entries(entries, source, **options)


def plan_default(
    count: int,
    default_autopilot: str = "px4",
    udp_base: int = DEFAULT_UDP_BASE,
    tcp_base: int = DEFAULT_TCP_BASE,
) -> FleetPlan:
    """``-n N``: N drones a few metres apart near the default spawn, agent defaults."""
    _check_ports(count, udp_base, tcp_base)
    entries = []
    for index in range(count):
        lat, lon, alt = default_spawn(index)
        entries.append({"simulator": {"coords": {"lat": lat, "lon": lon, "alt": alt}}})
    return plan_from_entries(entries, "-n", default_autopilot, udp_base, tcp_base)


def sensor_config(drone: DronePlan) -> dict[str, Any]:
    """The ``--sensor`` temperature sensor of a drone (``agent.sensors.config`` keys), with one heat source
    near its spawn so that readings change when it flies."""
    lat, lon = destination(drone.lat, drone.lon, 45.0, SENSOR_HEAT_OFFSET_M)
    return {
        "droneId": drone.drone_id,
        "telemTopic": drone.telemetry_topic,
        "sensorTopic": drone.sensor_topic,
        "rate": SENSOR_RATE_MS,
        "environmentTemp": SENSOR_ENVIRONMENT_C,
        "heatSources": [
            {
                "coords": {"lat": round(lat, 7), "lon": round(lon, 7)},
                "radius": SENSOR_HEAT_RADIUS_M,
                "temp": SENSOR_HEAT_TEMP_C,
            }
        ],
    }


@dataclass(frozen=True)
class WrittenConfigs:
    simulator: Path
    agents: dict[str, Path]
    sensors: dict[str, Path]


def write_configs(plan: FleetPlan, workdir: Path, sensors: bool, keystore: Keystore) -> WrittenConfigs:
    """Write the simulator's fleet file, one agent file per drone and, when asked, one sensor file;
    a drone whose fleet entry names no ``keyFile`` gets its key from ``keystore`` (created there
    when it has none yet), and every agent the ground's public keys."""
    workdir.mkdir(parents=True, exist_ok=True)
    keystore.ensure_ground_key()
    simulator = workdir / "simulator.yml"
    simulator.write_text(yaml.safe_dump([{"simulator": d.simulator} for d in plan.drones], sort_keys=False))
    agents: dict[str, Path] = {}
    sensor_files: dict[str, Path] = {}
    for drone in plan.drones:
        agent_config = dict(drone.agent_config)
        if "keyFile" not in agent_config:
            keystore.ensure_drone_key(drone.drone_id)
            agent_config["keyFile"] = str(keystore.drone_key(drone.drone_id))
        agent_config.setdefault("groundKeyFile", str(keystore.ground_pub))
        agents[drone.drone_id] = workdir / f"{drone.drone_id}.agent.yml"
        agents[drone.drone_id].write_text(yaml.safe_dump(agent_config, sort_keys=False))
        if sensors:
            sensor = {**sensor_config(drone), "keyFile": agent_config["keyFile"]}
            sensor_files[drone.drone_id] = workdir / f"{drone.drone_id}.sensor.yml"
            sensor_files[drone.drone_id].write_text(yaml.safe_dump(sensor, sort_keys=False))
    return WrittenConfigs(simulator, agents, sensor_files)
