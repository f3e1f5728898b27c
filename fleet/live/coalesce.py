"""What one websocket client is sent, and when: framework-free, so that the rules are tested
with a fake clock and no server.

Telemetry is coalesced: between two flushes only the newest message of each drone is kept, and a
drone is let through at most ``max_rate_hz`` times a second (a token bucket with a burst of
``BURST`` absorbs publish jitter without letting the long-run rate exceed the limit). Flushes build
one batch frame ``{"type": "telemetry", "drones": {id: message, ...}}`` and are at least
``min_gap_s`` apart, so a client receives at most ``1 / min_gap_s`` telemetry frames a second
however many drones there are.

Events are never coalesced or dropped: they go out in the order they arrived, as
``{"type": "events", "events": [{...}, ...]}`` frames holding every event waiting when the sender
takes the next frame (at most ``MAX_EVENTS_PER_FRAME``). One frame per event cost daphne ~100 us
each: a fleet of 1,000 drones registering at once (three events each, three clients) held telemetry
back by up to half a second (bench/bench_ground.py).

Frames wait in a bounded outbox until the client's sender takes them (which it does only while the
server's socket buffer for the client has room: fleet/live/flow.py); when a slow client lets
``max_backlog`` telemetry frames pile up, the oldest is dropped, its samples counted and the client
told with ``{"type": "dropped", "count": n, "total": N}`` before its next telemetry frame. Events
are never dropped: a client that lets ``max_events`` of them pile up is :attr:`overflowed` and
must be disconnected (it reloads the fleet on reconnecting). A client whose sender waits longer than
``send_stall_s`` for one frame is disconnected too (fleet/live/hub.py): the notices wait in the same
outbox, so a sender that never resumes would leave it connected, uninformed and blind.

A client gets nothing but its snapshot first: telemetry waits (coalesced as usual) until
:meth:`ClientStream.offer_snapshot`, which puts the snapshot ahead of any event that arrived while it
was read. No frame is larger than ``MAX_FRAME_CHARS``: a snapshot goes in parts
(``{"type": "snapshot", "part": i, "parts": n, "drones": {...}}``, sent one after the other with
nothing between them), and a large telemetry batch or events backlog in several frames.

Payloads stay the JSON strings the bridge published: frames are built by concatenation, so a
message fanned out to many clients is parsed by none of them.
"""

from __future__ import annotations

import json
from collections import deque
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Literal

#: Tokens of a drone's bucket: a message arriving a little early after a late one still passes.
BURST = 2.0
#: Events in one frame at most, so that a long backlog still goes out in frames of bounded size.
MAX_EVENTS_PER_FRAME = 500

#: Characters of one frame's JSON at most (one part of a snapshot, one telemetry batch, one events
#: frame). daphne refuses to send a websocket message over 1 MiB (its
#: ``--websocket-max-message-size``): the sender failed on the ~1.2 MB snapshot of 1,000 drones. Four
#: UTF-8 bytes a character at worst stay below that; a browser also parses a smaller frame in a
#: shorter task. Only a single entry (one drone, one event) larger than this makes a larger frame.
MAX_FRAME_CHARS = 200_000

FrameKind = Literal["telemetry", "event", "control"]


@dataclass(frozen=True, slots=True)
class LiveLimits:
    """Per-client limits (settings ``FLEETDECK_WS_*``)."""

    max_rate_hz: float = 5.0
    min_gap_s: float = 0.02
    max_backlog: int = 50
    max_events: int = 10_000
    #: Seconds one frame may take to be handed to the server before the client is disconnected:
    #: while its sender waits, the client is told nothing (not even that telemetry is dropped).
    send_stall_s: float = 10.0

    def __post_init__(self) -> None:
        if not self.max_rate_hz > 0:
            raise ValueError(f"max_rate_hz must be positive, not {self.max_rate_hz!r}")
        if self.min_gap_s < 0:
            raise ValueError(f"min_gap_s must not be negative, not {self.min_gap_s!r}")
        if self.max_backlog < 1:
            raise ValueError(f"max_backlog must be at least 1, not {self.max_backlog!r}")
        if self.max_events < 1:
            raise ValueError(f"max_events must be at least 1, not {self.max_events!r}")
        if not self.send_stall_s > 0:
            raise ValueError(f"send_stall_s must be positive, not {self.send_stall_s!r}")


@dataclass(slots=True)
class _Bucket:
    tokens: float
    at: float


@dataclass(slots=True)
class _Frame:
    kind: FrameKind
    text: str
    samples: int = 0


_id_json: dict[str, str] = {}


def _quoted(drone_id: str) -> str:
    """The drone id as a JSON string, cached: the same few ids are quoted thousands of times."""
    quoted = _id_json.get(drone_id)
    if quoted is None:
        if len(_id_json) > 100_000:
            _id_json.clear()
        quoted = _id_json[drone_id] = json.dumps(drone_id)
    return quoted


def forgotten_drone(raw_event: str) -> str | None:
    """The drone a ``DroneForgotten`` event removes; None for every other event (those are not
    parsed: the name is looked for in the text first)."""
    if '"DroneForgotten"' not in raw_event:
        return None
    try:
        body = json.loads(raw_event)
    except ValueError:  # not the bridge's: passed on as it came, as every event is
        return None
    if not isinstance(body, dict) or body.get("event") != "DroneForgotten":
        return None
    drone_id = body.get("drone_id")
    return drone_id if isinstance(drone_id, str) else None


def bounded(entries: Iterable[str], limit: int = MAX_FRAME_CHARS) -> Iterator[list[str]]:
    """``entries`` in consecutive groups of at most ``limit`` characters in all (a longer entry
    alone in its group), for frames that stay below the websocket's message size."""
    group: list[str] = []
    size = 0
    for entry in entries:
        if group and size + len(entry) > limit:
            yield group
            group, size = [], 0
        group.append(entry)
        size += len(entry) + 1  # the comma
    if group:
        yield group


def drone_entry(drone_id: str, body: str) -> str:
    """``"<id>":<body>``, one member of a frame's ``drones`` object."""
    return f"{_quoted(drone_id)}:{body}"


def telemetry_frame(entries: list[str]) -> str:
    """``{"type": "telemetry", "drones": {...}}`` from :func:`drone_entry` members (raw messages)."""
    return f'{{"type":"telemetry","drones":{{{",".join(entries)}}}}}'


def snapshot_frames(entries: list[str]) -> list[str]:
    """The parts of a snapshot, ``{"type": "snapshot", "part": i, "parts": n, "drones": {...}}``
    with ``i`` from 1 to ``n``, from :func:`drone_entry` members (one part when there are none)."""
    groups = list(bounded(entries)) or [[]]
    parts = len(groups)
    return [
        f'{{"type":"snapshot","part":{index},"parts":{parts},"drones":{{{",".join(group)}}}}}'
        for index, group in enumerate(groups, start=1)
    ]


def events_frame(raw_events: list[str]) -> str:
    """``{"type": "events", "events": [...]}`` from raw ``event_to_dict`` JSON strings."""
    return f'{{"type":"events","events":[{",".join(raw_events)}]}}'


def dropped_frame(count: int, total: int) -> str:
    return json.dumps({"type": "dropped", "count": count, "total": total}, separators=(",", ":"))


class ClientStream:
    """The coalescing buffer and outbox of one client; the caller supplies the clock's readings.

    The hub calls :meth:`offer_telemetry` / :meth:`offer_event` for every message (never blocking),
    then :meth:`flush` when the time :meth:`offer_telemetry` or :meth:`next_flush_at` gave comes,
    whichever is earlier; the client's sender pops frames with :meth:`pop_frame`.
    """

    def __init__(self, limits: LiveLimits, now: float = 0.0):
        self.limits = limits
        self._interval = 1.0 / limits.max_rate_hz
        self._pending: dict[str, str] = {}
        self._buckets: dict[str, _Bucket] = {}
        self._outbox: deque[_Frame] = deque()
        self._telemetry_frames = 0
        self._events_waiting = 0
        self._last_flush = now - limits.min_gap_s
        self._snapshot_offered = False
        self._dropped_unreported = 0
        #: Telemetry samples dropped because this client was too slow, since it connected.
        self.dropped_total = 0
        #: Telemetry messages replaced by a newer one before being sent (rate limiting, not loss).
        self.coalesced_total = 0
        #: Set when more than ``max_events`` events wait: disconnect the client.
        self.overflowed = False

    # -- input -------------------------------------------------------------------------------

    def offer_telemetry(self, drone_id: str, raw: str) -> float | None:
        """Keep ``raw`` as the drone's pending message; returns when a flush can send it (None:
        not before the client's first snapshot, which :meth:`offer_snapshot` is told of).

        The caller must flush by then even if an earlier :meth:`next_flush_at` said later: that
        answer may have been the time a rate-limited drone gets its token back, and a message of
        a drone that has a token must not wait for it (up to a whole period at 5 Hz).
        """
        if drone_id in self._pending:
            self.coalesced_total += 1
        self._pending[drone_id] = raw
        if not self._snapshot_offered:
            return None
        return max(self._ready_at(drone_id), self._last_flush + self.limits.min_gap_s)

    def offer_event(self, raw_event: str) -> None:
        if self._events_waiting >= self.limits.max_events:
            self.overflowed = True
            return
        self._outbox.append(_Frame("event", raw_event))  # framed with its neighbours when sent
        self._events_waiting += 1
        if (drone_id := forgotten_drone(raw_event)) is not None:
            self.forget(drone_id)

    def offer_control(self, text: str) -> None:
        """A frame of the server's own (a notice): in order, never dropped, not counted."""
        self._outbox.append(_Frame("control", text))

    def drop_pending(self) -> None:
        """Forget the telemetry not yet flushed, just before a snapshot is read from Redis: the
        snapshot holds those samples or newer ones (the bridge's pipeline writes a drone's
        telemetry before it publishes it), and sent after it they would only repeat it or take
        a drone back in time. Counted as coalesced (replaced by a newer sample)."""
        self.coalesced_total += len(self._pending)
        self._pending.clear()

    def offer_snapshot(self, frames: list[str]) -> None:
        """The parts of a snapshot (:func:`snapshot_frames`), together. The client's first goes
        ahead of the events that arrived while it was read, and lets its telemetry flow; a later
        one (Redis regained or rebuilt) takes its place in order."""
        parts = [_Frame("control", text) for text in frames]
        if self._snapshot_offered:
            self._outbox.extend(parts)
        else:
            self._outbox.extendleft(reversed(parts))
            self._snapshot_offered = True

    # -- flushing ----------------------------------------------------------------------------

    def _ready_at(self, drone_id: str) -> float:
        """When the drone's bucket holds a whole token again."""
        bucket = self._buckets.get(drone_id)
        if bucket is None or bucket.tokens >= 1.0:
            return float("-inf")
        return bucket.at + (1.0 - bucket.tokens) * self._interval

    def next_flush_at(self) -> float | None:
        """When :meth:`flush` has something to send (None: nothing pending, or no snapshot yet)."""
        if not self._pending or not self._snapshot_offered:
            return None
        earliest = min(self._ready_at(drone_id) for drone_id in self._pending)
        return max(earliest, self._last_flush + self.limits.min_gap_s)

    def flush(self, now: float) -> bool:
        """Move the pending telemetry whose drones have a token into one batch frame in the outbox;
        True when a frame was built. Nothing is flushed before the client's first snapshot."""
        if not self._pending or not self._snapshot_offered or now < self._last_flush + self.limits.min_gap_s:
            return False
        batch: dict[str, str] = {}
        for drone_id, raw in self._pending.items():
            bucket = self._buckets.get(drone_id)
            if bucket is None:
                bucket = self._buckets[drone_id] = _Bucket(BURST, now)
            else:
                bucket.tokens = min(BURST, bucket.tokens + (now - bucket.at) / self._interval)
                bucket.at = now
            # A little slack for float rounding: a drone due exactly now is due.
            if bucket.tokens >= 1.0 - 1e-9:
                bucket.tokens -= 1.0
                batch[drone_id] = raw
        if not batch:
            return False
        for drone_id in batch:
            del self._pending[drone_id]
        self._last_flush = now
        for group in bounded(drone_entry(drone_id, raw) for drone_id, raw in batch.items()):
            if self._telemetry_frames >= self.limits.max_backlog:
                self._drop_oldest_telemetry()
            self._outbox.append(_Frame("telemetry", telemetry_frame(group), len(group)))
            self._telemetry_frames += 1
        return True

    def _drop_oldest_telemetry(self) -> None:
        for index, frame in enumerate(self._outbox):
            if frame.kind == "telemetry":
                del self._outbox[index]
                self._telemetry_frames -= 1
                self._dropped_unreported += frame.samples
                self.dropped_total += frame.samples
                return

    # -- output ------------------------------------------------------------------------------

    def pop_frame(self) -> str | None:
        """The next frame to send, or None; a ``dropped`` notice goes before the next telemetry."""
        if not self._outbox:
            return None
        if self._dropped_unreported and self._outbox[0].kind == "telemetry":
            count, self._dropped_unreported = self._dropped_unreported, 0
            return dropped_frame(count, self.dropped_total)
        frame = self._outbox.popleft()
        if frame.kind == "telemetry":
            self._telemetry_frames -= 1
        elif frame.kind == "event":
            events = [frame.text]
            size = len(frame.text)
            outbox = self._outbox
            while (
                outbox
                and outbox[0].kind == "event"
                and len(events) < MAX_EVENTS_PER_FRAME
                and size + len(outbox[0].text) < MAX_FRAME_CHARS
            ):
                size += len(outbox[0].text) + 1
                events.append(outbox.popleft().text)
            self._events_waiting -= len(events)
            return events_frame(events)
        return frame.text

    def backlog(self) -> int:
        """Frames waiting to be sent."""
        return len(self._outbox)

    def forget(self, drone_id: str) -> None:
        """Drop the per-drone state of a drone removed from the fleet: its rate bucket, and its
        pending sample, which sent after the ``DroneForgotten`` event would show the drone again."""
        self._pending.pop(drone_id, None)
        self._buckets.pop(drone_id, None)
