"""Timings modelled on the firmware, in simulated seconds (the simulator stepped by hand).

The figures are the real firmwares' as measured on SITL: ArduCopter 4.7 reaches 0.5 m about 4 s
after the NAV_TAKEOFF ACK and then climbs at about 1.2 m/s; its RTL climbs to RTL_ALT, flies home
keeping its heading, loiters RTL_LOIT_TIME (5 s) over home and then descends, home being where it
was last armed. (PX4's LAND timing is in test_px4.py.)
"""

from __future__ import annotations

import math

from agent.sim.tests.conftest import M

GUIDED, RTL = 4, 6
NAN = math.nan


def guided_armed(s):
    s.run(3.5)  # past the boot readiness delay
    assert s.long(M.MAV_CMD_DO_SET_MODE, 1, GUIDED) == M.MAV_RESULT_ACCEPTED
    assert s.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED


def takeoff(s, alt: float) -> float:
    """Sends NAV_TAKEOFF; returns the sim time of its ACK."""
    assert s.long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt) == M.MAV_RESULT_ACCEPTED
    return s.now


def test_ardupilot_reaches_half_a_metre_about_4_s_after_the_takeoff_ack_then_climbs_at_1_2_m_s(stepped):
    s = stepped("ardupilot")
    guided_armed(s)
    acked = takeoff(s, 10.0)
    assert s.run(10, lambda: s.v.relative_alt >= 0.5)
    half_metre = s.now
    assert 3.7 <= half_metre - acked <= 4.3
    assert s.run(10, lambda: s.v.relative_alt >= 4.5)
    climb = (4.5 - 0.5) / (s.now - half_metre)
    assert 1.05 <= climb <= 1.3


def fly_out(s, north_m: float, east_m: float, rel_alt: float) -> None:
    lat, lon = s.v.frame.to_global(north_m, east_m)
    lat_e7, lon_e7 = round(lat * 1e7), round(lon * 1e7)
    frame, pos_only = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0x0DF8
    s.send(
        lambda mav: mav.set_position_target_global_int_send(
            0, 1, 1, frame, pos_only, lat_e7, lon_e7, rel_alt, *[0.0] * 8
        )
    )
    assert s.run(
        40, lambda: math.hypot(s.v.kin.n - north_m, s.v.kin.e - east_m) < 0.3 and s.v.kin.ground_speed() < 0.1
    )


def test_ardupilot_rtl_climbs_keeps_its_heading_loiters_5_s_over_home_then_descends(stepped):
    s = stepped("ardupilot", params={"RTL_ALT": 1200})
    guided_armed(s)
    takeoff(s, 6.0)
    assert s.run(20, lambda: s.v.relative_alt > 5.9)
    fly_out(s, 30.0, 20.0, 6.0)
    heading = s.v.heading_deg()  # facing away from home after flying out
    assert s.long(M.MAV_CMD_DO_SET_MODE, 1, RTL) == M.MAV_RESULT_ACCEPTED
    assert s.run(20, lambda: s.v.relative_alt >= 11.6)
    assert math.hypot(s.v.kin.n - 30, s.v.kin.e - 20) < 0.5  # straight up first
    headings: list[float] = []

    def home_again() -> bool:
        headings.append(s.v.heading_deg())
        return math.hypot(s.v.kin.n, s.v.kin.e) < 0.3

    assert s.run(40, home_again)
    assert max(abs((h - heading + 180) % 360 - 180) for h in headings) < 2.0
    arrived = s.now
    assert s.run(20, lambda: s.v.relative_alt < 11.7)
    assert 4.7 <= s.now - arrived <= 6.5  # RTL_LOIT_TIME 5 s over home (plus settling)
    assert s.run(60, lambda: s.v.landed)
    assert math.hypot(s.v.kin.n, s.v.kin.e) < 0.5


def test_ardupilot_returns_to_where_it_was_last_armed(stepped):
    s = stepped("ardupilot", params={"RTL_ALT": 800})
    guided_armed(s)
    takeoff(s, 5.0)
    assert s.run(20, lambda: s.v.relative_alt > 4.9)
    fly_out(s, 25.0, 0.0, 5.0)
    assert s.long(M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_ACCEPTED
    assert s.run(40, lambda: not s.v.armed)
    assert s.long(M.MAV_CMD_DO_SET_MODE, 1, GUIDED) == M.MAV_RESULT_ACCEPTED
    assert s.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED  # here: the new home
    takeoff(s, 5.0)
    assert s.run(20, lambda: s.v.relative_alt > 4.9)
    fly_out(s, 25.0, 20.0, 5.0)
    assert s.long(M.MAV_CMD_DO_SET_MODE, 1, RTL) == M.MAV_RESULT_ACCEPTED
    assert s.run(90, lambda: s.v.landed)
    assert math.hypot(s.v.kin.n - 25.0, s.v.kin.e) < 0.5  # the second arm's spot, not the boot's
