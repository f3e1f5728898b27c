"""Two drones at once: both arm and take off together, move together (one FORWARD, the other to
its LEFT), and land together. Each step is a pair of subroutines the mission waits for."""

FORWARD = 10 * m  # how far the first drone moves ahead
LEFT = 5 * m  # how far the second drone moves to its left
SPEED = None  # of the moves, e.g. 2 * m / s; None: the drones' own


def dispatch(d):
    arm(d)
    takeoff(d)


first, second = assign(ANY, ANY)
wait(*run(lambda: dispatch(first), lambda: dispatch(second)))
wait(*run(lambda: move(first, forward=FORWARD, speed=SPEED), lambda: move(second, left=LEFT, speed=SPEED)))
wait(*run(lambda: land(first), lambda: land(second)))
