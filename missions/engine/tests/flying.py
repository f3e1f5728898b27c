"""A fleet that flies, for the engine's integration tests: the real bridge (``manage.py
fleet_bridge``) on its own Redis database and SQLite file, and for each drone the bundled simulator
(PX4 personality, sped up) with the real agent (``python -m agent``) on the bridge's topics.

The drones stand apart on an east-west line (``SPACING_M``), so "the closest drone" has one answer.
:meth:`FlyingFleet.reset` brings them all back to the ground, disarmed and free, between tests.
"""

from __future__ import annotations

import contextlib
import json
import signal
import sqlite3
import sys
import time
from pathlib import Path
from typing import Any

import redis
import yaml

from agent.sim.config import DEFAULT_ALT, DEFAULT_LAT, DEFAULT_LON
from fleet.client import BridgeTimeout, DroneView, FleetClient
from fleet.domain.errors import CommandNotAdmitted
from fleet.domain.events import CommandSource, SourceKind
from fleet.domain.settings import FleetSettings
from fleet.tests.support import BridgeProcess, migrate, unique_topics
from missions.dsl.geo import Coordinates
from tests.ros_probe import wait_until
from tests.support.fleet import Agent, ManagedProcess, Simulator
from tests.support.keys import agent_key_config

#: How much faster than real time the vehicles fly, unless a test module sets its own SPEEDUP.
SPEEDUP = 8.0
SPACING_M = 40.0
DRONE_TIMEOUT_MS = 4000
BRIDGE_ENV = {
    "FLEETDECK_DRONE_TIMEOUT_MS": str(DRONE_TIMEOUT_MS),
    "FLEETDECK_MONITOR_PERIOD_MS": "100",
    "FLEETDECK_HEARTBEAT_PERIOD_MS": "200",
    "FLEETDECK_TELEMETRY_HISTORY_INTERVAL_MS": "0",
    "FLEETDECK_SENSOR_TIMEOUT_TEMPERATURE_MS": "1500",
    "FLEETDECK_MISSION_END_HOOK": "",  # the bridge's default: missions read their end streams
}
OPERATOR = CommandSource(SourceKind.USER, "test operator")


def spawn(index: int) -> tuple[float, float]:
    here = Coordinates(DEFAULT_LAT, DEFAULT_LON, DEFAULT_ALT, heading=90).forward(index * SPACING_M)
    return here.lat, here.lon


class FlyingFleet:
    def __init__(self, redis_url: str, tmp: Path, count: int, speedup: float = SPEEDUP):
        self.redis_url = redis_url
        self.speedup = speedup
        self.redis = redis.Redis.from_url(redis_url, decode_responses=True)
        self.redis.flushdb()
        self.topics = unique_topics()
        database = tmp / "ground.sqlite3"
        migrate(f"sqlite:///{database}")
        self.database = database
        self.tmp = tmp
        self.sims: list[Simulator] = []
        self.agents: list[Agent] = []
        self.sensors: dict[str, ManagedProcess] = {}
        self.ids = [f"drone{i + 1:02d}" for i in range(count)]
        self.bridge = BridgeProcess(redis_url, f"sqlite:///{database}", self.topics, **BRIDGE_ENV)
        try:
            for index, drone_id in enumerate(self.ids):
                lat, lon = spawn(index)
                config = tmp / f"sim-{drone_id}.yml"
                vehicle = {"coords": {"lat": lat, "lon": lon}, "battery": {"reset_after_landing": True}}
                config.write_text(yaml.safe_dump([{"simulator": vehicle}]))
                sim = Simulator(["px4"], speedup=self.speedup, seed=index + 1, config=config)
                self.sims.append(sim)
                self.agents.append(Agent(drone_id, self._agent_config(sim), tmp))
            self.client = FleetClient(redis_url, settings=FleetSettings(drone_timeout_ms=DRONE_TIMEOUT_MS))
            self.wait_ready(self.ids, 120)
        except BaseException:
            self.stop()
            raise

    def _agent_config(self, sim: Simulator) -> dict[str, Any]:
        return {
            "port": sim.fc_url(),
            "telemetryRateMs": 200,
            "maxSpeed": 8,
            "takeoffAltitude": 3,
            "telemetryTopic": self.topics["telem"],
            "commandTopic": self.topics["cmd"],
            "statusTopic": self.topics["status"],
            "heartbeatTopic": self.topics["heartbeat"],
            "sensorTopic": self.topics["sensors"],
        }

    def sim(self, drone_id: str) -> Simulator:
        return self.sims[self.ids.index(drone_id)]

    def view(self, drone_id: str) -> DroneView:
        """The ground's view of ``drone_id``, which the bridge must know (the fleet's drones are)."""
        view = self.client.drone(drone_id)
        assert view is not None, f"the bridge does not know {drone_id}"
        return view

    def telemetry(self, drone_id: str) -> dict[str, Any]:
        """The latest telemetry of ``drone_id``, which must have sent some."""
        telemetry = self.view(drone_id).telemetry
        assert telemetry is not None, f"no telemetry from {drone_id} yet"
        return telemetry

    def attach_temperature(
        self,
        drone_id: str,
        *,
        environment_c: float = 21.5,
        heat_sources: list[dict[str, Any]] | None = None,
        rate_ms: int = 200,
    ) -> None:
        """The temperature sensor node (``python -m agent.sensors.temperature``) on ``drone_id``,
        reading ``environment_c`` away from the ``heat_sources`` (as its configuration file has
        them, docs/agent.md), until :meth:`detach_temperature`; returns once the ground lists it."""
        config = self.tmp / f"temperature-{drone_id}.yml"
        config.write_text(
            yaml.safe_dump(
                {
                    "droneId": drone_id,
                    "telemTopic": self.topics["telem"],
                    "sensorTopic": self.topics["sensors"],
                    "rate": rate_ms,
                    "environmentTemp": environment_c,
                    "heatSources": heat_sources or [],
                    "keyFile": agent_key_config(drone_id)["keyFile"],  # it signs with its drone's key
                }
            )
        )
        argv = [sys.executable, "-m", "agent.sensors.temperature", "-c", str(config)]
        self.sensors[drone_id] = ManagedProcess(f"temperature-{drone_id}", argv)
        wait_until(lambda: "temperature" in self.view(drone_id).drone.sensors, 60, "the sensor listed")

    def detach_temperature(self, drone_id: str) -> None:
        """Stop the sensor node; returns once the ground has dropped the sensor (its timeout)."""
        self.sensors.pop(drone_id).stop()
        wait_until(lambda: "temperature" not in self.view(drone_id).drone.sensors, 30, "the sensor lost")

    def stop_agent(self, drone_id: str) -> None:
        """Kill the drone's agent (SIGKILL: it says nothing more); :meth:`start_agent` brings it back."""
        self.agents[self.ids.index(drone_id)].stop(signal.SIGKILL)

    def start_agent(self, drone_id: str) -> None:
        index = self.ids.index(drone_id)
        self.agents[index] = Agent(drone_id, self._agent_config(self.sims[index]), self.tmp)

    def recorded(self, mission_id: str) -> list[tuple[str, dict[str, Any]]]:
        """Every telemetry message the ground recorded for ``mission_id`` (the bridge's history
        table, one row per message here): (drone id, message), in the order they were sent."""
        rows = self._history("WHERE mission_id = ? ORDER BY timestamp, id", mission_id)
        return [(drone_id, json.loads(data)) for drone_id, data in rows]

    def recorded_after(self, drone_id: str, at_ms: int) -> bool:
        """Whether the ground has recorded a message ``drone_id`` sent after ``at_ms`` (the history
        is written in order: everything before it is recorded too)."""
        rows = self._history("WHERE drone_id = ? ORDER BY timestamp DESC, id DESC LIMIT 1", drone_id)
        return bool(rows) and json.loads(rows[0][1])["timestamp"] > at_ms

    def _history(self, where: str, value: str) -> list[tuple[str, str]]:
        with contextlib.closing(sqlite3.connect(self.database, timeout=10)) as db:
            query = f"SELECT drone_id, data FROM fleet_telemetrysample {where}"
            return db.execute(query, (value,)).fetchall()

    def position(self, drone_id: str) -> tuple[float, float]:
        position = self.telemetry(drone_id)["position"]
        return position["lat"], position["lon"]

    def ready(self, drone_id: str) -> bool:
        view = self.client.drone(drone_id)
        if view is None or view.telemetry is None:
            return False
        telem = view.telemetry
        return (
            str(view.drone.state) == "ready"
            and view.drone.mission_id is None
            and telem.get("home") is not None
            and telem.get("armed") is False
            and telem.get("landed_state") == "on_ground"
            and (telem.get("gpsInfo") or {}).get("fixType") == "fix_3d"
        )

    def wait_ready(self, drone_ids: list[str], timeout_s: float = 90) -> None:
        wait_until(
            lambda: all(self.ready(d) for d in drone_ids), timeout_s, f"{drone_ids} ready on the ground"
        )

    def reset(self) -> None:
        """Every drone landed, disarmed, free, faults cleared: the state each test starts from."""
        for drone_id in list(self.sensors):
            self.detach_temperature(drone_id)
        for sim in self.sims:
            for fault in ("gps_loss", "rc_takeover", "link_loss"):
                sim.fault(0, fault=fault, clear=True)
            for check in ("accel", "gps"):
                sim.fault(0, fault="health_fail", check=check, clear=True)
            sim.fault(0, fault="battery_drop", fraction=1.0)
        wait_until(lambda: all([self._settle(d) for d in self.ids]), 150, f"{self.ids} ready on the ground")

    def _settle(self, drone_id: str) -> bool:
        """One step towards ready: free it, land it if it flies; whether it is ready. A drone
        just out of a fault may refuse for a moment (still manual, still in error): try again."""
        if self.ready(drone_id):
            return True
        view = self.client.drone(drone_id)
        if view is None:
            return False
        with contextlib.suppress(CommandNotAdmitted, BridgeTimeout):
            if view.drone.mission_id is not None:
                self.client.release_mission(drone_id, view.drone.mission_id)
            telem = view.telemetry or {}
            flying = telem.get("armed") and telem.get("landed_state") != "on_ground"
            landing = view.drone.current_command is not None and view.drone.current_command.cmd == "land"
            if flying and not landing:
                self.client.send_command(drone_id, {"mode": "action", "cmd": "land"}, OPERATOR)
        time.sleep(0.5)
        return False

    def outputs(self) -> str:
        procs = [self.bridge, *self.agents, *self.sims, *self.sensors.values()]
        return "".join(f"----- {p.name} -----\n{p.output()[-4000:]}\n" for p in procs)

    def stop(self) -> None:
        for proc in [*self.sensors.values(), *self.agents, *self.sims]:
            proc.stop()
        self.bridge.stop()
        self.redis.flushdb()
        self.redis.close()
