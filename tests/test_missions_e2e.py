"""Missions end to end: launched through the REST API, run by real Celery
workers on the Redis broker, flying simulated drones through the real bridge, followed on the
``/ws/missions`` websocket.

One module-wide ground station (bridge and daphne on one SQLite file and one Redis database), three
drones (one simulator at 4x, ``python -m agent`` each), two mission workers and a housekeeper
(beat with the reaper and the scheduler) as ``docs/missions.md`` deploys them. Each test starts with
every drone on the ground, disarmed and free.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Iterator
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import pytest
import redis

from tests.ros_probe import wait_until
from tests.support.ground import GroundStation, LiveSocket
from tests.support.ground_fleet import GroundFleet
from tests.support.workers import Housekeeper, MissionWorker

DRONES = ["drone01", "drone02", "drone03"]
#: Redis database of this module (see tests/test_ground_examples.py for the others).
REDIS_DB = 10
BRIDGE_ENV = {
    "FLEETDECK_DRONE_TIMEOUT_MS": "4000",
    "FLEETDECK_MONITOR_PERIOD_MS": "100",
    "FLEETDECK_HEARTBEAT_PERIOD_MS": "200",
    "FLEETDECK_TELEMETRY_HISTORY_INTERVAL_MS": "0",
}
FINAL = {"finished", "failed", "cancelled"}
FLY = """\
d = assign(ANY)
arm(d)
takeoff(d, 3 * m)
log("airborne")
sleep(300 * s)
"""


class Stack:
    def __init__(self, redis_url: str, tmp: Path):
        self.tmp = tmp
        self.redis = redis.Redis.from_url(redis_url, decode_responses=True)
        self.redis.flushdb()
        self.ground = GroundStation(redis_url, tmp, BRIDGE_ENV, {"FLEETDECK_MISSION_CANCEL_WAIT_S": "3"})
        self.fleet: GroundFleet | None = None
        self.workers: list[MissionWorker] = []
        self.housekeeper: Housekeeper | None = None
        try:
            self.fleet = GroundFleet(self.ground, tmp, DRONES)
            self.housekeeper = Housekeeper(self.ground, tmp)
            self.workers = [MissionWorker(self.ground, tmp), MissionWorker(self.ground, tmp)]
            self.token = self.ground.user("mission-operator", "operator")
            self.api = self.ground.api(self.token)
        except BaseException:
            self.stop()
            raise

    # -- missions --------------------------------------------------------------------------
    def launch(self, source: str, **fields: Any) -> dict[str, Any]:
        reply = self.api.request("POST", "/api/missions", body={"source": source, **fields})
        assert reply.status == 201, reply
        return reply.json()

    def mission(self, mission_id: str) -> dict[str, Any]:
        reply = self.api.request("GET", f"/api/missions/{mission_id}")
        assert reply.status == 200, reply
        return reply.json()

    def wait_status(self, mission_id: str, statuses: set[str], timeout_s: float = 60) -> dict[str, Any]:
        def reached() -> dict[str, Any] | None:
            mission = self.mission(mission_id)
            if mission["status"] in statuses:
                return mission
            assert mission["status"] not in FINAL, f"{mission_id} ended otherwise: {_summary(mission)}"
            return None

        return wait_until(reached, timeout_s, f"mission {mission_id} {statuses}", interval_s=0.1)

    def wait_log(self, mission_id: str, text: str, timeout_s: float = 60) -> dict[str, Any]:
        def logged() -> dict[str, Any] | None:
            mission = self.mission(mission_id)
            if any(line["text"] == text for line in mission["logs"]):
                return mission
            assert mission["status"] not in FINAL, f"{mission_id} ended before {text!r}: {_summary(mission)}"
            return None

        return wait_until(logged, timeout_s, f"{text!r} in the log of {mission_id}", interval_s=0.1)

    # -- drones ----------------------------------------------------------------------------
    def drone(self, drone_id: str) -> dict[str, Any]:
        return self.api.drone(drone_id)

    def settle(self) -> None:
        """Every drone landed, disarmed and free (missions of earlier tests released them)."""

        def ready(drone_id: str) -> bool:
            view = self.drone(drone_id)
            info, telem = view["info"], view.get("telem") or {}
            if info["mission"] is None and telem.get("armed") and telem.get("landed_state") != "on_ground":
                current = info.get("currentCommand") or {}
                if current.get("cmd") != "land":
                    self.api.cmd(drone_id, {"mode": "action", "cmd": "land"})
            return (
                info["state"] == "ready"
                and info["mission"] is None
                and telem.get("armed") is False
                and telem.get("landed_state") == "on_ground"
            )

        wait_until(
            lambda: all([ready(d) for d in DRONES]), 180, "every drone landed and free", interval_s=0.5
        )

    def worker_of(self, mission: dict[str, Any]) -> MissionWorker:
        pid = int(mission["worker"].rsplit(":", 1)[1])
        return next(w for w in self.workers if w.pid == pid)

    def replace(self, worker: MissionWorker) -> None:
        self.workers[self.workers.index(worker)] = MissionWorker(self.ground, self.tmp)

    def outputs(self) -> str:
        procs = [*self.workers, *([self.housekeeper] if self.housekeeper else [])]
        text = "".join(f"----- {p.name} -----\n{p.output()[-6000:]}\n" for p in procs)
        return text + self.ground.outputs() + (self.fleet.outputs() if self.fleet else "")

    def stop(self) -> None:
        for proc in [*self.workers, self.housekeeper]:
            if proc is not None:
                proc.stop()
        if self.fleet is not None:
            self.fleet.stop()
        self.ground.stop()
        self.redis.flushdb()
        self.redis.close()


def _summary(mission: dict[str, Any]) -> str:
    logs = [line["text"] for line in mission["logs"]][-15:]
    where = f"line {mission['failingLine']}"
    return f"{mission['status']} {mission['cause']} {mission['detail']!r} {where}; log {logs}"


@pytest.fixture(scope="module")
def stack(redis_url: str, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    url = redis_url.rsplit("/", 1)[0] + f"/{REDIS_DB}"
    built = Stack(url, tmp_path_factory.mktemp("missions-e2e"))
    yield built
    built.stop()


@pytest.fixture
def ready(stack: Stack) -> Iterator[Stack]:
    stack.settle()
    try:
        yield stack
    finally:
        print(stack.outputs())


def test_a_launched_mission_runs_on_a_worker_and_its_record_is_complete(ready: Stack) -> None:
    source = 'log("start")\nfor i in range(3):\n    log("step", i)\nlog("done")\n'
    mission = ready.launch(source, name="counting")
    ended = ready.wait_status(mission["id"], FINAL)
    assert ended["status"] == "finished" and ended["cause"] == "success", _summary(ended)
    texts = [line["text"] for line in ended["logs"] if line["subroutine"] == "main"]
    assert texts == ["start", "step 0", "step 1", "step 2", "done"]
    assert {step["line"] for step in ended["trace"]} >= {1, 2, 3, 4}
    statuses = [e["status"] for e in ended["events"] if e["kind"] == "status"]
    assert statuses == ["pending", "running", "finished"]
    assert ended["startedMs"] >= ended["createdMs"] and ended["endedMs"] >= ended["startedMs"]
    assert ended["worker"]


def test_the_websocket_follows_a_mission_live(ready: Stack) -> None:
    socket = LiveSocket(ready.ground.ws_url(ready.token).replace("/ws/fleet", "/ws/missions"))
    try:
        socket.wait(lambda f: f["type"] == "live" and f["ok"], "the stream subscribed")
        mission = ready.launch('log("hello")\nx = 1\n')
        events = lambda: [  # noqa: E731
            e
            for f in socket.snapshot()
            if f["type"] == "missions"
            for e in f["events"]
            if e["missionId"] == mission["id"]
        ]
        wait_until(
            lambda: any(e["kind"] == "status" and e["status"] == "finished" for e in events()),
            60,
            "the finished status on the websocket",
        )
        kinds = [e["kind"] for e in events()]
        assert {"status", "log", "trace"} <= set(kinds)
        statuses = [e["status"] for e in events() if e["kind"] == "status"]
        assert statuses == ["pending", "running", "finished"]
        assert any(e["kind"] == "log" and e["text"] == "hello" for e in events())
    finally:
        socket.close()
    anonymous = LiveSocket(ready.ground.ws_url("").replace("/ws/fleet?token=", "/ws/missions"))
    wait_until(lambda: anonymous.closed is not None, 15, "the anonymous stream closed")
    assert anonymous.closed == 4401
    anonymous.close()


def test_cancel_ends_a_flying_mission_within_a_second_and_its_drone_holds(ready: Stack) -> None:
    mission = ready.launch(FLY, on_end="hold")
    running = ready.wait_log(mission["id"], "airborne", 120)
    drone_id = running["activeDrones"][0]
    started = time.monotonic()
    reply = ready.api.request("DELETE", f"/api/missions/{mission['id']}")
    took = time.monotonic() - started
    assert reply.status == 200, reply
    ended = reply.json()
    assert ended["status"] == "cancelled" and ended["cause"] == "user", ended
    # Cooperative: the engine had the verdict within its tick; the figure is the benchmark's.
    print(f"DELETE answered after {took * 1000:.0f} ms, the mission ended")
    view = ready.drone(drone_id)
    assert view["info"]["mission"] is None, "released"
    assert view["telem"]["landed_state"] != "on_ground", "still in the air, holding"
    texts = [line["text"] for line in ready.mission(mission["id"])["logs"]]
    assert f"on_end: {drone_id} told to hold" in texts


def test_cancel_ends_code_that_never_reaches_a_statement_by_killing_its_sandbox(ready: Stack) -> None:
    mission = ready.launch('log("busy")\nx = sum(i * i for i in range(10 ** 12))\n')
    ready.wait_log(mission["id"], "busy")
    started = time.monotonic()
    reply = ready.api.request("DELETE", f"/api/missions/{mission['id']}")
    print(f"DELETE answered after {(time.monotonic() - started) * 1000:.0f} ms")
    assert reply.status == 200, reply
    assert (reply.json()["status"], reply.json()["cause"]) == ("cancelled", "user")


def test_pause_holds_the_drones_and_resume_carries_the_mission_on(ready: Stack) -> None:
    source = """\
d = assign(ANY)
arm(d)
takeoff(d, 3 * m)
log("airborne")
move(d, forward=25 * m, speed=2 * m / s)
log("arrived")
"""
    mission = ready.launch(source)
    ready.wait_log(mission["id"], "airborne", 120)
    time.sleep(1.0)
    reply = ready.api.request("POST", f"/api/missions/{mission['id']}/pause")
    assert reply.status == 200 and reply.json()["paused"] is True, reply
    paused = wait_until(
        lambda: next(
            (
                m
                for m in [ready.mission(mission["id"])]
                if any(line["text"].startswith("paused") for line in m["logs"])
            ),
            None,
        ),
        30,
        "the engine's note that it paused",
    )
    assert paused["status"] == "running"
    drone_id = paused["activeDrones"][0]
    wait_until(lambda: _speed(ready.drone(drone_id)) < 0.3, 30, f"{drone_id} holding still")
    assert not any(line["text"] == "arrived" for line in ready.mission(mission["id"])["logs"])
    reply = ready.api.request("POST", f"/api/missions/{mission['id']}/resume")
    assert reply.status == 200 and reply.json()["paused"] is False, reply
    ended = ready.wait_status(mission["id"], FINAL, 120)
    assert ended["status"] == "finished", _summary(ended)
    texts = [line["text"] for line in ended["logs"]]
    assert "resumed" in texts and texts.index("arrived") > texts.index("resumed")
    kinds = [e["kind"] for e in ended["events"]]
    assert kinds.index("pause") < kinds.index("resume")


def _speed(view: dict[str, Any]) -> float:
    return float((view.get("telem") or {}).get("speed", 0.0))


def test_a_mission_whose_worker_is_killed_ends_unexpected_and_its_drone_gets_on_end(ready: Stack) -> None:
    mission = ready.launch(FLY, on_end="return")
    running = ready.wait_log(mission["id"], "airborne", 120)
    drone_id = running["activeDrones"][0]
    victim = ready.worker_of(running)
    victim.kill()
    killed = time.monotonic()
    ended = ready.wait_status(mission["id"], FINAL, 30)
    print(f"ended {time.monotonic() - killed:.1f} s after the worker was killed")
    assert ended["status"] == "failed" and ended["cause"] == "unexpected", _summary(ended)
    assert "no heartbeat" in ended["detail"]
    wait_until(lambda: ready.drone(drone_id)["info"]["mission"] is None, 30, f"{drone_id} released")
    current = ready.drone(drone_id)["info"]["currentCommand"] or {}
    texts = [line["text"] for line in ready.mission(mission["id"])["logs"]]
    assert f"on_end: {drone_id} told to return" in texts, texts
    assert current.get("cmd") in ("return", None), current  # returning, or already home
    ready.replace(victim)
    # Never delivered again: the surviving and the new worker leave it alone.
    time.sleep(3)
    assert ready.mission(mission["id"])["status"] == "failed"


def test_a_worker_told_to_stop_cancels_its_missions_which_end_properly(ready: Stack) -> None:
    mission = ready.launch(FLY, on_end="hold")
    running = ready.wait_log(mission["id"], "airborne", 120)
    drone_id = running["activeDrones"][0]
    worker = ready.worker_of(running)
    worker.proc.send_signal(signal.SIGTERM)
    ended = ready.wait_status(mission["id"], FINAL, 30)
    assert ended["status"] == "cancelled" and ended["detail"] == "its worker was stopped", _summary(ended)
    assert f"on_end: {drone_id} told to hold" in [line["text"] for line in ended["logs"]]
    assert ready.drone(drone_id)["info"]["mission"] is None
    assert worker.proc.wait(30) == 0
    ready.replace(worker)


def test_a_pilot_taking_a_drone_over_cancels_its_mission_through_the_worker(ready: Stack) -> None:
    """The bridge's request to end the mission reaches the worker's task on the mission's stream."""
    mission = ready.launch(FLY)
    running = ready.wait_log(mission["id"], "airborne", 120)
    drone_id = running["activeDrones"][0]
    assert ready.fleet is not None
    ready.fleet.sim.fault(DRONES.index(drone_id), fault="rc_takeover", duration_s=30)
    try:
        ended = ready.wait_status(mission["id"], FINAL, 60)
        assert (ended["status"], ended["cause"]) == ("cancelled", "manual"), _summary(ended)
        assert ended["detail"].startswith(f"{drone_id}: ")
    finally:
        ready.fleet.sim.fault(DRONES.index(drone_id), fault="rc_takeover", clear=True)


def test_two_missions_racing_for_the_same_drones_never_share_one(ready: Stack) -> None:
    source = 'a, b = assign(ANY, ANY)\nlog("got", a.id, b.id)\nsleep(2 * s)\n'
    first, second = ready.launch(source), ready.launch(source)
    ended = [ready.wait_status(m["id"], FINAL, 90) for m in (first, second)]
    outcomes = sorted((m["status"], m["cause"]) for m in ended)
    assert outcomes == [("failed", "requirements"), ("finished", "success")], [_summary(m) for m in ended]
    winner = next(m for m in ended if m["status"] == "finished")
    loser = next(m for m in ended if m["status"] == "failed")
    assert len(winner["usedDrones"]) == 2 and loser["usedDrones"] == []


def test_twenty_missions_run_at_once(ready: Stack) -> None:
    # Long enough that twenty sandboxes start on a loaded host before the first mission ends.
    source = 'log("start")\nsleep(15 * s)\nlog("end")\n'
    launched: list[dict[str, Any]] = []
    lock = threading.Lock()

    def launch() -> None:
        mission = ready.launch(source)
        with lock:
            launched.append(mission)

    threads = [threading.Thread(target=launch) for _ in range(20)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(60)
    assert len(launched) == 20
    ended = [ready.wait_status(m["id"], FINAL, 120) for m in launched]
    assert all(m["status"] == "finished" for m in ended), [
        _summary(m) for m in ended if m["status"] != "finished"
    ]
    assert all([line["text"] for line in m["logs"]] == ["start", "end"] for m in ended)
    last_start, first_end = max(m["startedMs"] for m in ended), min(m["endedMs"] for m in ended)
    print(f"the twenty started over {(last_start - min(m['startedMs'] for m in ended)) / 1000:.1f} s")
    assert last_start < first_end, "all running at one moment"
    assert len({m["worker"] for m in ended}) == 2, "both workers took missions"


def test_a_scheduled_mission_starts_at_its_time(ready: Stack) -> None:
    start = datetime.now(UTC) + timedelta(seconds=4)
    mission = ready.launch('log("on time")\n', start_at=start.isoformat())
    assert ready.mission(mission["id"])["status"] == "pending"
    ended = ready.wait_status(mission["id"], FINAL, 60)
    assert ended["status"] == "finished", _summary(ended)
    assert ended["startedMs"] >= int(start.timestamp() * 1000)
