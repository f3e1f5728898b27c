"""position_ned after re-arming elsewhere, through ROS 2 against the real simulator, both autopilots.

position_ned's axes are metres from home. Both autopilots measure their LOCAL_NED frame from the
estimator's origin (where the vehicle first had a position after boot), and home moves to wherever
the vehicle is armed, so after a landing and re-arming 25 m away the two differ by 25 m.
"""

from __future__ import annotations

import pytest

from tests.support.fleet import distance_m, flying_stack

DRONE = "drone01"
ACCEPTANCE_M = 0.5
#: The setpoint, metres north, east and down of home.
NORTH, EAST, DOWN = 6.0, 4.0, -7.0


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_position_ned_after_re_arming_elsewhere_flies_to_home_plus_the_offset(tmp_path, autopilot):
    with flying_stack(tmp_path, autopilot, drone_id=DRONE) as (sim, _agent, probe):
        spawn = sim.truth()
        probe.wait_state(probe.send(DRONE, "arm"), "success", 15)
        probe.wait_state(probe.send(DRONE, "takeoff", alt=5), "finish", 60)
        away = {"lat": spawn["lat"] + 25 / 111_195.0, "lon": spawn["lon"], "alt": spawn["alt_amsl"] + 5}
        probe.wait_state(probe.send(DRONE, "goto", **away), "finish", 60)
        probe.wait_state(probe.send(DRONE, "land"), "finish", 90)

        probe.arm_when_ready(DRONE)  # home moves here; the estimator's origin stays at the spawn point
        home = sim.truth()["home"]
        assert distance_m(home["lat"], home["lon"], spawn["lat"], spawn["lon"]) > 24
        assert sim.truth()["origin"]["lat"] == pytest.approx(spawn["lat"], abs=1e-7)
        probe.wait_state(probe.send(DRONE, "takeoff", alt=5), "finish", 60)

        position = probe.send(DRONE, "position_ned", north=NORTH, east=EAST, down=DOWN)
        coords = probe.wait_state(position, "start", 10)["coords"]
        expected_lat = home["lat"] + NORTH / 111_195.0
        assert distance_m(coords["lat"], coords["lon"], expected_lat, coords["lon"]) < 0.05
        assert coords["alt"] == pytest.approx(home["alt_amsl"] - DOWN, abs=0.05)
        probe.wait_state(position, "finish", 60)
        truth = sim.truth()
        assert distance_m(truth["lat"], truth["lon"], coords["lat"], coords["lon"]) <= ACCEPTANCE_M
        east = distance_m(truth["lat"], truth["lon"], truth["lat"], home["lon"])
        assert east == pytest.approx(EAST, abs=ACCEPTANCE_M)
        assert truth["alt_amsl"] == pytest.approx(home["alt_amsl"] - DOWN, abs=ACCEPTANCE_M)
