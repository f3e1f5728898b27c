"""Simulator benchmark (prints figures; not a test).

1. Capacity: how many flying vehicles one simulator process keeps in real time on one core. N grows
   until sim time falls behind wall time (> 2 % or a growing lag) or the process uses a full core
   (psutil). Every vehicle is airborne and flying, PX4 streams at their defaults (~31 msg/s each).
2. Speed-up: the largest factor at which a scripted single-vehicle flight (arm, takeoff, repositions,
   RTL) driven by a plain pymavlink client, sampled by sim time, stays within 1 m of the 1x path.

Run: .venv/bin/python bench/bench_sim.py [--quick]
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import psutil
from pymavlink import mavutil

from agent.sim.config import SimConfig, default_fleet
from agent.sim.control import request
from agent.sim.server import Simulator

mavutil.set_dialect("ardupilotmega")
M = mavutil.mavlink
NAN = math.nan
#: Boot readiness delay of the benchmarked vehicles (sim seconds); the scripted flight arms at 3.5 s.
READY_S = 3.0


# --- 1. capacity ---------------------------------------------------------------------------------
def _capacity_child(n: int, sink_port: int, conn) -> None:
    cfg = replace(
        SimConfig(),
        vehicles=default_fleet(n, ready_after_s=READY_S),
        udp_base=sink_port,
        tcp_base=0,
        speedup=1.0,
    )
    sim = Simulator(cfg)
    sim.open()
    for i, sv in enumerate(sim.vehicles):  # all flying: the expensive case
        v = sv.vehicle
        v.now = 4.0
        v.arm()
        v.kin.on_ground = False
        v.kin.d = -10.0
        v.goto_local(500.0 * math.cos(i), 500.0 * math.sin(i), v.frame.alt0 + 10, None, None)
        # Everything to one unread port (an agent per port would read it): no ICMP storms.
        sv.udp.remote = ("127.0.0.1", sink_port)
    sim.now = 4.0
    conn.send(sim.control.port)
    sim.run()


def measure_capacity(n: int, seconds: float) -> dict:
    sink = mavutil.mavlink_connection("udpin:127.0.0.1:0")  # one port; others go unread, like no agent
    port = sink.port.getsockname()[1]
    parent, child = mp.Pipe()
    proc = mp.Process(target=_capacity_child, args=(n, port, child), daemon=True)
    proc.start()
    ctl = parent.recv()
    ps = psutil.Process(proc.pid)
    time.sleep(1.0)  # warm-up
    t0_sim = request(ctl, {"query": "time"})["sim_time_s"]
    ps.cpu_percent(None)
    t0 = time.monotonic()
    time.sleep(seconds)
    cpu = ps.cpu_percent(None)
    t1_sim = request(ctl, {"query": "time"})
    wall = time.monotonic() - t0
    proc.terminate()
    proc.join(5)
    sink.close()
    ratio = (t1_sim["sim_time_s"] - t0_sim) / wall
    return {"n": n, "cpu_percent": cpu, "sim_per_wall": ratio, "lag_s": t1_sim["lag_s"]}


# --- 2. speed-up ---------------------------------------------------------------------------------
def scripted_flight(speedup: float) -> list[tuple[float, float, float, float]]:
    """Returns (sim s, north m, east m, alt) samples from GLOBAL_POSITION_INT."""
    client = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255)
    port = client.port.getsockname()[1]
    cfg = replace(
        SimConfig(),
        vehicles=default_fleet(1, ready_after_s=READY_S),
        udp_base=port,
        tcp_base=0,
        speedup=speedup,
    )
    sim = Simulator(cfg)
    sim.start()
    lat0, lon0 = cfg.vehicles[0].lat, cfg.vehicles[0].lon
    samples: list[tuple[float, float, float, float]] = []
    state = {"armed": False}

    def pump(pred, timeout_sim: float):
        deadline = time.monotonic() + timeout_sim / speedup + 5
        while time.monotonic() < deadline:
            m = client.recv_match(blocking=True, timeout=0.05)
            if m is None:
                continue
            t = m.get_type()
            if t == "GLOBAL_POSITION_INT":
                n = math.radians(m.lat / 1e7 - lat0) * 6378137.0
                e = math.radians(m.lon / 1e7 - lon0) * 6378137.0 * math.cos(math.radians(lat0))
                samples.append((m.time_boot_ms / 1000.0, n, e, m.alt / 1000.0))
            elif t == "HEARTBEAT":
                state["armed"] = bool(m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
            if pred(m):
                return m
        raise RuntimeError(f"timeout at {speedup}x")

    def command(cmd: int, *p: float) -> None:
        client.mav.command_long_send(1, 1, cmd, 0, *p, *[0.0] * (7 - len(p)))
        ack = pump(lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd, 5)
        assert ack.result == 0, (cmd, ack.result)

    def near(n: float, e: float, alt: float):
        return lambda m: bool(samples) and math.dist(samples[-1][1:], (n, e, alt)) < 0.5

    try:
        pump(lambda m: m.get_type() == "GLOBAL_POSITION_INT" and m.time_boot_ms > 3500, 10)
        command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 13.2)
        pump(lambda m: bool(samples) and samples[-1][3] > 13.1, 20)
        for n, e, alt in ((30.0, 0.0, 15.0), (30.0, 25.0, 18.0), (0.0, 25.0, 12.0)):
            lat = lat0 + math.degrees(n / 6378137.0)
            lon = lon0 + math.degrees(e / (6378137.0 * math.cos(math.radians(lat0))))
            command(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, lat, lon, alt)
            pump(near(n, e, alt), 40)
        command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)
        pump(lambda m: m.get_type() == "HEARTBEAT" and not state["armed"], 120)
    finally:
        sim.stop()
        client.close()
    return samples


def max_deviation(ref: list, run: list) -> float:
    """Largest distance between ``run`` samples and the reference path at the same sim time."""
    worst = 0.0
    j = 0
    for t, n, e, a in run:
        while j + 1 < len(ref) and ref[j + 1][0] < t:
            j += 1
        if j + 1 >= len(ref) or ref[j][0] > t:
            continue
        (t0, n0, e0, a0), (t1, n1, e1, a1) = ref[j], ref[j + 1]
        f = 0.0 if t1 == t0 else (t - t0) / (t1 - t0)
        p = (n0 + f * (n1 - n0), e0 + f * (e1 - e0), a0 + f * (a1 - a0))
        worst = max(worst, math.dist(p, (n, e, a)))
    return worst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="shorter measurements")
    ap.add_argument("--seconds", type=float, default=5.0, help="measurement window per N")
    args = ap.parse_args()
    seconds = 2.0 if args.quick else args.seconds
    print(f"# {' '.join([Path(sys.executable).name, *sys.argv])}  (host: {os.cpu_count()} CPUs)")
    print("## capacity: flying PX4 vehicles in one process at 1x")
    best, cost = 0, 0.0
    for n in (25, 50, 100, 150, 200, 250, 300, 400, 500, 600, 800):
        r = measure_capacity(n, seconds)
        ok = r["sim_per_wall"] >= 0.98 and r["lag_s"] < 0.5 and r["cpu_percent"] < 95
        print(f"N={n:4d}  cpu={r['cpu_percent']:5.1f}%  sim/wall={r['sim_per_wall']:.3f}  "
              f"lag={r['lag_s']:.3f}s  {'real time' if ok else 'LAGS'}")  # fmt: skip
        if not ok:
            break
        best, cost = n, r["cpu_percent"] / 100.0 / n
    print(f"vehicles kept in real time on one core: {best}")
    if best:
        # On a shared host the process may get far less than a core; the CPU cost per vehicle says
        # what a dedicated core would carry.
        print(f"CPU per vehicle: {cost * 1000:.2f} ms per s; a dedicated core: ~{int(1 / cost)} vehicles")

    print("## speed-up: scripted flight vs the 1x path (max deviation at equal sim time)")
    ref = scripted_flight(1.0)
    print(f"1x reference: {len(ref)} samples over {ref[-1][0] - ref[0][0]:.1f} s sim")
    best_s = 1.0
    for s in (5, 10, 20, 50, 100, 200):
        t0 = time.monotonic()
        run = scripted_flight(float(s))
        dev = max_deviation(ref, run)
        ok = dev <= 1.0
        print(
            f"{s:4d}x  max deviation {dev:6.3f} m  wall {time.monotonic() - t0:5.1f} s  {'ok' if ok else '-'}"
        )
        if not ok:
            break
        best_s = s
    print(f"largest speed-up within 1 m of the 1x path: {best_s:g}x")


if __name__ == "__main__":
    main()
