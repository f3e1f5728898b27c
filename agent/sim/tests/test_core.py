"""Determinism with a seed, speed-up, and the physics/battery building blocks."""

from __future__ import annotations

import math
import time
from dataclasses import replace

from pymavlink import mavutil

from agent.sim.battery import Battery
from agent.sim.config import BATTERY_PRESETS, SimConfig, default_fleet
from agent.sim.physics import Kinematics
from agent.sim.server import Simulator
from agent.sim.tests.conftest import READY_S, M

NAN = math.nan


def scripted_flight(seed: int) -> list[tuple[float, float, float, float]]:
    """Commands over real UDP at fixed sim times, the sim stepped by hand; returns the sampled path."""
    listen = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255)
    port = listen.port.getsockname()[1]
    vehicles = default_fleet(1, ready_after_s=READY_S)
    cfg = replace(SimConfig(), vehicles=vehicles, udp_base=port, tcp_base=0, seed=seed)
    sim = Simulator(cfg)
    sim.open()
    v = sim.vehicles[0].vehicle
    path = []

    def run(seconds: float) -> None:
        for i in range(round(seconds / cfg.step_s)):
            sim.step(cfg.step_s)
            if i % 25 == 0:
                path.append((round(sim.now, 3), v.kin.n, v.kin.e, v.alt_amsl))

    def send(command: int, *p: float) -> None:
        listen.mav.command_long_send(1, 1, command, 0, *p, *[0.0] * (7 - len(p)))
        sim.service(0.5)  # delivered at this step boundary
        assert listen.recv_match(type="COMMAND_ACK", blocking=True, timeout=1).result == 0

    try:
        run(4.0)
        assert listen.recv_match(type="HEARTBEAT", blocking=True, timeout=1) is not None
        send(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        send(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 13.2)
        run(6.0)
        send(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, 40.63370, -8.66060, 15)
        v.set_wind(2.0, 45.0)
        run(8.0)
        send(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)
        run(25.0)
        path.append((v.satellites, 0, 0, 0))
    finally:
        listen.close()
        sim.close()
    return path


def test_the_same_seed_and_commands_give_the_same_path():
    first, second = scripted_flight(7), scripted_flight(7)
    assert first == second
    assert max(p[3] for p in first[:-1]) > 14.9  # it did fly


def test_sim_time_runs_at_wall_time_times_the_speedup(make_sim):
    _sim, c = make_sim("px4", speedup=20.0)
    c.heartbeat()
    t0_sim, t0 = c.control(query="time")["sim_time_s"], time.monotonic()
    beats = 0
    deadline = t0 + 1.0  # long enough that a late wake-up of a busy machine (tens of ms) is noise
    while time.monotonic() < deadline:
        if c.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.05):
            beats += 1
    elapsed_sim = c.state()["sim_time_s"] - t0_sim
    wall = time.monotonic() - t0
    assert abs(elapsed_sim / wall - 20.0) < 3.0
    # 1 Hz of sim time (~20 Hz of wall time), counted against the sim time that passed: the
    # simulator catches up after a late turn, heartbeats included.
    assert abs(beats - elapsed_sim) <= 2, (beats, elapsed_sim)


def test_kinematics_respect_speed_climb_and_accel_limits():
    k = Kinematics(max_speed=12, accel_xy=3, max_up=3, max_down=1.5)
    k.on_ground = False
    k.d = -10.0
    k.hold_here()
    k.t_n, k.h_speed = 1000.0, 5.0
    k.t_d = -40.0
    top_v = top_climb = top_acc = 0.0
    prev = 0.0
    for _ in range(1000):
        k.step(0.02, True)
        top_v = max(top_v, k.ground_speed())
        top_climb = max(top_climb, -k.vd)
        top_acc = max(top_acc, (k.ground_speed() - prev) / 0.02)
        prev = k.ground_speed()
    assert 4.99 < top_v <= 5.0 + 1e-9
    assert 2.99 < top_climb <= 3.0 + 1e-9
    assert top_acc <= 3.0 + 1e-6


def test_jmavsim_battery_drains_linearly_to_its_floor_and_refills_after_landing():
    b = Battery(BATTERY_PRESETS["jmavsim"])
    for _ in range(150):
        b.step(0.1, armed=True, metres=0.0)
    assert abs(b.fraction - 0.75) < 1e-6  # 15 s of a 60 s full drain
    for _ in range(600):
        b.step(0.1, armed=True, metres=0.0)
    assert abs(b.fraction - 0.51) < 1e-9
    b.landed_and_disarmed()
    assert b.fraction == 1.0
