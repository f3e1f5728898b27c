"""Synchronised drones: drone01 takes off, and only once it is up does drone02 arm and take off.

Each drone runs in a subroutine of its own; the first sets ``channel.done`` after its takeoff, and
the second's first line reads it, which waits until it is set. Then each flies its zigzag (LEGS
moves, each across and ahead) and lands.
"""

LEGS = 6  # moves of each drone's zigzag


def routine1():
    arm(drone01)
    takeoff(drone01, 5 * m)
    channel.done = True  # drone02 may go
    for _ in range(LEGS):
        move(drone01, left=12 * m, forward=3 * m)
    land(drone01)


def routine2():
    channel.done  # waits for routine1's takeoff
    arm(drone02)
    takeoff(drone02, 2 * m)
    for _ in range(LEGS):
        move(drone02, right=30 * m, forward=5 * m)
    land(drone02)


drone01, drone02 = assign("drone01", "drone02")
wait(*run(routine1, routine2))
