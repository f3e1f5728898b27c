"""Stopping from speed: how far each autopilot flies after the agent asks it to stop, and how.

    .venv/bin/python bench/flight_stops.py [--speed 5] [--speedup 2]

Flies the real simulator with the agent's drivers (no ROS 2): for PX4 and ArduPilot, a goto east at
``--speed`` m/s cancelled with ``hold()``, and an offboard velocity east stopped with
``stop_offboard()``. Prints, from the simulator's ground truth, the distance flown after the stop,
how far the vehicle came back afterwards and the largest heading change. Not a test (the test with
its bounds is agent/mavlink/tests/test_stopping.py); run it against another commit to compare.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from agent.mavlink.driver import GlobalTarget, Setpoint  # noqa: E402
from agent.mavlink.factory import open_flight_controller  # noqa: E402
from agent.mavlink.tests.simulator import (  # noqa: E402
    offset,
    ready,
    start_simulator,
    stop_at_speed,
    take_off,
)

TRANSPORT = {"px4": "udp", "ardupilot": "tcp"}


def measure(autopilot: str, how: str, speed_mps: float, speedup: float) -> str:
    sim = start_simulator(autopilot, speedup=speedup)
    fc = open_flight_controller(sim.url(TRANSPORT[autopilot]))
    try:
        fc.start()
        if not fc.wait_connected(15.0):
            raise RuntimeError(f"no {autopilot} heartbeat")
        ready(fc)
        take_off(fc, 10.0)
        if how == "cancel":
            target = offset(fc.state().position, 0.0, 150.0, 0.0)
            fc.goto(GlobalTarget(target.lat_deg, target.lon_deg, target.alt_amsl_m, 90.0, speed_mps))
            stop = stop_at_speed(sim, fc, fc.hold, speed_mps)
        else:
            fc.start_offboard(Setpoint("velocity_ned", east_mps=speed_mps, yaw_deg=90.0))
            stop = stop_at_speed(sim, fc, fc.stop_offboard, speed_mps)
    finally:
        fc.close()
        sim.stop()
    return (
        f"{autopilot:9s} {how:13s} flown after the stop {stop.travelled_m:6.2f} m  "
        f"came back {stop.flew_back_m:5.2f} m  heading change {stop.heading_change_deg:6.1f} deg"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speed", type=float, default=5.0, help="m/s when the stop is asked for (default 5)")
    parser.add_argument("--speedup", type=float, default=2.0, help="simulator speed-up (default 2)")
    args = parser.parse_args()
    print(f"# python bench/flight_stops.py --speed {args.speed:g} --speedup {args.speedup:g}")
    for autopilot in ("px4", "ardupilot"):
        for how in ("cancel", "stop_offboard"):
            print(measure(autopilot, how, args.speed, args.speedup), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
