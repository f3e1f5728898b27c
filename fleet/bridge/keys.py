"""Redis key names shared by the bridge and the fleet client (docs/ground-contract.md)."""

from __future__ import annotations

PREFIX = "fd:"
DRONES = f"{PREFIX}drones"
COMMANDS = f"{PREFIX}commands"
#: Mission assignment requests (assign/release), answered on the request's ``reply`` list.
REQUESTS = f"{PREFIX}requests"
EVENTS = f"{PREFIX}events"
#: Every telemetry message of one Redis pipeline, for the web processes (fleet/bridge/batch.py).
TELEMETRY_BATCH = f"{PREFIX}telem-batch"
COUNTERS = f"{PREFIX}bridge:counters"
ALIVE = f"{PREFIX}bridge:alive"
#: A key without expiry, set by the bridge at start: found missing later, Redis has lost the live
#: state (restarted empty, flushed) and the bridge writes it all again (fleet/bridge/redis_writer.py).
EPOCH = f"{PREFIX}bridge:epoch"
#: The lock every mission's assignment holds (missions/engine/assignment.py).
MISSION_ASSIGN_LOCK = f"{PREFIX}missions:assign-lock"
#: Counters of the mission side (a hash, like the bridge's): ``end_requests.malformed``.
MISSION_COUNTERS = f"{PREFIX}missions:counters"
#: Entries a mission's end stream keeps at most (a mission gets one per drone assignment and one
#: per lost sensor: far fewer), and how long it lives after its last entry (longer than any
#: mission may run, ``FLEETDECK_MISSION_WALL_S`` being 6 h by default).
MISSION_END_MAXLEN = 1000
MISSION_END_TTL_S = 7 * 24 * 3600


def record(drone_id: str) -> str:
    return f"{PREFIX}drone:{drone_id}:record"


def telem(drone_id: str) -> str:
    return f"{PREFIX}drone:{drone_id}:telem"


def telem_channel(drone_id: str) -> str:
    return f"{PREFIX}telem:{drone_id}"


# A command is named by its drone and its cmdId: clients choose cmdIds (often counters from 1),
# so two clients commanding two drones must never read each other's statuses. Drone ids hold no
# ":" (schemas.DRONE_ID_PATTERN), so the drone is always the first segment.


def cmd_channel(drone_id: str, cmd_id: str) -> str:
    return f"{PREFIX}cmd:{drone_id}:{cmd_id}"


def cmd_reply(drone_id: str, cmd_id: str) -> str:
    """The list where the bridge RPUSHes a command's statuses when its sender asked to wait."""
    return f"{PREFIX}cmdreply:{drone_id}:{cmd_id}"


def mission_end(mission_id: str) -> str:
    """The stream of one mission's end requests (fleet/domain/mission_end.py), which the bridge
    appends to and the mission reads from its start: nothing is missed by a late reader."""
    return f"{PREFIX}missions:{mission_id}:end"


def reply(request_id: str) -> str:
    return f"{PREFIX}reply:{request_id}"


def throttle(ident: str) -> str:
    """The API's command throttle: one sorted set of request times per user (fleet/api/throttling.py)."""
    return f"{PREFIX}throttle:cmd:{ident}"
