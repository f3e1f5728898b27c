"""Pause, resume, cancel, on_end and the fleet's requests to end a mission, flown on the real
stack; plugins watching the mission's drones."""

from __future__ import annotations

import time
import uuid
from typing import Any

import pytest

from agent.geo import haversine_m
from missions.engine.api import Cause, MissionControl, MissionStatus
from missions.engine.tests.flying import FlyingFleet
from missions.engine.tests.support import EndRequests, Run, wait_for
from plugins.registry import Param, PluginContext, PluginRegistry, PluginSpec

DRONES = 2
SUCCESS = (MissionStatus.FINISHED, Cause.SUCCESS)
LONG_FLIGHT = """
d = assign("drone01")
arm(d)
takeoff(d, 3 * m)
start = d.position
log("moving")
move(d, forward=30 * m, speed=2 * m / s)
log("arrived", distance(start, d).m)
land(d)
"""


def result(outcome: object) -> tuple[object, object]:
    return (outcome.status, outcome.cause)  # type: ignore[attr-defined]


def flown(fleet: FlyingFleet, drone_id: str, since: dict[str, Any]) -> float:
    now = fleet.sim(drone_id).truth()
    return haversine_m(since["lat"], since["lon"], now["lat"], now["lon"])


def moving(fleet: FlyingFleet, mission: Run) -> dict[str, Any]:
    """Once the mission's move is under way: where the drone was when it started."""
    mission.wait_log(lambda t: t == "moving", "the move to start")
    start = fleet.sim("drone01").truth()
    wait_for(lambda: flown(fleet, "drone01", start) > 3, "the drone 3 m along")
    return start


def test_pause_holds_the_drone_and_resume_completes_the_interrupted_move(fleet: FlyingFleet) -> None:
    mission = Run(LONG_FLIGHT, fleet.client)
    start = moving(fleet, mission)
    mission.control.pause()
    mission.wait_log(lambda t: t == "paused: drone01 holding", "the pause")
    time.sleep(2)  # the drone brakes
    held_at = fleet.sim("drone01").truth()
    time.sleep(2)
    assert flown(fleet, "drone01", held_at) < 0.5
    assert flown(fleet, "drone01", start) < 25
    assert "arrived" not in " ".join(mission.recorder.texts())
    mission.control.resume()
    outcome = mission.wait(180)
    assert result(outcome) == SUCCESS, (outcome, mission.recorder.texts())
    arrived = next(t for t in mission.recorder.texts() if t.startswith("arrived"))
    assert float(arrived.split()[1]) == pytest.approx(30, abs=1.5)
    assert mission.recorder.texts("engine")[-1] != "paused"


def test_pause_blocks_the_next_command_until_resume(fleet: FlyingFleet) -> None:
    mission = Run(
        'd = assign("drone01")\nlog("assigned")\nsleep(0.5)\narm(d)\nlog("armed")\ndisarm(d)\n', fleet.client
    )
    mission.wait_log(lambda t: t == "assigned", "the assignment")
    mission.control.pause()
    time.sleep(3)
    assert "armed" not in mission.recorder.texts()
    assert fleet.sim("drone01").truth()["armed"] is False
    mission.control.resume()
    assert result(mission.wait(60)) == SUCCESS
    assert mission.recorder.texts("main") == ["assigned", "armed"]


@pytest.mark.parametrize("on_end", ["hold", "return", "land"])
def test_cancel_ends_the_mission_applies_on_end_and_frees_the_drone(fleet: FlyingFleet, on_end: str) -> None:
    mission = Run(LONG_FLIGHT, fleet.client, on_end=on_end)
    moving(fleet, mission)
    cancelled_at = time.monotonic()
    mission.control.cancel()
    outcome = mission.wait(60)
    took = time.monotonic() - cancelled_at
    assert result(outcome) == (MissionStatus.CANCELLED, Cause.USER), outcome
    assert took < 10, took  # the figure itself is the benchmark's (bench/bench_sandbox.py)
    assert fleet.view("drone01").drone.mission_id is None
    assert any(t == f"on_end: drone01 told to {on_end}" for t in mission.recorder.texts("engine"))
    truth = fleet.sim("drone01").truth()
    home = fleet.telemetry("drone01")["home"]
    if on_end == "hold":
        time.sleep(2)
        held = fleet.sim("drone01").truth()
        time.sleep(1)
        assert flown(fleet, "drone01", held) < 0.5 and held["relative_alt"] > 2
    else:
        wait_for(lambda: fleet.sim("drone01").truth()["relative_alt"] < 0.3, "the drone down", 120)
        down = fleet.sim("drone01").truth()
        off_home = haversine_m(home["lat"], home["lon"], down["lat"], down["lon"])
        assert off_home < 2 if on_end == "return" else off_home > 3, (on_end, off_home, truth)


def attached(end_requests: EndRequests, mission_id: str) -> dict[str, Any]:
    return {"mission_id": mission_id, "control": end_requests.attach(mission_id, MissionControl())}


HOVER = 'd = assign("drone01")\narm(d)\ntakeoff(d, 3 * m)\nlog("up")\nx = channel.never\n'


def test_a_pilot_taking_over_cancels_the_mission_with_manual(
    fleet: FlyingFleet, end_requests: EndRequests
) -> None:
    mission = Run(HOVER, fleet.client, **attached(end_requests, "t-manual"))
    mission.wait_log(lambda t: t == "up", "the drone up")
    fleet.sim("drone01").fault(0, fault="rc_takeover", duration_s=30)
    outcome = mission.wait(60)
    assert result(outcome) == (MissionStatus.CANCELLED, Cause.MANUAL), outcome
    assert (outcome.detail or "").startswith("drone01: ")
    assert "on_end: drone01 is flown by a pilot; it is left to the pilot" in mission.recorder.texts("engine")
    fleet.sim("drone01").fault(0, fault="rc_takeover", clear=True)


def test_a_drone_in_error_fails_the_mission_and_is_sent_home(
    fleet: FlyingFleet, end_requests: EndRequests
) -> None:
    mission = Run(HOVER, fleet.client, **attached(end_requests, "t-error"))
    mission.wait_log(lambda t: t == "up", "the drone up")
    fleet.sim("drone01").fault(0, fault="health_fail", check="accel")
    outcome = mission.wait(60)
    assert result(outcome) == (MissionStatus.FAILED, Cause.DRONE_ERROR), outcome
    assert "on_end: drone01 told to return" in mission.recorder.texts("engine")
    fleet.sim("drone01").fault(0, fault="health_fail", check="accel", clear=True)


def test_a_silent_drone_fails_the_mission_with_timeout(fleet: FlyingFleet, end_requests: EndRequests) -> None:
    mission = Run(
        'd = assign("drone02")\nlog("up")\nx = channel.never\n',
        fleet.client,
        **attached(end_requests, "t-silent"),
    )
    mission.wait_log(lambda t: t == "up", "the drone assigned")
    fleet.stop_agent("drone02")
    try:
        outcome = mission.wait(60)
    finally:
        fleet.start_agent("drone02")
    assert result(outcome) == (MissionStatus.FAILED, Cause.TIMEOUT), outcome
    assert (outcome.detail or "").startswith("drone02: no message for")


def test_a_request_to_end_made_before_anyone_follows_still_ends_the_mission(fleet: FlyingFleet) -> None:
    """The request waits on the mission's stream: a worker that starts following late (or
    reconnects to Redis) still ends the mission."""
    control = MissionControl()
    mission_id = f"t-late-{uuid.uuid4().hex[:6]}"
    mission = Run(HOVER, fleet.client, mission_id=mission_id, control=control)
    mission.wait_log(lambda t: t == "up", "the drone up")
    fleet.sim("drone01").fault(0, fault="rc_takeover", duration_s=30)
    requests = wait_for(
        lambda: fleet.client.read_end_requests(mission_id, timeout_s=0.5)[0], "the request on the stream"
    )
    assert [(r.drone_id, r.cause) for r in requests] == [("drone01", "manual")]
    assert mission.outcome is None  # nobody has told the mission yet
    follower = EndRequests(fleet.client)
    follower.attach(mission_id, control)
    try:
        outcome = mission.wait(60)
    finally:
        follower.close()
        fleet.sim("drone01").fault(0, fault="rc_takeover", clear=True)
    assert result(outcome) == (MissionStatus.CANCELLED, Cause.MANUAL), outcome


def test_a_sensor_that_stops_ends_the_mission_that_asked_for_it(
    fleet: FlyingFleet, end_requests: EndRequests
) -> None:
    """The mission never reads the sensor: only the bridge's SensorLost, through the stream,
    can end it."""
    fleet.attach_temperature("drone01")
    mission = Run(
        'd = assign(temperature)\nlog("up")\nx = channel.never\n',
        fleet.client,
        **attached(end_requests, f"t-sensor-{uuid.uuid4().hex[:6]}"),
    )
    mission.wait_log(lambda t: t == "up", "the mission to hold drone01")
    fleet.detach_temperature("drone01")  # the sensor node stops; the ground times it out
    outcome = mission.wait(60)
    assert result(outcome) == (MissionStatus.FAILED, Cause.SENSOR), outcome
    assert outcome.detail == "drone01: temperature sensor lost", outcome


class Watcher:
    """Logs each drone of the mission the first time it sees its telemetry, and its battery."""

    def __init__(self, params: Any):
        self.seen: set[str] = set()

    def start(self, ctx: PluginContext) -> None: ...

    def on_telemetry(self, ctx: PluginContext, drone_id: str) -> None:
        if drone_id not in self.seen:
            self.seen.add(drone_id)
            ctx.log(f"watching {drone_id} at {ctx.drone(drone_id)['battery']:.0%}")

    def stop(self, ctx: PluginContext) -> None: ...


class Swap(Watcher):
    """A low-battery replacement as a plugin: replace the drone once its battery falls below."""

    def __init__(self, params: Any):
        super().__init__(params)
        self.below = params["below"]

    def on_telemetry(self, ctx: PluginContext, drone_id: str) -> None:
        data = ctx.drone(drone_id)
        if data["battery"] < self.below and data["position"]["relative_alt"] > 1:
            new = ctx.replace(drone_id)
            ctx.log(f"replaced {drone_id} with {new}")


class Meddler(Watcher):
    def on_telemetry(self, ctx: PluginContext, drone_id: str) -> None:
        ctx.command("drone02", {"mode": "action", "cmd": "arm"})


PLUGINS = PluginRegistry(
    [
        PluginSpec("watcher", "1.0", Watcher),
        PluginSpec("swap", "1.0", Swap, (Param("below", float, 0.5),)),
        PluginSpec("meddler", "1.0", Meddler),
    ]
)


def test_a_plugin_watches_each_drone_the_mission_holds_from_when_it_gets_it(fleet: FlyingFleet) -> None:
    mission = Run(
        'enable("watcher")\na = assign("drone01")\nsleep(1.5)\nb = assign("drone02")\nsleep(1.5)\n',
        fleet.client,
        plugins=PLUGINS,
    )
    assert result(mission.wait(60)) == SUCCESS
    assert mission.recorder.texts("plugin:watcher") == [
        "watching drone01 at 100%",
        "watching drone02 at 100%",
    ]


def test_a_plugin_reaching_for_a_drone_the_mission_does_not_hold_is_a_plugin_error(
    fleet: FlyingFleet,
) -> None:
    outcome = Run(
        'enable("meddler")\na = assign("drone01")\nsleep(10)\n', fleet.client, plugins=PLUGINS
    ).wait(60)
    assert result(outcome) == (MissionStatus.FAILED, Cause.PLUGIN_ERROR), outcome
    assert "does not hold 'drone02'" in (outcome.detail or "")
    assert fleet.sim("drone02").truth()["armed"] is False


def test_a_replacement_plugin_swaps_a_drone_whose_battery_runs_low(fleet: FlyingFleet) -> None:
    mission = Run(
        """
        enable("swap", below=0.5)
        d = assign(ANY)
        first = d.id
        arm(d)
        takeoff(d, 3 * m)
        spot = d.position
        log("flying", first)
        while d.id == first or d.distance(spot) > 1.5 or d.position.relative_alt < 2 * m:
            sleep(0.3)
        log("carried on by", d.id)
        land(d)
        """,
        fleet.client,
        plugins=PLUGINS,
    )
    first = mission.wait_log(lambda t: t.startswith("flying "), "the first drone up").split()[1]
    fleet.sim(first).fault(0, fault="battery_drop", fraction=0.4)
    outcome = mission.wait(180)
    assert result(outcome) == SUCCESS, (outcome, mission.recorder.texts())
    second = next(d for d in fleet.ids if d != first)
    assert mission.recorder.texts("main")[-1] == f"carried on by {second}"
    assert f"replaced {first} with {second}" in mission.recorder.texts("plugin:swap")
