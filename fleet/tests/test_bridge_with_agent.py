"""End to end with the real agent and simulator: the first validation flight's start
(docs/reference.md) through the fleet client
(REST-free): a takeoff refused while disarmed, then arm and takeoff, via the bridge."""

from __future__ import annotations

from pathlib import Path

import pytest
import redis

from fleet.client import DroneView, FleetClient
from fleet.domain.drone import DroneState
from fleet.domain.events import CommandSource, SourceKind
from fleet.domain.settings import FleetSettings
from fleet.tests.support import BridgeProcess, db_rows, wait_for, wait_record
from tests.support.fleet import Agent, Simulator

DRONE = "drone01"
OPERATOR = CommandSource(SourceKind.USER, "operator")


@pytest.mark.parametrize("autopilot", ["px4"])
def test_arm_and_takeoff_through_the_fleet_client_with_the_real_agent(  # noqa: PLR0917
    autopilot: str,
    tmp_path: Path,
    bridge: BridgeProcess,
    bridge_redis_url: str,
    rdb: redis.Redis,
    topics: dict[str, str],
    bridge_db: Path,
) -> None:
    sim = Simulator([autopilot], speedup=4.0)
    agent = None
    try:
        config = {
            "port": sim.fc_url(),
            "telemetryRateMs": 200,
            "takeoffAltitude": 3,
            "telemetryTopic": topics["telem"],
            "commandTopic": topics["cmd"],
            "statusTopic": topics["status"],
            "heartbeatTopic": topics["heartbeat"],
            "sensorTopic": topics["sensors"],
        }
        agent = Agent(DRONE, config, tmp_path)
        client = FleetClient(bridge_redis_url, settings=FleetSettings())

        def ready_with_home() -> DroneView | None:
            view = client.drone(DRONE)
            if view is None or view.drone.state != DroneState.READY:
                return None
            return view if (view.telemetry or {}).get("home") is not None else None

        view = wait_for(ready_with_home, 90, "the drone ready with a home position, through the client")
        assert view.telemetry["gpsInfo"]["fixType"] in ("fix_3d", "fix_dgps")

        _, refused = client.send_and_wait(DRONE, {"mode": "action", "cmd": "takeoff"}, OPERATOR, "end", 20)
        assert refused is not None, "no status for the takeoff"
        assert (refused["state"], refused["reason"], refused["terminal"]) == ("failure", "disarmed", True)
        assert sim.truth()["armed"] is False

        _, armed = client.send_and_wait(DRONE, {"mode": "action", "cmd": "arm"}, OPERATOR, "end", 20)
        assert armed is not None and armed["state"] == "success"

        cmd_id, started = client.send_and_wait(
            DRONE, {"mode": "action", "cmd": "takeoff"}, OPERATOR, "start", 20
        )
        assert started is not None and started["state"] == "start"
        rec = wait_record(
            rdb, DRONE, lambda r: r["currentCommand"] is not None, "the takeoff as current command"
        )
        assert rec["state"] == "active"
        assert rec["currentCommand"]["description"] == "Takeoff with altitude 3.0m"
        wait_record(rdb, DRONE, lambda r: r["state"] == "hold", "hovering after the takeoff", 90)
        assert sim.truth()["relative_alt"] == pytest.approx(3.0, abs=0.5)

        lines = [
            text
            for (text,) in db_rows(
                bridge_db, "SELECT text FROM fleet_eventlog WHERE drone_id = ? ORDER BY id", DRONE
            )
        ]
        assert any(t.startswith("Sent takeoff") and t.endswith("(by user operator)") for t in lines), lines
        assert any(t.startswith("Failure on takeoff") and "disarmed" in t for t in lines), lines
        assert any(t.startswith("Finish takeoff") for t in lines), lines
        assert cmd_id == started["cmdId"]
    except BaseException:
        for proc in (agent, sim, bridge):
            if proc is not None:
                print(f"----- {proc.name} -----\n{proc.output()[-4000:]}")
        raise
    finally:
        if agent is not None:
            agent.stop()
        sim.stop()
