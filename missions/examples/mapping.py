"""Mapping: one drone sweeps a rectangle in parallel legs (a lawnmower path), then lands.

The area starts where the drone is (or at START, when one is given) and lies ahead of it and to its
right: each leg runs WIDTH across, first to the drone's right, then back, in STEPS_ACROSS moves
(the drone stops at each); between two legs it moves LENGTH / STEPS_AHEAD further ahead, so it flies
STEPS_AHEAD + 1 legs. The stops are planned once, from where the sweep starts and the way the drone
faces there, and each move flies to the next planned stop: a move ends within the agent's acceptance
radius of its target, so moves relative to wherever the last one ended would let the legs drift, and
a replacement drone (which arrives near, not at, the tired one) would carry the drift on.

With REPLACE_BELOW (a battery fraction), a drone whose battery has fallen below it before a move is
replaced: the closest free drone flies to where it is, facing the same way, and carries on the sweep,
while the tired one flies home (a lazy replacement: checked only between moves, by the mission
itself rather than by a plugin).
"""

WIDTH = 100 * m  # across, to the drone's right
LENGTH = 80 * m  # ahead of the drone
STEPS_ACROSS = 2  # moves per leg
STEPS_AHEAD = 4  # steps between legs: STEPS_AHEAD + 1 legs
HEIGHT = 5 * m  # above home
SPEED = 5 * m / s
START = None  # a place to fly to before the sweep, e.g. point(40.6335, -8.6606)
REPLACE_BELOW = None  # a battery fraction, e.g. 0.4; None never replaces the drone


def fly(d, place):
    """One move of the sweep, to a planned stop, by a fresh drone when the battery is below
    REPLACE_BELOW."""
    if REPLACE_BELOW is not None and d.battery < REPLACE_BELOW:
        tired = f"{d.id} at {round(d.battery * 100)}%"
        replace(d)
        log(f"{tired} replaced by {d.id}")
    move(d, to=place, speed=SPEED)


def map_area(d, width, length, steps_across, steps_ahead, *, start=None):
    """The sweep: legs across (to the drone's right, then back), a step ahead between legs, every
    stop measured from where the sweep starts (its place, altitude and heading)."""
    if start is not None:
        move(d, to=start, speed=SPEED)
    origin = d.position
    across = d.heading + 90 * deg
    for leg in range(steps_ahead + 1):
        log(f"leg {leg + 1} of {steps_ahead + 1} by {d.id}")
        ahead = origin.forward(leg * length / steps_ahead)
        outward = leg % 2 == 0  # even legs run to the right of the start, odd ones back
        if leg > 0:  # the step ahead, at the side where the last leg ended
            fly(d, ahead.right(0 * m if outward else width))
        turn(d, to=across if outward else across + 180 * deg)
        for step in range(1, steps_across + 1):
            stops = step if outward else steps_across - step
            fly(d, ahead.right(stops * width / steps_across))


d = assign(ANY)
arm(d)
takeoff(d, HEIGHT)
map_area(d, WIDTH, LENGTH, STEPS_ACROSS, STEPS_AHEAD, start=START)
land(d)
