"""The ground station end to end: the validation flights (docs/reference.md) and the fleet monitors
through the REST API and the websocket, with every piece real.

One module-wide ground station (:class:`tests.support.ground.GroundStation`: ``manage.py
fleet_bridge`` and daphne on one migrated SQLite file and one Redis database of the run's private
Redis), and one drone: the simulator at 4x and ``python -m agent drone01`` on the ground's topics.
Requests go over HTTP to daphne with API tokens made by ``manage.py create_operator``, so the API
answers from the Redis state and the event log the bridge wrote. Each test starts from the drone
ready on the ground and leaves it so.
"""

from __future__ import annotations

import re
import signal
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import redis
import yaml

from agent.protocol.schemas import COMMAND_MODES
from tests.ros_probe import wait_until
from tests.support.fleet import Agent, ManagedProcess, Simulator, distance_m
from tests.support.ground import Api, GroundStation, LiveSocket, log_texts
from tests.support.keys import agent_key_config

DRONE = "drone01"
#: Redis database of this module (the bridge tests use 7, the websocket tests 5, the API tests 0).
REDIS_DB = 8
DRONE_TIMEOUT_MS = 2000
SENSOR_TIMEOUT_MS = 1000
BRIDGE_ENV = {
    "FLEETDECK_DRONE_TIMEOUT_MS": str(DRONE_TIMEOUT_MS),
    "FLEETDECK_SENSOR_TIMEOUT_TEMPERATURE_MS": str(SENSOR_TIMEOUT_MS),
    "FLEETDECK_MONITOR_PERIOD_MS": "100",
    "FLEETDECK_HEARTBEAT_PERIOD_MS": "200",
}
#: The return of the first validation flight lasts longer than the default cap of ``?timeout=``.
WEB_ENV = {"FLEETDECK_CMD_WAIT_MAX_S": "180"}
OPERATOR, VIEWER = "e2e-operator", "e2e-viewer"
#: How close the simulator's vehicle ends to a move's target (the agent's acceptance radius is 0.5 m).
ACCEPTANCE_M = 0.5
MOVE_TARGET = re.compile(r"Start move to (-?[0-9.]+), (-?[0-9.]+) at (-?[0-9.]+)m")


def command(cmd: str, **params: Any) -> dict[str, Any]:
    return {"mode": COMMAND_MODES[cmd], "cmd": cmd, **params}


class DroneSide:
    """The simulated vehicle and its agent on the ground station's topics; the agent restarts."""

    def __init__(self, ground: GroundStation, tmp: Path):
        self.tmp = tmp
        self.sim = Simulator(["px4"], speedup=4.0)
        topics = ground.topics
        self.config = {
            "port": self.sim.fc_url(),
            "telemetryRateMs": 200,
            "maxSpeed": 5,
            "takeoffAltitude": 3,
            "telemetryTopic": topics["telem"],
            "commandTopic": topics["cmd"],
            "statusTopic": topics["status"],
            "heartbeatTopic": topics["heartbeat"],
            "sensorTopic": topics["sensors"],
        }
        self.agent: Agent | None = None
        self.start_agent()

    def start_agent(self) -> None:
        self.agent = Agent(DRONE, self.config, self.tmp)

    def outputs(self) -> str:
        return "".join(
            f"----- {proc.name} -----\n{proc.output()[-6000:]}\n" for proc in (self.agent, self.sim) if proc
        )

    def stop(self) -> None:
        if self.agent is not None:
            self.agent.stop()
        self.sim.stop()


@pytest.fixture(scope="module")
def ground(redis_url: str, tmp_path_factory: pytest.TempPathFactory) -> Iterator[GroundStation]:
    url = redis_url.rsplit("/", 1)[0] + f"/{REDIS_DB}"
    client = redis.Redis.from_url(url)
    client.flushdb()
    station = GroundStation(url, tmp_path_factory.mktemp("ground"), BRIDGE_ENV, WEB_ENV)
    yield station
    station.stop()
    client.flushdb()
    client.close()


@pytest.fixture(scope="module")
def tokens(ground: GroundStation) -> dict[str, str]:
    return {"operator": ground.user(OPERATOR, "operator"), "viewer": ground.user(VIEWER, "viewer")}


@pytest.fixture(scope="module")
def operator(ground: GroundStation, tokens: dict[str, str]) -> Api:
    return ground.api(tokens["operator"])


@pytest.fixture(scope="module")
def viewer(ground: GroundStation, tokens: dict[str, str]) -> Api:
    return ground.api(tokens["viewer"])


@pytest.fixture(scope="module")
def drone_side(ground: GroundStation, tmp_path_factory: pytest.TempPathFactory) -> Iterator[DroneSide]:
    side = DroneSide(ground, tmp_path_factory.mktemp("drone"))
    yield side
    side.stop()


@pytest.fixture
def drone(ground: GroundStation, drone_side: DroneSide, viewer: Api) -> Iterator[DroneSide]:
    """The drone, ready on the ground as the API shows it; the processes' logs follow each test
    (pytest shows them when it fails)."""
    try:
        wait_ready(viewer, 90)
        yield drone_side
    finally:
        print(ground.outputs() + drone_side.outputs())


def wait_drone(api: Api, predicate: Any, what: str, timeout_s: float) -> dict[str, Any]:
    """Poll ``GET /api/drones/drone01`` until ``predicate(body)``; fails with the last body."""
    last: list[dict[str, Any]] = []

    def check() -> dict[str, Any] | None:
        reply = api.request("GET", f"/api/drones/{DRONE}")
        if reply.status != 200:
            return None
        last[:] = [reply.json()]
        return last[0] if predicate(last[0]) else None

    try:
        return wait_until(check, timeout_s, what, interval_s=0.1)
    except AssertionError as exc:
        raise AssertionError(f"{exc}; last GET /api/drones/{DRONE}: {last}") from None


def wait_ready(api: Api, timeout_s: float = 30) -> dict[str, Any]:
    def ready(body: dict[str, Any]) -> bool:
        telem = body.get("telem") or {}
        return (
            body["info"]["state"] == "ready"
            and telem.get("home") is not None
            and telem.get("armed") is False
            and telem.get("landed_state") == "on_ground"
        )

    return wait_drone(api, ready, "drone01 ready on the ground with a home position", timeout_s)


def new_log_texts(api: Api, before: int, last: str, timeout_s: float = 10) -> list[str]:
    """The drone's log texts after the first ``before`` lines, once ``last`` is among them (the
    bridge writes the log in batches)."""

    def check() -> list[str] | None:
        texts = log_texts(api.log_lines(DRONE), DRONE)[before:]
        return texts if any(t.startswith(last) for t in texts) else None

    try:
        return wait_until(check, timeout_s, f"the log line {last!r}")
    except AssertionError as exc:
        raise AssertionError(f"{exc}; log so far {log_texts(api.log_lines(DRONE), DRONE)[before:]}") from None


def in_order(texts: list[str], expected: list[str]) -> list[str]:
    """``expected`` (prefixes) must appear in ``texts`` in this order; returns the matched lines."""
    matched, rest = [], iter(texts)
    for want in expected:
        line = next((t for t in rest if t.startswith(want)), None)
        assert line is not None, f"{want!r} missing (or out of order) in the log:\n" + "\n".join(texts)
        matched.append(line)
    return matched


def assert_api_position_is_truth(api: Api, sim: Simulator, tolerance_m: float = 1.0) -> dict[str, Any]:
    """The position the API serves (the bridge's latest telemetry) is where the vehicle really is."""
    truth = sim.truth()

    def close(body: dict[str, Any]) -> bool:
        pos = (body.get("telem") or {}).get("position") or {}
        if "lat" not in pos:
            return False
        horizontal = distance_m(pos["lat"], pos["lon"], truth["lat"], truth["lon"])
        return horizontal <= tolerance_m and abs(pos["alt"] - truth["alt_amsl"]) <= tolerance_m

    wait_drone(api, close, f"the API's position within {tolerance_m} m of the truth {truth}", 5)
    return truth


# -- the first validation flight -------------------------------------------------------------------


def test_the_first_validation_flight_through_the_rest_api(
    drone: DroneSide, operator: Api, viewer: Api
) -> None:
    sim = drone.sim
    before = len(log_texts(viewer.log_lines(DRONE), DRONE))
    home = sim.truth()

    refused = viewer.cmd(DRONE, command("arm"))
    assert refused.status == 403, refused  # a viewer reads, never commands
    failure = operator.status(DRONE, command("takeoff"), "end")
    assert (failure["state"], failure["reason"], failure["terminal"]) == ("failure", "disarmed", True)
    assert sim.truth()["armed"] is False

    assert operator.status(DRONE, command("arm"), "end")["state"] == "success"
    takeoff = operator.status(DRONE, command("takeoff"), "end", 30)
    assert takeoff["state"] == "finish", takeoff
    wait_drone(viewer, lambda b: b["info"]["state"] == "hold", "hovering after the takeoff", 10)
    assert sim.truth()["relative_alt"] == pytest.approx(3.0, abs=ACCEPTANCE_M)
    assert_api_position_is_truth(viewer, sim)

    def fly(**params: float) -> dict[str, Any]:
        seen = len(log_texts(viewer.log_lines(DRONE), DRONE))
        finish = operator.status(DRONE, command("move", **params), "end", 60)
        assert finish["state"] == "finish", finish
        # The agent reports the move's target, which the log shows (docs/reference.md).
        texts = new_log_texts(viewer, seen, "Finish move to ")
        start = next((m for t in texts if (m := MOVE_TARGET.fullmatch(t))), None)
        assert start is not None, f"no 'Start move to <target>' line in {texts}"
        target = {"lat": float(start[1]), "lon": float(start[2]), "alt": float(start[3])}
        assert f"Finish move to {start[1]}, {start[2]} at {start[3]}m" in texts, texts
        truth = assert_api_position_is_truth(viewer, sim)
        horizontal = distance_m(truth["lat"], truth["lon"], target["lat"], target["lon"])
        off = (horizontal**2 + (truth["alt_amsl"] - target["alt"]) ** 2) ** 0.5
        assert off <= ACCEPTANCE_M + 0.1, (truth, target)  # + the log's rounding
        return truth

    first = fly(y=10)
    assert distance_m(home["lat"], home["lon"], first["lat"], first["lon"]) == pytest.approx(10, abs=1)
    second = fly(x=20, z=3)
    assert distance_m(first["lat"], first["lon"], second["lat"], second["lon"]) == pytest.approx(20, abs=1)
    assert second["alt_amsl"] - first["alt_amsl"] == pytest.approx(3, abs=ACCEPTANCE_M)

    turn = operator.status(DRONE, command("turn", deg=180), "end", 60)
    assert turn["state"] == "finish", turn
    assert (sim.truth()["heading"] - second["heading"]) % 360 == pytest.approx(180, abs=3)

    third = fly(x=20, z=3)
    # Facing the other way, "right" is where it came from: back above the first waypoint, 3 m higher.
    # Each move is relative to where the drone really was: the first and the second arrival each
    # ended within ACCEPTANCE_M of their targets, and the drone hovered through the turn meanwhile.
    back = distance_m(first["lat"], first["lon"], third["lat"], third["lon"])
    assert back == pytest.approx(0, abs=2 * ACCEPTANCE_M + 0.25)
    assert third["alt_amsl"] - second["alt_amsl"] == pytest.approx(3, abs=ACCEPTANCE_M)

    home_again = operator.status(DRONE, command("return", alt=15), "end", 180)
    assert home_again["state"] == "finish", home_again
    landed = sim.truth()
    assert distance_m(home["lat"], home["lon"], landed["lat"], landed["lon"]) <= 1.0
    assert landed["relative_alt"] == pytest.approx(0, abs=0.3)

    texts = new_log_texts(viewer, before, "Finish return to launch")
    in_order(
        texts,
        [
            "Failure on takeoff: disarmed",
            "Success on arm",
            "Start takeoff with altitude 3.0m",
            "Finish takeoff",
            "Start return to launch with altitude 15.0m",
            "Finish return to launch",
        ],
    )
    sent = [t for t in texts if t.startswith("Sent ")]
    assert [t.split()[1] for t in sent] == [
        "takeoff", "arm", "takeoff", "move", "move", "turn", "move", "return"
    ], sent  # fmt: skip
    assert all(t.endswith(f"(by token {OPERATOR})") for t in sent), sent


# -- the second validation flight's cancel ---------------------------------------------------------


def test_a_cancel_through_the_api_cancels_the_landing_and_the_drone_holds(
    drone: DroneSide, operator: Api, viewer: Api
) -> None:
    sim = drone.sim
    before = len(log_texts(viewer.log_lines(DRONE), DRONE))
    assert operator.status(DRONE, command("arm"), "end")["state"] == "success"
    started = operator.status(DRONE, command("takeoff", alt=10), "start")
    assert (started["state"], started["altitude"]) == ("start", pytest.approx(10.0))
    climbing = viewer.drone(DRONE)["info"]  # a 10 m climb lasts a few seconds, even at 4x
    assert climbing["state"] == "active"
    assert climbing["currentCommand"]["description"] == "Takeoff with altitude 10.0m"
    assert climbing["currentCommand"]["cmdId"] == started["cmdId"]
    wait_drone(viewer, lambda b: b["info"]["state"] == "hold", "hovering after the takeoff", 60)
    assert sim.truth()["relative_alt"] == pytest.approx(10, abs=ACCEPTANCE_M)

    # The landing's last status, awaited by a request of its own while the cancel goes out.
    landing: dict[str, Any] = {}
    waiter = threading.Thread(
        target=lambda: landing.update(reply=operator.cmd(DRONE, command("land"), "end", 30)), daemon=True
    )
    waiter.start()
    wait_drone(
        viewer,
        lambda b: (b["info"]["currentCommand"] or {}).get("cmd") == "land",
        "the landing as the current command",
        10,
    )
    wait_until(lambda: sim.truth()["relative_alt"] < 9.0, 30, "the descent to begin")
    cancel = operator.status(DRONE, command("cancel"), "end")
    assert cancel["state"] == "success", cancel
    waiter.join(35)
    assert "reply" in landing, "POST land?wait=end did not answer within 35 s"
    reply = landing["reply"]
    assert reply.status == 200, reply
    assert (reply.json()["status"]["state"], reply.json()["status"]["terminal"]) == ("cancel", True), reply

    held = wait_drone(viewer, lambda b: b["info"]["state"] == "hold", "state hold after the cancel", 10)
    assert held["info"]["currentCommand"] is None
    altitude = sim.truth()["relative_alt"]
    assert 3 < altitude < 9.5
    time.sleep(1.0)  # it really holds: 1 s (4 s simulated) later it is still there
    assert sim.truth()["relative_alt"] == pytest.approx(altitude, abs=0.3)
    in_order(
        new_log_texts(viewer, before, "Success on cancel"),
        [
            "Success on arm",
            "Start takeoff with altitude 10.0m",
            "Finish takeoff",
            "Start land",
            "Cancel land",
            "Success on cancel",
        ],
    )

    assert operator.status(DRONE, command("land"), "end", 60)["state"] == "finish"
    wait_until(lambda: sim.truth()["armed"] is False, 15, "the automatic disarm after landing")


# -- battery thresholds ----------------------------------------------------------------------------


def test_low_then_critical_battery_warns_then_blocks_every_command_but_return(
    drone: DroneSide, operator: Api, viewer: Api
) -> None:
    sim = drone.sim
    before = len(log_texts(viewer.log_lines(DRONE), DRONE))
    try:
        sim.fault(fault="battery_drop", fraction=0.10)
        low = wait_drone(viewer, lambda b: "low_battery" in b["info"]["warns"], "the low-battery warning", 10)
        assert low["info"]["state"] == "ready"
        assert low["info"]["errors"] == []
        assert low["telem"]["battery"]["remaining_percent"] == pytest.approx(0.10, abs=0.01)

        sim.fault(fault="battery_drop", fraction=0.03)
        critical = wait_drone(viewer, lambda b: b["info"]["state"] == "error", "state error", 10)
        assert critical["info"]["errors"] == ["critical_battery"]

        refused = operator.cmd(DRONE, command("arm"))
        assert refused.status == 409, refused
        assert refused.json()["code"] == "drone_error_state"
        assert refused.json()["errors"] == ["critical_battery"]
        accepted = operator.cmd(DRONE, command("return"))
        assert accepted.status == 200, accepted
        assert set(accepted.json()) == {"cmdId"}
        in_order(
            new_log_texts(viewer, before, "Sent return to launch"),
            [
                "Low battery level (10%)",
                "Critical battery level (3%)",
                f"Sent return to launch (by token {OPERATOR})",
            ],
        )
    finally:
        sim.fault(fault="battery_drop", fraction=1.0)
    recovered = wait_drone(viewer, lambda b: b["info"]["state"] == "ready", "ready once recharged", 15)
    assert (recovered["info"]["errors"], recovered["info"]["warns"]) == ([], [])
    assert "Battery level recovered (100%)" in new_log_texts(viewer, before, "Battery level recovered")


# -- sensors ---------------------------------------------------------------------------------------


def test_a_temperature_sensor_is_detected_then_dropped_after_its_timeout(
    drone: DroneSide, ground: GroundStation, viewer: Api, tmp_path: Path
) -> None:
    before = len(log_texts(viewer.log_lines(DRONE), DRONE))
    assert viewer.drones(sensors="temperature") == []
    config = tmp_path / "temperature.yml"
    config.write_text(
        yaml.safe_dump(
            {
                "droneId": DRONE,
                "telemTopic": ground.topics["telem"],
                "sensorTopic": ground.topics["sensors"],
                "rate": 200,
                "environmentTemp": 21.5,
                "keyFile": agent_key_config(DRONE)["keyFile"],
            }
        )
    )
    sensor = ManagedProcess(
        "temperature", [sys.executable, "-m", "agent.sensors.temperature", "-c", str(config)]
    )
    try:
        listed = wait_until(
            lambda: viewer.drones(sensors="temperature", data=["info", "sensors"]),
            30,
            "drone01 listed with a temperature sensor",
        )
        assert [d["info"]["droneId"] for d in listed] == [DRONE]
        assert listed[0]["info"]["sensors"] == ["temperature"]
        (reading,) = listed[0]["sensors"]
        assert reading["type"] == "temperature"
        assert reading["value"] == pytest.approx(21.5, abs=3)
        assert "telem" not in listed[0]
        assert viewer.drones(sensors=["temperature", "camera"]) == []  # sensors requires all
    except BaseException:
        print(f"----- {sensor.name} -----\n{sensor.output()[-4000:]}")
        raise
    finally:
        sensor.stop(signal.SIGKILL)
    killed = time.monotonic()
    wait_until(
        lambda: viewer.drones(sensors="temperature") == [],
        SENSOR_TIMEOUT_MS / 1000 + 3,
        "the temperature sensor to time out",
    )
    assert time.monotonic() - killed >= SENSOR_TIMEOUT_MS / 1000 - 0.5  # by the timeout, not at once
    assert viewer.drone(DRONE)["info"]["sensors"] == []
    in_order(
        new_log_texts(viewer, before, "Stopped receiving temperature sensor data"),
        ["Detected temperature sensor", "Stopped receiving temperature sensor data for"],
    )


# -- websocket -------------------------------------------------------------------------------------


def test_a_viewer_websocket_gets_the_drones_telemetry_and_the_events_of_an_api_command(
    drone: DroneSide, ground: GroundStation, operator: Api, tokens: dict[str, str]
) -> None:
    socket = LiveSocket(ground.ws_url(tokens["viewer"]))
    try:
        snapshot = socket.wait(lambda f: f["type"] == "snapshot", "the snapshot")
        assert snapshot["drones"][DRONE]["record"]["state"] == "ready"

        def telemetry() -> list[dict[str, Any]]:
            return [
                f["drones"][DRONE]
                for f in socket.snapshot()
                if f["type"] == "telemetry" and DRONE in f["drones"]
            ]

        wait_until(lambda: len(telemetry()) >= 3, 10, "three telemetry frames of drone01")
        stamps = [t["timestamp"] for t in telemetry()]
        assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps), stamps
        assert abs(telemetry()[-1]["position"]["lat"] - drone.sim.truth()["lat"]) < 1e-4

        reply = operator.cmd(DRONE, command("takeoff"), "end")
        assert reply.status == 200, reply
        cmd_id = reply.json()["cmdId"]
        assert reply.json()["status"]["state"] == "failure"

        def event(name: str, **fields: Any) -> Any:
            return lambda e: e["event"] == name and all(e.get(k) == v for k, v in fields.items())

        sent = socket.wait_event(event("CommandSent", cmd_id=cmd_id), "CommandSent")
        assert (sent["drone_id"], sent["source"]["kind"], sent["source"]["name"]) == (
            DRONE,
            "token",
            OPERATOR,
        )
        update = socket.wait_event(event("CommandUpdate", cmd_id=cmd_id), "CommandUpdate")
        assert (update["state"], update["reason"], update["terminal"]) == ("failure", "disarmed", True)
        socket.wait_event(event("LogLine", drone_id=DRONE, text="Failure on takeoff: disarmed"), "log line")
        events = socket.events()
        assert events.index(sent) < events.index(update)
    finally:
        socket.close()


# -- drone timeout and reconnection ----------------------------------------------------------------


def test_a_killed_agent_times_out_then_reconnects_when_restarted(
    drone: DroneSide, operator: Api, viewer: Api
) -> None:
    before = len(log_texts(viewer.log_lines(DRONE), DRONE))
    assert drone.agent is not None
    drone.agent.stop(signal.SIGKILL)
    killed = time.monotonic()
    gone = wait_drone(
        viewer, lambda b: b["info"]["state"] == "unknown", "state unknown", DRONE_TIMEOUT_MS / 1000 + 3
    )
    assert time.monotonic() - killed >= DRONE_TIMEOUT_MS / 1000 - 0.5  # by the timeout, not at once
    assert gone["info"]["assignableToMission"] is False

    refused = operator.cmd(DRONE, command("arm"))
    assert refused.status == 409, refused
    assert refused.json()["code"] == "drone_timed_out"
    assert viewer.drones(state="unknown")[0]["info"]["droneId"] == DRONE

    drone.start_agent()
    wait_ready(viewer, 60)
    texts = new_log_texts(viewer, before, "Reconnected after")
    in_order(texts, ["Stopped receiving messages from drone", "Reconnected after"])
    assert operator.status(DRONE, command("arm"), "end")["state"] == "success"
    assert operator.status(DRONE, command("disarm"), "end")["state"] == "success"
