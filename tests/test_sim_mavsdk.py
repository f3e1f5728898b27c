"""The simulator's PX4 personality flown by an independent client: MAVSDK-Python (its wheel embeds
the MAVSDK C++ library; no server process, no network beyond loopback).

One flight through what a MAVSDK script does with PX4 SITL: connect, wait for health, read and write
typed parameters, arm, take off, go to a location, fly offboard, upload a mission, start it and
download it again, return to launch and land. Every step is checked against the simulator's ground
truth, not against MAVSDK's own view.
"""

from __future__ import annotations

import asyncio
import math
import time

import pytest
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.info import InfoAsync
from mavsdk.asyncio.plugins.mission import MissionAsync, MissionItem, MissionPlan
from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

from tests.support.fleet import Simulator, distance_m

SPEEDUP = 4.0
NAN = math.nan
HOME = (40.633490, -8.660815)


def offset(north_m: float, east_m: float) -> tuple[float, float]:
    lat = HOME[0] + math.degrees(north_m / 6378137.0)
    lon = HOME[1] + math.degrees(east_m / (6378137.0 * math.cos(math.radians(HOME[0]))))
    return lat, lon


def waypoint(lat: float, lon: float, rel_alt: float) -> MissionItem:
    return MissionItem(
        lat, lon, rel_alt, 5.0, True, NAN, NAN, MissionItem.CameraAction.NONE, NAN, NAN, 1.0, NAN, NAN,
        MissionItem.VehicleAction.NONE,
    )  # fmt: skip


async def until(what: str, check, timeout_s: float, poll_s: float = 0.1):
    """Poll ``check`` (sync or async) until it returns something truthy; fail naming ``what``."""
    deadline = time.monotonic() + timeout_s
    last = None
    while time.monotonic() < deadline:
        last = check()
        if asyncio.iscoroutine(last):
            last = await last
        if last:
            return last
        await asyncio.sleep(poll_s)
    pytest.fail(f"{what} not reached within {timeout_s} s (last: {last})")


async def fly(sim: Simulator) -> None:
    udp, _tcp = sim.ports[0]
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as drone:
        await drone.add_any_connection(f"udpin://127.0.0.1:{udp}")
        system = await drone.first_autopilot(timeout_s=15)
        assert system is not None, "MAVSDK found no autopilot"
        info, param, tel = InfoAsync(system), ParamAsync(system), TelemetryAsync(system)
        action, offboard, mission = ActionAsync(system), OffboardAsync(system), MissionAsync(system)

        version = await info.get_version()
        assert (version.flight_sw_major, version.flight_sw_minor, version.flight_sw_patch) == (1, 15, 2)
        # Typed parameters: INT32 bytewise, FLOAT as is, each read with the getter of its type.
        assert await param.get_param_int("MAV_SYS_ID") == 1
        await param.set_param_float("RTL_RETURN_ALT", 15.0)
        await action.set_takeoff_altitude(5.0)
        assert await action.get_takeoff_altitude() == pytest.approx(5.0)

        health = await until("health", lambda: _armable(tel), 30)
        assert health.is_home_position_ok
        await action.arm()
        await action.takeoff()
        await until("takeoff done", lambda: sim.truth()["mode"] == "AUTO.LOITER", 20)
        assert sim.truth()["relative_alt"] == pytest.approx(5.0, abs=0.2)

        lat, lon = offset(25.0, 0.0)
        home_amsl = sim.truth()["home"]["alt_amsl"]
        await action.goto_location(lat, lon, home_amsl + 8.0, 0.0)
        await until("goto", lambda: _near(sim, lat, lon, 1.5), 30)
        assert sim.truth()["relative_alt"] == pytest.approx(8.0, abs=0.6)

        # Offboard: setpoints first (PX4 refuses offboard without them), then 10 m east.
        here = sim.truth()
        origin = here["origin"]
        north = distance_m(origin["lat"], origin["lon"], here["lat"], origin["lon"])
        down = -(here["alt_amsl"] - origin["alt_amsl"])
        await offboard.set_position_ned(PositionNedYaw(north, 10.0, down, 90.0))
        await offboard.start()
        await until("offboard mode", lambda: sim.truth()["mode"] == "OFFBOARD", 10)
        target = offset(north, 10.0)
        await until("offboard position", lambda: _near(sim, *target, 1.0), 30)
        await offboard.stop()

        # A mission: upload, start, fly to its end, and read it back.
        points = [offset(25, 25), offset(0, 25), offset(0, 10)]
        plan = MissionPlan([waypoint(la, lo, 10.0) for la, lo in points])
        await mission.upload_mission(plan)
        await mission.start_mission()
        await until("mission mode", lambda: sim.truth()["mode"] == "AUTO.MISSION", 10)
        await until("the mission's end", mission.is_mission_finished, 90, poll_s=0.3)
        assert _near(sim, *points[-1], 2.5)
        downloaded = await mission.download_mission()
        got = [(i.latitude_deg, i.longitude_deg, i.relative_altitude_m) for i in downloaded.mission_items]
        for (la, lo), (gla, glo, galt) in zip(points, got, strict=True):
            assert distance_m(la, lo, gla, glo) < 0.05 and galt == pytest.approx(10.0)

        # Return: climbs to RTL_RETURN_ALT and heads home; land before it does, near home.
        await action.return_to_launch()
        await until("return mode", lambda: sim.truth()["mode"] == "AUTO.RTL", 10)
        await until("near home", lambda: _near(sim, *HOME, 3.0), 60)
        assert sim.truth()["relative_alt"] > 12.0
        await action.land()
        await until("landed and disarmed", lambda: not sim.truth()["armed"], 60)
        assert sim.truth()["landed"]


async def _armable(tel: TelemetryAsync):
    health = await tel.health()
    return health if health.is_armable and health.is_global_position_ok else None


def _near(sim: Simulator, lat: float, lon: float, within_m: float) -> bool:
    st = sim.truth()
    return distance_m(st["lat"], st["lon"], lat, lon) < within_m


def test_mavsdk_flies_the_px4_personality_end_to_end():
    sim = Simulator(["px4"], speedup=SPEEDUP, ready_after_s=2.0)
    try:
        asyncio.run(asyncio.wait_for(fly(sim), timeout=240))
    finally:
        sim.stop()
