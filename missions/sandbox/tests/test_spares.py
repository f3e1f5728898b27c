"""Spare sandboxes: started ahead of time, handed out alive, replaced when one died waiting."""

from __future__ import annotations

from missions.engine.tests.support import wait_for
from missions.sandbox.process import Spares


def test_a_spare_is_handed_out_and_a_dead_one_is_never() -> None:
    spares = Spares(1)
    first = spares.take()  # none ready yet: started on the spot
    wait_for(lambda: len(spares._spares) == 1, "a spare started")
    waiting = spares._spares[0]
    second = spares.take()
    assert second is waiting and second.alive()
    wait_for(lambda: len(spares._spares) == 1, "the next spare started")
    spares._spares[0].kill()  # a spare that died while it waited
    third = spares.take()
    assert third.alive() and third is not waiting
    wait_for(lambda: len(spares._spares) == 1, "a spare again")
    for box in (first, second, third, spares._spares[0]):
        box.close_input()
        assert box.wait(30) == 0  # a spare whose supervisor lets go of it exits by itself
        box.kill()


def test_warming_up_starts_the_spares_before_any_mission() -> None:
    from missions.engine.api import warm_up
    from missions.sandbox.process import spares

    warm_up()
    wait_for(lambda: len(spares()._spares) >= 1 and spares()._spares[0].alive(), "a spare started")
