"""Fire perimeter tracing: a drone with a temperature sensor searches an area in a lawnmower sweep
until a reading is above DETECT_TEMP, then flies around the heat along the TARGET_TEMP contour until
it is back where the trace started, and flies home.

The trace steers each STEP by a PID controller on the temperature error (reading - TARGET_TEMP):
too hot turns the drone clockwise, away from the heat on its left; too cold turns it towards it.
The loop is closed once the drone, having gone LEAVE_RADIUS from the trace's start, comes back
within CLOSE_RADIUS of it. If the sweep ends without a reading above DETECT_TEMP, the drone flies
home all the same.
"""

TARGET_TEMP = 40  # °C: the contour to trace
DETECT_TEMP = 37  # °C: a reading above it ends the search
SEARCH_WIDTH = 30 * m  # the search sweep: across, to the drone's right ...
SEARCH_LENGTH = 40 * m  # ... and ahead
SEARCH_STEPS_ACROSS = 2
SEARCH_STEPS_AHEAD = 3
HEIGHT = 3 * m  # above home
SEARCH_SPEED = 5 * m / s
STEP = 4 * m  # each move of the trace
TRACE_SPEED = 10 * m / s
# The PID gains: degrees of turn per °C of error, per °C of the error summed over the steps, per °C
# of its change since the last step.
P_GAIN = 8
I_GAIN = 0.01
D_GAIN = 10
LEAVE_RADIUS = 7 * m
CLOSE_RADIUS = 5 * m


def search(d):
    """The lawnmower sweep: legs across (to the drone's right, then back), a step ahead between."""
    across = d.heading + 90 * deg
    for leg in range(SEARCH_STEPS_AHEAD + 1):
        if leg % 2 == 1:  # still facing along the leg across: ahead is on the left
            move(d, left=SEARCH_LENGTH / SEARCH_STEPS_AHEAD, speed=SEARCH_SPEED)
        elif leg > 0:  # facing back along the last leg: ahead is on the right
            move(d, right=SEARCH_LENGTH / SEARCH_STEPS_AHEAD, speed=SEARCH_SPEED)
        turn(d, to=across if leg % 2 == 0 else across + 180 * deg)
        for _ in range(SEARCH_STEPS_ACROSS):
            move(d, forward=SEARCH_WIDTH / SEARCH_STEPS_ACROSS, speed=SEARCH_SPEED)


def trace(d, start):
    """Around the heat along the TARGET_TEMP contour, back to ``start``."""
    error_sum = 0
    previous = None
    left_start = False
    steps = 0
    while True:
        wait(d)  # a reading taken where the drone is now
        error = d.sensor.temperature - TARGET_TEMP
        error_sum += error
        change = 0 if previous is None else error - previous
        previous = error
        turn_by = P_GAIN * error + I_GAIN * error_sum + D_GAIN * change
        move(d, to=d.target(STEP, d.heading + turn_by * deg), yaw=None, speed=TRACE_SPEED)
        steps += 1
        if not left_start:
            left_start = d.distance(start) > LEAVE_RADIUS
        elif d.distance(start) < CLOSE_RADIUS:
            log(f"perimeter traced in {steps} steps")
            return


d = assign(temperature)
arm(d)
takeoff(d, HEIGHT)
sweep = run(lambda: search(d))
while sweep.running:
    if d.sensor.temperature > DETECT_TEMP:
        stop(sweep)
        log(f"{d.sensor.temperature} °C: tracing the {TARGET_TEMP} °C contour")
        trace(d, d.position)
        break
    wait(d)
else:
    log(f"no reading above {DETECT_TEMP} °C in the area")
home(d)
