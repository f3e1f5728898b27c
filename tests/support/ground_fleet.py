"""A simulated fleet on a ground station's topics: one simulator process with a vehicle per
drone (a few metres apart) and one ``python -m agent`` per drone, as ``./fleetdeck run`` starts
them; agents can be killed and restarted to make a drone time out."""

from __future__ import annotations

import signal
from pathlib import Path
from typing import Any

from tests.support.fleet import Agent, Simulator
from tests.support.ground import GroundStation


class GroundFleet:
    def __init__(self, ground: GroundStation, tmp: Path, drone_ids: list[str], speedup: float = 4.0):
        self.tmp = tmp
        self.ids = list(drone_ids)
        self.sim = Simulator(["px4"] * len(drone_ids), speedup=speedup)
        topics = ground.topics
        self.agents: dict[str, Agent | None] = {}
        self.configs = {
            drone_id: {
                "port": self.sim.fc_url(index),
                "telemetryRateMs": 200,
                "maxSpeed": 5,
                "takeoffAltitude": 3,
                "telemetryTopic": topics["telem"],
                "commandTopic": topics["cmd"],
                "statusTopic": topics["status"],
                "heartbeatTopic": topics["heartbeat"],
                "sensorTopic": topics["sensors"],
            }
            for index, drone_id in enumerate(drone_ids)
        }
        try:
            for drone_id in drone_ids:
                self.start_agent(drone_id)
        except BaseException:
            self.stop()
            raise

    def start_agent(self, drone_id: str) -> None:
        self.agents[drone_id] = Agent(drone_id, self.configs[drone_id], self.tmp)

    def kill_agent(self, drone_id: str) -> None:
        """The agent dies at once, as on a crash: the ground times the drone out."""
        agent = self.agents.get(drone_id)
        if agent is not None:
            agent.stop(signal.SIGKILL)
            self.agents[drone_id] = None

    def truth(self, drone_id: str) -> dict[str, Any]:
        """The simulator's true state of the drone's vehicle."""
        return self.sim.truth(self.ids.index(drone_id))

    def outputs(self) -> str:
        procs = [*[a for a in self.agents.values() if a is not None], self.sim]
        return "".join(f"----- {p.name} -----\n{p.output()[-4000:]}\n" for p in procs)

    def stop(self) -> None:
        for agent in self.agents.values():
            if agent is not None:
                agent.stop()
        self.sim.stop()
