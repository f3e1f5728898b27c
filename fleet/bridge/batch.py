"""The telemetry batch the bridge publishes for the web processes, once per Redis pipeline.

At 1,000 drones at 5 Hz, one pub/sub message per telemetry message costs each web process ~80 us of
Redis client work per message (bench/bench_ground.py): most of its CPU and of the websocket tail
latency. The bridge therefore also publishes everything a pipeline carries as one message on
``fd:telem-batch``: one line per telemetry message, ``<droneId>\\t<raw JSON>``, in arrival order.
The per-drone channels ``fd:telem:<id>`` stay for clients that follow one drone.

A raw message never contains a line break once encoded here: JSON allows a literal line break only as
whitespace between tokens (inside strings it must be escaped), so replacing it by a space keeps the
same JSON. Drone ids cannot contain a tab (``DRONE_ID_PATTERN``).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator


def encode(messages: Iterable[tuple[str, str]]) -> str:
    """One payload for ``(drone_id, raw)`` pairs."""
    return "\n".join(f"{drone_id}\t{raw.replace(chr(10), ' ')}" for drone_id, raw in messages)


def decode(payload: str) -> Iterator[tuple[str, str]]:
    """The ``(drone_id, raw)`` pairs of a payload, in order."""
    for line in payload.split("\n"):
        drone_id, _, raw = line.partition("\t")
        if raw:
            yield drone_id, raw
