"""An autopilot that is still estimating its position after boot, and a takeoff left pending.

PX4 sends no position for 30-45 s after boot and ArduPilot zeros until its EKF has an origin, while
the rest of their telemetry flows. That is not a lost stream: the driver says once that the
autopilot is not ready, instead of asking for its streams again every few seconds.
"""

from __future__ import annotations

import logging
import math
import time

import pytest

from agent.mavlink.connection import mavutil
from agent.mavlink.tests.simulator import known, ready, wait_for

pytestmark = pytest.mark.timeout(120)

mavlink = mavutil.mavlink
TRANSPORT = {"px4": "udp", "ardupilot": "tcp"}


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_no_position_after_boot_is_said_once_and_does_not_re_request_streams(fly, caplog, autopilot) -> None:
    caplog.set_level(logging.INFO, logger="agent.mavlink.base")
    _sim, fc = fly(autopilot, TRANSPORT[autopilot], speedup=2.0, ready_after_s=20.0)  # 10 s of wall time
    state = ready(fc)
    assert state.position is not None
    messages = [r.getMessage() for r in caplog.records if r.name == "agent.mavlink.base"]
    not_ready = [m for m in messages if "not ready yet" in m]
    assert len(not_ready) == 1, messages
    assert not [m for m in messages if "streams stale" in m or "requesting streams again" in m], messages
    assert any("has a position estimate" in m for m in messages), messages


def test_arming_px4_with_a_takeoff_left_pending_does_not_climb(fly) -> None:
    sim, fc = fly("px4", "udp")
    home = known(ready(fc).home)
    nan = math.nan
    # Another client asked for a takeoff while disarmed: PX4 v1.15 accepts it and waits in TAKEOFF.
    fc.link.command_ok("test", mavlink.MAV_CMD_NAV_TAKEOFF, (nan, 0, 0, nan, nan, nan, home.alt_amsl_m + 5))
    wait_for(fc.state, lambda s: s.flight_mode == "takeoff" and not s.armed, 5.0, "PX4 waiting in TAKEOFF")
    fc.arm()
    highest = 0.0
    deadline = time.monotonic() + 0.8  # 8 s of simulated time, less than PX4's preflight auto-disarm
    while time.monotonic() < deadline:
        truth = sim.truth()
        highest = max(highest, truth["relative_alt"])
        time.sleep(0.02)
    assert truth["armed"] and truth["landed"] and truth["mode"] == "AUTO.LOITER", truth
    assert highest < 0.05
