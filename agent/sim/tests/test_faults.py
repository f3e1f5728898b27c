"""Each fault, injected through the control socket or the fleet config, as the client sees it."""

from __future__ import annotations

import math
import time
from dataclasses import replace

from agent.sim.config import FaultSpec, default_fleet
from agent.sim.control import request
from agent.sim.tests.conftest import READY_S, M, distance_m

NAN = math.nan


def px4_in_air(c, alt: float = 3.0) -> dict:
    c.heartbeat()
    c.wait_ready()
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
    assert c.long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 8.2 + alt) == 0
    return c.until(lambda s: s["mode"] == "AUTO.LOITER", 5)


def test_battery_drop_sets_the_reported_level(make_sim):
    _, c = make_sim("px4")
    c.heartbeat()
    assert c.control(fault="battery_drop", fraction=0.2) == {"ok": True}
    assert c.wait("BATTERY_STATUS", lambda m: m.battery_remaining == 20) is not None
    assert c.wait("SYS_STATUS", lambda m: m.battery_remaining == 20) is not None
    assert abs(c.state()["battery"] - 0.2) < 1e-6


def test_gps_loss_drops_the_fix_and_blocks_arming_for_its_duration(make_sim):
    _, c = make_sim("px4")
    c.heartbeat()
    c.wait_ready()
    assert c.control(fault="gps_loss", duration_s=3) == {"ok": True}
    assert c.wait("GPS_RAW_INT", lambda m: m.fix_type < 3 and m.satellites_visible == 0) is not None
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert c.wait("GPS_RAW_INT", lambda m: m.fix_type == 3, timeout=2) is not None
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED


def test_link_loss_stops_traffic_both_ways_then_resumes(make_sim):
    _, c = make_sim("px4")
    c.heartbeat()
    c.wait_ready()
    assert c.control(fault="link_loss", duration_s=5) == {"ok": True}
    time.sleep(0.05)
    c.drain()
    assert c.wait("HEARTBEAT", timeout=0.2) is None
    c.conn.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    assert c.heartbeat(timeout=2) is not None
    assert not c.state()["armed"]  # the command sent during the outage never arrived


def test_reboot_is_refused_in_the_air_unless_forced(make_sim):
    _, c = make_sim("px4")
    px4_in_air(c)
    resp = c.control(fault="reboot")
    assert resp["ok"] is False and "force" in resp["error"]
    before = c.wait("GLOBAL_POSITION_INT").time_boot_ms
    assert c.control(fault="reboot", force=True) == {"ok": True}
    hb = c.heartbeat(timeout=2)
    assert hb is not None and not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    after = c.wait("GLOBAL_POSITION_INT").time_boot_ms
    assert after < before  # a new boot time
    st = c.state()
    assert st["landed"] and not st["armed"]


def test_reboot_drops_tcp_clients(make_sim):
    _, c = make_sim("ardupilot", "tcp")
    c.heartbeat()
    assert c.control(fault="reboot") == {"ok": True}
    deadline = time.monotonic() + 2
    closed = False
    while time.monotonic() < deadline and not closed:
        try:
            data = c.conn.port.recv(4096)
            closed = data == b""
        except BlockingIOError:
            time.sleep(0.01)
        except OSError:
            closed = True
    assert closed


def test_rc_takeover_switches_px4_to_position_mode_and_refuses_commands(make_sim):
    _, c = make_sim("px4")
    px4_in_air(c)
    assert c.control(fault="rc_takeover", duration_s=2) == {"ok": True}
    hb = c.heartbeat()
    assert hb.custom_mode == 3 << 16 and hb.base_mode & M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    assert c.long(M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_TEMPORARILY_REJECTED
    st = c.until(lambda s: not s["rc_active"], 3)
    c.until(lambda s: s["mode"] == "AUTO.LOITER", 2)
    assert c.long(M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_ACCEPTED
    assert st["armed"]


def test_rc_takeover_switches_ardupilot_to_loiter_until_cleared(make_sim):
    _, c = make_sim("ardupilot", "tcp")
    c.heartbeat()
    assert c.control(fault="rc_takeover") == {"ok": True}
    assert c.wait("HEARTBEAT", lambda m: m.custom_mode == 5) is not None
    assert c.long(M.MAV_CMD_DO_SET_MODE, 1, 4) == M.MAV_RESULT_FAILED
    assert c.control(fault="rc_takeover", clear=True) == {"ok": True}
    assert c.long(M.MAV_CMD_DO_SET_MODE, 1, 4) == M.MAV_RESULT_ACCEPTED


def test_health_fail_clears_the_prearm_bit_for_ardupilot(make_sim):
    _, c = make_sim("ardupilot", "tcp")
    c.heartbeat()
    c.wait_ready()
    c.set_interval(M.MAVLINK_MSG_ID_SYS_STATUS, 10)
    assert c.wait("SYS_STATUS", lambda m: m.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK)
    assert c.control(fault="health_fail", check="baro", duration_s=2) == {"ok": True}
    bad = c.wait("SYS_STATUS", lambda m: not m.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK)
    assert (
        bad is not None and not bad.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    )
    assert c.long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_FAILED
    assert c.text("PreArm: baro") is not None
    assert c.wait("SYS_STATUS", lambda m: m.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK, 3)


def test_wind_pushes_the_vehicle_off_and_the_controller_brings_it_back(make_sim):
    _, c = make_sim("px4")
    start = px4_in_air(c)
    assert c.control(fault="wind", speed_mps=3, direction_deg=270) == {"ok": True}  # from the west
    st = c.until(lambda s: distance_m(start["lat"], start["lon"], s["lat"], s["lon"]) > 1.0, 3)
    assert st["lon"] > start["lon"]  # blown east
    c.until(lambda s: distance_m(start["lat"], start["lon"], s["lat"], s["lon"]) < 0.3, 8)


def test_config_faults_fire_at_their_sim_time(make_sim):
    v = replace(
        default_fleet(1, ready_after_s=READY_S)[0],
        faults=(FaultSpec("battery_drop", 2.0, {"fraction": 0.5}),),
    )
    _, c = make_sim("px4", vehicles=(v,))
    st = c.until(lambda s: s["battery"] < 0.6, 3)
    assert st["sim_time_s"] >= 2.0 and abs(st["battery"] - 0.5) < 1e-3


def test_control_socket_names_what_is_wrong(make_sim):
    sim, _ = make_sim("px4")
    port = sim.control.port
    assert "vehicle" in request(port, {"vehicle": 7, "query": "state"})["error"]
    assert "type" in request(port, {"vehicle": 0, "fault": "meteor"})["error"]
    assert "fraction" in request(port, {"vehicle": 0, "fault": "battery_drop"})["error"]
    assert "check" in request(port, {"vehicle": 0, "fault": "health_fail", "check": "x"})["error"]
    assert request(port, {"query": "vehicles"})["vehicles"][0]["autopilot"] == "px4"
