"""Every command verb against the real stack: bridge, agents, simulated PX4 vehicles (4x)."""

from __future__ import annotations

import pytest

from missions.engine.api import Cause, MissionStatus
from missions.engine.tests.flying import FlyingFleet
from missions.engine.tests.support import run

DRONES = 2


def test_arm_takeoff_move_land_flies_the_drone_and_finishes(fleet: FlyingFleet) -> None:
    outcome, rec = run(
        """
        d = assign("drone01")
        arm(d)
        takeoff(d, 4 * m)
        log("up at", d.position.relative_alt)
        start = d.position
        move(d, forward=10 * m, speed=4 * m / s)
        log("moved", distance(start, d))
        land(d)
        """,
        fleet.client,
    )
    assert (outcome.status, outcome.cause) == (MissionStatus.FINISHED, Cause.SUCCESS), (outcome, rec.texts())
    texts = rec.texts("main")
    assert texts[0].startswith("up at 4") or texts[0].startswith("up at 3.")
    moved = float(texts[1].split()[1])
    assert moved == pytest.approx(10, abs=1.0)
    truth = fleet.sim("drone01").truth()
    assert truth["landed"] in ("on_ground", True) or truth["relative_alt"] < 0.5, truth
