"""Faults injected into the real simulator, seen through the real agent over ROS 2."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.isolation import free_port
from tests.ros_probe import wait_until
from tests.support.fleet import ROOT, distance_m, flying_stack
from tests.support.keys import agent_key_yaml
from tests.support.present import present

DRONE = "drone01"


def take_off(probe, alt: float = 8) -> None:
    arm = probe.send(DRONE, "arm")
    probe.wait_state(arm, "success", 15)
    takeoff = probe.send(DRONE, "takeoff", alt=alt)
    probe.wait_state(takeoff, "finish", 60)


def test_battery_drop_and_gps_loss_show_in_telemetry(tmp_path):
    with flying_stack(tmp_path, "px4", drone_id=DRONE) as (sim, _agent, probe):
        sim.fault(fault="battery_drop", fraction=0.1)
        probe.wait_telemetry(
            DRONE, lambda t: t["battery"]["remaining_percent"] <= 0.11, 10, "battery at 10 %"
        )
        sim.fault(fault="gps_loss", duration_s=3)
        probe.wait_telemetry(
            DRONE, lambda t: t["gpsInfo"]["fixType"] in ("no_gps", "no_fix"), 10, "no GPS fix"
        )
        probe.wait_telemetry(DRONE, lambda t: t["gpsInfo"]["fixType"] == "fix_3d", 20, "the fix to come back")


# Fault durations are simulated seconds: 40 s at the 4x speed-up is 10 s of silence, past the
# driver's 3 s heartbeat watchdog. A reboot is shorter than that and is seen from the boot time.
@pytest.mark.parametrize(
    "fault, long_silence", [({"fault": "link_loss", "duration_s": 40}, True), ({"fault": "reboot"}, False)]
)
def test_a_lost_flight_controller_is_reported_and_recovered(tmp_path, fault, long_silence):
    with flying_stack(tmp_path, "ardupilot", drone_id=DRONE) as (sim, _agent, probe):
        sim.fault(**fault)
        probe.wait_system(DRONE, "disconnect", 20)
        if long_silence:
            during = probe.send(DRONE, "arm")
            assert "disconnected" in probe.wait_state(during, "failure", 10)["reason"]
        wait_until(
            lambda: probe.system_states(DRONE)[-2:] == ["disconnect", "connect"], 40, "the reconnection"
        )
        # Streams are requested again after the reconnection: telemetry keeps flowing, and once the
        # rebooted autopilot has a fix and a home again it arms.
        probe.wait_telemetry(DRONE, lambda t: t["home"] is not None, 30, "telemetry after reconnection")
        probe.arm_when_ready(DRONE)


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_rc_takeover_cancels_the_command_and_reports_manual_control(tmp_path, autopilot):
    with flying_stack(tmp_path, autopilot, drone_id=DRONE) as (sim, _agent, probe):
        take_off(probe)
        home = present(probe.latest(DRONE))["home"]
        goto = probe.send(DRONE, "goto", lat=home["lat"] + 0.0005, lon=home["lon"], alt=home["alt"] + 8)
        probe.wait_state(goto, "start", 10)
        sim.fault(fault="rc_takeover", duration_s=600)
        probe.wait_system(DRONE, "start_manual", 15)
        probe.wait_state(goto, "cancel", 10)
        # While the pilot holds the sticks the autopilot refuses, and the agent says why.
        refused = probe.send(DRONE, "goto", lat=home["lat"], lon=home["lon"], alt=home["alt"] + 8)
        assert probe.wait_state(refused, "failure", 10)["reason"]
        # The pilot hands back; the operator takes control again through the platform.
        sim.fault(fault="rc_takeover", clear=True)
        again = probe.send(DRONE, "goto", lat=home["lat"], lon=home["lon"], alt=home["alt"] + 8)
        probe.wait_state(again, "start", 10)
        probe.wait_system(DRONE, "stop_manual", 10)
        probe.wait_state(again, "finish", 60)


def test_a_failing_health_check_refuses_arming_with_the_autopilots_reason(tmp_path):
    with flying_stack(tmp_path, "ardupilot", drone_id=DRONE) as (sim, _agent, probe):
        sim.fault(fault="health_fail", check="accel")
        probe.wait_telemetry(DRONE, lambda t: "accelerometer" in t["healthFail"], 10, "the failed check")
        arm = probe.send(DRONE, "arm")
        failure = probe.wait_state(arm, "failure", 15)
        assert "PreArm" in failure["reason"] or "accel" in failure["reason"].lower(), failure
        assert sim.truth()["armed"] is False


def test_wind_does_not_stop_a_goto_from_reaching_its_target(tmp_path):
    with flying_stack(tmp_path, "px4", drone_id=DRONE) as (sim, _agent, probe):
        sim.fault(fault="wind", speed_mps=4.0, direction_deg=90)
        take_off(probe)
        home = present(probe.latest(DRONE))["home"]
        target = {"lat": home["lat"] + 0.0003, "lon": home["lon"], "alt": home["alt"] + 8}
        goto = probe.send(DRONE, "goto", **target)
        probe.wait_state(goto, "finish", 90)
        truth = sim.truth()
        assert distance_m(truth["lat"], truth["lon"], target["lat"], target["lon"]) <= 0.5


@pytest.mark.parametrize("action, mode_prefix", [("return", "rtl"), ("land", "land")])
def test_silent_ground_triggers_the_configured_link_loss_action(tmp_path, action, mode_prefix):
    settings = {"linkLossTimeoutS": 2, "linkLossAction": action}
    with flying_stack(tmp_path, "px4", drone_id=DRONE, **settings) as (sim, _agent, probe):
        probe.heartbeat()
        take_off(probe)
        # No heartbeat any more: the agent must act by itself once, and say so.
        wait_until(
            lambda: any(s.get("state") == "link_loss" for s in probe.statuses), 20, "a link_loss status"
        )
        status = next(s for s in probe.statuses if s.get("state") == "link_loss")
        assert status["action"] == action
        wait_until(lambda: mode_prefix in sim.truth()["mode"].lower(), 10, f"the {action} mode")


def test_the_agent_exits_with_a_clear_message_when_no_flight_controller_answers(tmp_path):
    cfg = tmp_path / "cfg.yml"
    cfg.write_text(f"port: udp://127.0.0.1:{free_port()}\nconnectTimeoutS: 2\n{agent_key_yaml(DRONE)}")
    result = subprocess.run(
        [sys.executable, "-m", "agent", DRONE, "-c", str(cfg)],
        check=False,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 1
    assert "flight controller" in (result.stdout + result.stderr).lower()


@pytest.mark.parametrize(
    "content, named",
    [("maxSpeed: -3\n", "maxSpeed"), ("telemetryRate: 100\n", "telemetryRate"), ("port: [1\n", "cfg.yml"),
     ("port: ftp://x\n", "port")],
)  # fmt: skip
def test_a_bad_configuration_exits_with_status_2_and_one_line_naming_it(tmp_path, content, named):
    cfg = tmp_path / "cfg.yml"
    cfg.write_text(content)
    result = subprocess.run(
        [sys.executable, "-m", "agent", DRONE, "-c", str(cfg)],
        check=False,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and named in lines[0], result.stderr
