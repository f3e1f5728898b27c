"""The two validation flights (docs/reference.md) through ROS 2, on both autopilots.

Each test starts the real simulator and the real agent, sends the commands of the example as a ground
would, and checks the status sequence and — against the simulator's ground truth — the path.
"""

from __future__ import annotations

import pytest

from tests.ros_probe import wait_until
from tests.support.fleet import distance_m, flying_stack
from tests.support.present import present

ACCEPTANCE_M = 0.5
DRONE = "drone01"
#: How exactly a relative move's target follows from the previous one (rounding of lat/lon only).
EXACT_M = 0.05

pytestmark = pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])


def assert_at(sim, coords: dict, tolerance_m: float = ACCEPTANCE_M) -> None:
    """The vehicle is really within ``tolerance_m`` (3D) of ``coords``."""
    truth = sim.truth()
    horizontal = distance_m(truth["lat"], truth["lon"], coords["lat"], coords["lon"])
    vertical = abs(truth["alt_amsl"] - coords["alt"])
    assert (horizontal**2 + vertical**2) ** 0.5 <= tolerance_m, (truth, coords)


def fly_move(probe, sim, **params) -> dict:
    cmd = probe.send(DRONE, "move", **params)
    start = probe.wait_state(cmd, "start", 10)
    probe.wait_state(cmd, "finish", 90)
    assert_at(sim, start["coords"])
    return start["coords"]


def test_first_validation_flight(tmp_path, autopilot):
    with flying_stack(tmp_path, autopilot, drone_id=DRONE) as (sim, _agent, probe):
        home = sim.truth()
        refused = probe.send(DRONE, "takeoff")
        failure = probe.wait_state(refused, "failure", 10)
        assert failure["reason"] == "disarmed"
        assert sim.truth()["armed"] is False

        arm = probe.send(DRONE, "arm")
        probe.wait_state(arm, "success", 15)
        takeoff = probe.send(DRONE, "takeoff")
        assert probe.wait_state(takeoff, "start", 10)["altitude"] == pytest.approx(3.0)
        probe.wait_state(takeoff, "finish", 60)
        assert sim.truth()["relative_alt"] == pytest.approx(3.0, abs=ACCEPTANCE_M)

        # Each relative move starts from the previous target, once reached, not from wherever the
        # drone was within the acceptance radius of it: the heights are 3, 6 and 9 m exactly.
        first = fly_move(probe, sim, y=10)
        assert distance_m(home["lat"], home["lon"], first["lat"], first["lon"]) == pytest.approx(
            10, abs=EXACT_M
        )
        assert first["alt"] - home["alt_amsl"] == pytest.approx(3, abs=EXACT_M)
        second = fly_move(probe, sim, x=20, z=3)
        assert distance_m(first["lat"], first["lon"], second["lat"], second["lon"]) == pytest.approx(
            20, abs=EXACT_M
        )
        assert second["alt"] - home["alt_amsl"] == pytest.approx(6, abs=EXACT_M)
        heading_before = sim.truth()["heading"]

        turn = probe.send(DRONE, "turn", deg=180)
        probe.wait_state(turn, "start", 10)
        probe.wait_state(turn, "finish", 60)
        turned = (sim.truth()["heading"] - heading_before) % 360
        assert turned == pytest.approx(180, abs=3)

        third = fly_move(probe, sim, x=20, z=3)
        # Facing the other way, "right" is where we came from: back above the first waypoint, 3 m up.
        back = distance_m(first["lat"], first["lon"], third["lat"], third["lon"])
        assert back == pytest.approx(0, abs=EXACT_M)
        assert third["alt"] - home["alt_amsl"] == pytest.approx(9, abs=EXACT_M)

        ret = probe.send(DRONE, "return", alt=15)
        assert probe.wait_state(ret, "start", 10)["altitude"] == pytest.approx(15.0)
        wait_until(lambda: sim.truth()["relative_alt"] >= 14.5, 60, "the climb to the return altitude")
        probe.wait_state(ret, "finish", 180)
        landed = sim.truth()
        assert distance_m(home["lat"], home["lon"], landed["lat"], landed["lon"]) <= 1.0
        wait_until(lambda: sim.truth()["armed"] is False, 15, "the automatic disarm after landing")
        for cmd in (arm, takeoff, turn, ret):
            assert "failure" not in probe.states_of(cmd)


def test_second_validation_flight(tmp_path, autopilot):
    with flying_stack(tmp_path, autopilot, drone_id=DRONE) as (sim, _agent, probe):
        arm = probe.send(DRONE, "arm")
        probe.wait_state(arm, "success", 15)
        takeoff = probe.send(DRONE, "takeoff", alt=10)
        assert probe.wait_state(takeoff, "start", 10)["altitude"] == pytest.approx(10.0)
        probe.wait_state(takeoff, "finish", 90)

        land = probe.send(DRONE, "land")
        probe.wait_state(land, "start", 10)
        wait_until(lambda: sim.truth()["relative_alt"] < 9.0, 30, "the descent to begin")
        cancel = probe.send(DRONE, "cancel")
        probe.wait_state(land, "cancel", 10)
        probe.wait_state(cancel, "success", 10)
        held = sim.truth()["relative_alt"]
        assert 3 < held < 9.5
        assert probe.states_of(land) == ["start", "cancel"]

        home = present(probe.latest(DRONE))["home"]
        first_target = {"lat": home["lat"] - 0.000016, "lon": home["lon"] - 0.000237, "alt": home["alt"] + 7}
        first = probe.send(DRONE, "goto", **first_target)
        probe.wait_state(first, "start", 10)
        wait_until(
            lambda: (
                distance_m(sim.truth()["lat"], sim.truth()["lon"], first_target["lat"], first_target["lon"])
                < 5
            ),
            60,
            "the drone to come close to the first waypoint",
        )
        second_target = {
            "lat": home["lat"] + 0.000931,
            "lon": home["lon"] + 0.000378,
            "alt": home["alt"] + 6.8,
        }
        second = probe.send(DRONE, "goto", **second_target)
        probe.wait_state(first, "cancel", 10)
        probe.wait_state(second, "start", 10)
        probe.wait_state(second, "finish", 180)
        assert_at(sim, second_target)
        assert probe.states_of(first) == ["start", "cancel"]

        final = probe.send(DRONE, "land")
        probe.wait_state(final, "start", 10)
        probe.wait_state(final, "finish", 120)
        assert sim.truth()["armed"] is False
        assert "disarm" in probe.system_states(DRONE)
        assert sim.truth()["relative_alt"] == pytest.approx(0, abs=0.3)
