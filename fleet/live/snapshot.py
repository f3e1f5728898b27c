"""The fleet as a new websocket client first sees it: every drone's record and latest telemetry,
read from Redis in one call, as the frames of fleet.live.coalesce.snapshot_frames.

One ``EVAL`` of :data:`READ_FLEET` returns the whole fleet as one string, each drone's id, record
and telemetry separated by NUL characters (which JSON text cannot hold unescaped, so no value
contains one). redis-py parses replies in Python here (no hiredis): ``SMEMBERS`` then ``MGET`` of
2,000 values took 35-42 ms of the web process's CPU for 1,000 drones, on the event loop every
websocket shares, before the first frame of the snapshot could leave; one string of 1.3 MB costs it
~3 ms, and Redis ~2 ms to gather. The read is also atomic: no bridge write falls between the set of
drones and their values.
"""

from __future__ import annotations

import redis.asyncio as aioredis

from fleet.bridge import keys
from fleet.live.coalesce import drone_entry, snapshot_frames
from fleet.redis_values import text

#: ARGV: the key names of a drone's record and telemetry around its id (prefix, suffix of each).
#: Returns id, record, telemetry of every drone of ``KEYS[1]``, NUL-separated (a missing value is
#: empty), in no particular order: Lua's sort compares by the server's locale, Python's by code point.
READ_FLEET = """
local ids = redis.call('SMEMBERS', KEYS[1])
local out = {}
for i, id in ipairs(ids) do
  out[3 * i - 2] = id
  out[3 * i - 1] = redis.call('GET', ARGV[1] .. id .. ARGV[2]) or ''
  out[3 * i] = redis.call('GET', ARGV[3] .. id .. ARGV[4]) or ''
end
return table.concat(out, '\\0')
"""

_PLACEHOLDER = "{id}"  # never part of a drone id (schemas.DRONE_ID_CHARS)
_NAMES = [*keys.record(_PLACEHOLDER).split(_PLACEHOLDER), *keys.telem(_PLACEHOLDER).split(_PLACEHOLDER)]


async def read_snapshot(redis: aioredis.Redis) -> list[str]:
    """The parts of ``{"type": "snapshot", "drones": {id: {"record": ..., "telemetry": ...}}}``,
    the drones in the order of their ids (a missing record or telemetry is ``null``)."""
    reply = text(await redis.eval(READ_FLEET, 1, keys.DRONES, *_NAMES))
    if not reply:
        return snapshot_frames([])
    values = reply.split("\0")
    drones = sorted(zip(values[0::3], values[1::3], values[2::3], strict=True))
    return snapshot_frames(
        [
            drone_entry(drone_id, f'{{"record":{record or "null"},"telemetry":{telemetry or "null"}}}')
            for drone_id, record, telemetry in drones
        ]
    )
