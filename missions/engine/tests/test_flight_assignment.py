"""Assignment against the real stack (three simulated drones): requirements, their priority, ties,
the pre-flight check, revoke and replace, and missions racing for drones."""

from __future__ import annotations

from agent.geo import haversine_m
from missions.engine.api import Cause, MissionStatus
from missions.engine.tests.flying import FlyingFleet
from missions.engine.tests.support import Run, run, wait_for

DRONES = 3
SUCCESS = (MissionStatus.FINISHED, Cause.SUCCESS)


def result(outcome: object) -> tuple[object, object]:
    return (outcome.status, outcome.cause)  # type: ignore[attr-defined]


def free(fleet: FlyingFleet) -> list[str]:
    return [d for d in fleet.ids if fleet.view(d).drone.mission_id is None]


def closest(fleet: FlyingFleet, to: str, among: list[str]) -> str:
    lat, lon = fleet.position(to)
    return min(among, key=lambda d: haversine_m(lat, lon, *fleet.position(d)))


def test_ties_go_to_the_fewest_sensors_then_the_highest_battery(fleet: FlyingFleet) -> None:
    fleet.attach_temperature("drone01")
    fleet.sim("drone03").fault(0, fault="battery_drop", fraction=0.6)
    wait_for(
        lambda: fleet.telemetry("drone03")["battery"]["remaining_percent"] < 0.65,
        "drone03 at 60 %",
    )
    outcome, rec = run(
        """
        first = assign(ANY)
        sensing = assign(temperature)
        last = assign(ANY)
        log(first.id, sensing.id, last.id)
        """,
        fleet.client,
    )
    assert result(outcome) == SUCCESS, outcome
    assert rec.texts("main") == ["drone02 drone01 drone03"]
    assert rec.drone_updates[-1] == {"active": [], "used": ["drone02", "drone01", "drone03"]}
    assert free(fleet) == fleet.ids


def test_a_place_gets_the_closest_drone(fleet: FlyingFleet) -> None:
    lat, lon = fleet.position("drone03")
    outcome, rec = run(f"d = assign(lat={lat}, lon={lon})\nlog(d.id)\n", fleet.client)
    assert result(outcome) == SUCCESS, outcome
    assert rec.texts("main") == ["drone03"]


def test_several_at_once_are_served_by_priority_and_returned_in_order(fleet: FlyingFleet) -> None:
    """In argument order ANY would take drone02 and the place drone01 itself, leaving no drone for
    the temperature sensor; served ids, sensors, places, any, all three are met."""
    fleet.attach_temperature("drone01")
    lat, lon = fleet.position("drone01")
    near = closest(fleet, "drone01", ["drone02", "drone03"])
    outcome, rec = run(
        f"""
        anyone, sensing, nearby = assign(ANY, temperature, point({lat}, {lon}))
        log(anyone.id, sensing.id, nearby.id)
        """,
        fleet.client,
    )
    assert result(outcome) == SUCCESS, outcome
    other = next(d for d in ("drone02", "drone03") if d != near)
    assert rec.texts("main") == [f"{other} drone01 {near}"]


def test_not_enough_drones_fails_with_requirements_and_keeps_none(fleet: FlyingFleet) -> None:
    outcome, rec = run("x = 1\na, b, c, d = assign(ANY, ANY, ANY, ANY)\n", fleet.client)
    assert (outcome.status, outcome.cause, outcome.line) == (MissionStatus.FAILED, Cause.REQUIREMENTS, 2), (
        outcome
    )
    assert outcome.detail == "no drone for any drone (no drone fits)"
    assert rec.drone_updates[-1]["used"] == []
    assert free(fleet) == fleet.ids


def test_the_preflight_check_refuses_drones_naming_each_and_why(fleet: FlyingFleet) -> None:
    fleet.sim("drone01").fault(0, fault="battery_drop", fraction=0.2)
    fleet.sim("drone02").fault(0, fault="gps_loss", duration_s=600)
    fleet.sim("drone03").fault(0, fault="health_fail", check="accel")

    def all_degraded() -> bool:
        telemetry = {d: fleet.telemetry(d) for d in fleet.ids}
        return (
            telemetry["drone01"]["battery"]["remaining_percent"] < 0.25
            and telemetry["drone02"]["gpsInfo"]["fixType"] != "fix_3d"
            and bool(telemetry["drone03"]["healthFail"])
        )

    wait_for(all_degraded, "the three faults in the telemetry")
    outcome, _ = run("d = assign(ANY)\n", fleet.client)
    assert (outcome.cause, outcome.line) == (Cause.REQUIREMENTS, 1), outcome
    detail = outcome.detail or ""
    assert "drone01: battery 20% is not above the pre-flight minimum of 30%" in detail, detail
    assert "drone02: no 3-D GPS fix" in detail, detail
    assert "drone03: " in detail, detail
    by_id, _ = run('d = assign("drone02")\n', fleet.client)
    assert by_id.cause is Cause.REQUIREMENTS and "drone02: no 3-D GPS fix" in (by_id.detail or ""), by_id


def test_a_revoked_drone_is_free_and_using_it_fails_the_mission(fleet: FlyingFleet) -> None:
    outcome, rec = run(
        """
        d, keep = assign("drone01", "drone02")
        revoke(d)
        log("kept", keep.id)
        arm(d)
        """,
        fleet.client,
    )
    assert (outcome.status, outcome.cause, outcome.line) == (MissionStatus.FAILED, Cause.REVOKED, 4), outcome
    assert outcome.detail == "drone01 was revoked from the mission and cannot be used"
    assert rec.texts("main") == ["kept drone02"]
    assert {"active": ["drone02"], "used": ["drone01", "drone02"]} in rec.drone_updates
    assert fleet.sim("drone01").truth()["armed"] is False


def test_a_drone_assigned_by_id_or_sensor_is_irreplaceable(fleet: FlyingFleet) -> None:
    outcome, _ = run('d = assign("drone01")\nreplace(d)\n', fleet.client)
    assert (outcome.cause, outcome.line) == (Cause.IRREPLACEABLE, 2), outcome
    assert "drone01 was assigned by id" in (outcome.detail or "")
    fleet.attach_temperature("drone02")
    outcome, _ = run("d = assign(temperature)\nreplace(d)\n", fleet.client)
    assert outcome.cause is Cause.IRREPLACEABLE and "for its sensors" in (outcome.detail or ""), outcome


def test_replace_puts_the_closest_free_drone_where_the_old_one_was(fleet: FlyingFleet) -> None:
    lat, lon = fleet.position("drone02")
    outcome, rec = run(
        f"""
        d = assign(lat={lat}, lon={lon})
        arm(d)
        takeoff(d, 4 * m)
        move(d, forward=6 * m)
        spot = d.position
        old = d.id
        replace(d)
        log(old, d.id, distance(d, spot).m, d.position.relative_alt.m)
        land(d)
        """,
        fleet.client,
    )
    assert result(outcome) == SUCCESS, (outcome, rec.texts())
    old, new, off, height = rec.texts("main")[0].split()
    assert old == "drone02"
    assert new in ("drone01", "drone03")
    assert float(off) < 1.5 and abs(float(height) - 4) < 1.0
    assert any(t == "drone02 sent home and released" for t in rec.texts("engine"))
    wait_for(lambda: fleet.sim("drone02").truth()["relative_alt"] < 0.5, "drone02 home and landed", 90)


def test_two_missions_racing_for_the_last_drone_one_wins_one_fails(fleet: FlyingFleet) -> None:
    holder = Run(
        'a, b = assign("drone01", "drone02")\nlog("holding")\nwait_forever = channel.never\n', fleet.client
    )
    holder.wait_log(lambda t: t == "holding", "the holder to take two drones")
    racers = [Run('d = assign(ANY)\nlog("won", d.id)\nsleep(1)\n', fleet.client) for _ in range(2)]
    outcomes = [r.wait(120) for r in racers]
    holder.control.cancel()
    holder.wait(60)
    causes = sorted(o.cause for o in outcomes)
    assert causes == [Cause.REQUIREMENTS, Cause.SUCCESS], outcomes
    winner = next(r for r, o in zip(racers, outcomes, strict=True) if o.cause is Cause.SUCCESS)
    loser = next(o for o in outcomes if o.cause is Cause.REQUIREMENTS)
    assert winner.recorder.texts("main") == ["won drone03"]
    assert "drone03:" in (loser.detail or ""), loser
    wait_for(lambda: free(fleet) == fleet.ids, "every drone free again")


def test_two_missions_racing_for_two_drones_each_the_loser_gives_back_what_it_took(
    fleet: FlyingFleet,
) -> None:
    holder = Run('a = assign("drone01")\nlog("holding")\nwait_forever = channel.never\n', fleet.client)
    holder.wait_log(lambda t: t == "holding", "the holder to take a drone")
    racers = [
        Run('a, b = assign(ANY, ANY)\nlog("won", a.id, b.id)\nsleep(1)\n', fleet.client) for _ in range(2)
    ]
    outcomes = [r.wait(120) for r in racers]
    holder.control.cancel()
    holder.wait(60)
    assert sorted(o.cause for o in outcomes) == [Cause.REQUIREMENTS, Cause.SUCCESS], outcomes
    winner = next(r for r, o in zip(racers, outcomes, strict=True) if o.cause is Cause.SUCCESS)
    assert winner.recorder.texts("main") == ["won drone02 drone03"]
    wait_for(lambda: free(fleet) == fleet.ids, "every drone free again")


def test_reading_a_lost_sensor_fails_the_mission_with_sensor(fleet: FlyingFleet) -> None:
    fleet.attach_temperature("drone01")
    mission = Run(
        """
        d = assign(temperature)
        log("reading", d.sensor.temperature > 0)
        while "temperature" in d.sensor:
            sleep(0.2)
        log(d.sensor.temperature)
        """,
        fleet.client,
    )
    mission.wait_log(lambda t: t == "reading True", "a first reading")
    fleet.detach_temperature("drone01")
    outcome = mission.wait(60)
    assert (outcome.cause, outcome.line) == (Cause.SENSOR, 5), outcome
    assert "drone01 has no temperature reading" in (outcome.detail or "")


def test_a_lost_sensor_ends_the_mission_only_if_it_asked_for_the_sensor(fleet: FlyingFleet) -> None:
    fleet.attach_temperature("drone01")
    needs = Run('d = assign(temperature)\nlog("up")\nx = channel.never\n', fleet.client)
    needs.wait_log(lambda t: t == "up", "the mission to hold drone01")
    indifferent = Run('d = assign("drone02")\nlog("up")\nsleep(2)\n', fleet.client)
    indifferent.wait_log(lambda t: t == "up", "the mission to hold drone02")
    needs.control.end_requested("drone01", "sensor", "temperature sensor lost")
    indifferent.control.end_requested("drone02", "sensor", "temperature sensor lost")
    outcome = needs.wait(60)
    assert (outcome.cause, outcome.detail) == (Cause.SENSOR, "drone01: temperature sensor lost"), outcome
    assert result(indifferent.wait(60)) == SUCCESS
    assert any("did not ask for its sensors" in t for t in indifferent.recorder.texts("engine"))


def test_a_lost_sensor_the_mission_did_not_ask_for_does_not_end_it(fleet: FlyingFleet) -> None:
    fleet.attach_temperature("drone01")
    mission = Run('d = assign(temperature)\nlog("up")\nsleep(2)\n', fleet.client)
    mission.wait_log(lambda t: t == "up", "the mission to hold drone01")
    mission.control.end_requested("drone01", "sensor", "camera sensor lost", sensor="camera")
    assert result(mission.wait(60)) == SUCCESS
    assert "drone01: camera sensor lost; the mission did not ask for its camera sensor and goes on" in (
        mission.recorder.texts("engine")
    )
