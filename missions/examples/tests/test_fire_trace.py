"""The fire trace example (missions/examples/fire_trace.py) on the real stack, with the simulated
temperature sensor: it finds the heat, follows the 40 °C contour around it and closes its loop.

The vehicles fly at 4x, not the 8x of the other examples: at 8x the sensor's readings (every 50 ms
of the host's time) lie twice as far apart along the drone's path, too far for the contour (the loop
closed 8.2 m from its start, against the 6.5 m allowed).
"""

from __future__ import annotations

import itertools

from agent.geo import angle_difference_deg, bearing_deg, body_to_ned, offset_ned
from agent.mavlink.vehicle import GlobalPosition
from missions.engine.tests.flying import FlyingFleet
from missions.examples.tests.recorded import WAYPOINT_M, apart, fly, tracks
from tests.support.present import present

DRONES = 1
SPEEDUP = 4.0

#: The heat source: 60 °C at its centre, falling linearly to the 20 °C around it at 50 m, so the
#: 40 °C contour the fire trace follows is the circle of 25 m around it.
HEAT = {"radius": 50, "temp": 60}
ENVIRONMENT_C = 20
CONTOUR_M = 25.0
#: How far from the contour the trace may stray. Each step is 4 m with a turn decided on the
#: reading before it, so the drone zigzags across the contour; holding a circle of 25 m takes a
#: steady left turn of about 9° a step, which the controller (8° per °C) holds with the drone
#: about 1.2 °C cold, 1.4 m outside; and the trace begins where a reading first passed 37 °C,
#: up to 28.75 m out. Measured: see the assertions' messages (printed when the test passes).
CONTOUR_TOLERANCE_M = 4.0


def test_fire_trace_follows_the_40_degree_contour_around_the_heat_and_closes_its_loop(
    fleet: FlyingFleet,
) -> None:
    here = present(fleet.client.drone("drone01")).telemetry
    assert here is not None
    # The heat 26 m ahead and 20 m to the right of the drone: the search's first leg (to the
    # right) passes it 26 m away, crossing 37 °C on the way.
    north, east = body_to_ned(20.0, 26.0, here["heading"])
    position = here["position"]
    heat = offset_ned(GlobalPosition(position["lat"], position["lon"], position["alt"]), north, east)
    fleet.attach_temperature(
        "drone01",
        environment_c=ENVIRONMENT_C,
        heat_sources=[{"coords": {"lat": heat.lat_deg, "lon": heat.lon_deg}, **HEAT}],
        rate_ms=50,
    )
    mission, _ = fly(fleet, "fire_trace")
    texts = mission.recorder.texts("main")
    assert any(t.endswith("°C: tracing the 40 °C contour") for t in texts), texts
    traced = [t for t in texts if t.startswith("perimeter traced in ")]
    assert len(traced) == 1, texts
    begin = next(e["at_ms"] for e in mission.recorder.logs if "tracing" in e["text"])
    end = next(e["at_ms"] for e in mission.recorder.logs if e["text"].startswith("perimeter traced"))

    track = tracks(fleet, mission)["drone01"]
    trace = [m["position"] for m in track if begin <= m["timestamp"] <= end]
    centre = {"lat": heat.lat_deg, "lon": heat.lon_deg}
    ranges = [apart(p, centre) for p in trace]
    figures = f"{len(trace)} messages {min(ranges):.1f}-{max(ranges):.1f} m from the heat"
    figures += f", mean {sum(ranges) / len(ranges):.2f} m"
    assert all(abs(r - CONTOUR_M) <= CONTOUR_TOLERANCE_M for r in ranges), figures
    # Around the heat once: the bearing from the heat turns through a whole circle, less the arc
    # between the trace's start and the point within 5 m of it where the loop closed.
    bearings = [bearing_deg(heat.lat_deg, heat.lon_deg, p["lat"], p["lon"]) for p in trace]
    swept = sum(angle_difference_deg(a, b) for a, b in itertools.pairwise(bearings))
    assert abs(swept) >= 330, (swept, figures)
    assert apart(trace[0], trace[-1]) < 5 + WAYPOINT_M, figures  # closed within 5 m of its start
    assert track[-1]["armed"] is False
    assert apart(track[-1]["position"], track[-1]["home"]) < 2  # and flew home (where it armed)
    print(figures, f"swept {swept:.0f}°")
