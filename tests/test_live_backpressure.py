"""Back-pressure through a real daphne (fleet.live.flow): a websocket client that stops reading has
its oldest telemetry dropped, counted and announced by the live hub, instead of daphne buffering
the whole stream for it in memory; a client that reads meanwhile gets every sample.

"Every sample" holds only if no sample is coalesced with the next (the per-drone rate limit keeps
the newest of two pending samples), so the test publishes a round only once the reader has the
previous one and at least two rate-limit intervals after it: how fast the host is then decides
how long the test takes, never what it sees. Before, rounds went out on a 20 ms timer, and on a
busy machine two of them reached the hub within one interval (19,700 of 20,000 samples)."""

from __future__ import annotations

import base64
import json
import os
import socket
import time
import uuid
from functools import partial
from pathlib import Path
from typing import Any

import redis

from fleet.bridge import batch, keys
from fleet.domain.descriptions import LogLevel
from fleet.domain.events import LogLine, event_to_dict
from tests.ros_probe import wait_until
from tests.support.ground import LiveSocket, web_with_user

DRONES = 100
ROUNDS = 200  # 100 drones of ~600 bytes a frame: ~12 MB, more than the kernel's socket buffers
RATE_HZ = 100
#: Between two rounds at least: two intervals of the rate limit, so each drone's bucket is full.
GAP_S = 2 / RATE_HZ
#: What daphne logs when it disconnects a client whose frames waited too long (fleet/live/hub.py).
STALL_LOGGED = "took no frame for"


def _stalled_client(port: int, token: str) -> socket.socket:
    """A websocket whose client completes the handshake and then reads nothing (a small receive
    window, as a slow link has)."""
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.settimeout(10)
    sock.connect(("127.0.0.1", port))
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall(
        f"GET /ws/fleet?token={token} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
        f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n".encode()
    )
    head = b""
    while b"\r\n\r\n" not in head:
        head += sock.recv(1)  # byte by byte: what follows the headers stays unread
    assert head.startswith(b"HTTP/1.1 101"), head
    return sock


def _read_frames(sock: socket.socket, quiet_s: float = 2.0) -> list[dict[str, Any]]:
    """Every text frame the server sent (server frames are not masked), until ``quiet_s`` of silence."""
    sock.settimeout(quiet_s)
    data = b""
    try:
        while chunk := sock.recv(1 << 20):
            data += chunk
    except TimeoutError:
        pass
    frames, at = [], 0
    while at + 2 <= len(data):
        size, start = data[at + 1] & 0x7F, at + 2
        if size >= 126:
            width = 2 if size == 126 else 8
            size, start = int.from_bytes(data[start : start + width], "big"), start + width
        if start + size > len(data):
            break
        if data[at] & 0x0F == 1:
            frames.append(json.loads(data[start : start + size]))
        at = start + size
    return frames


def _samples(reader: LiveSocket) -> int:
    return sum(len(f["drones"]) for f in reader.snapshot() if f["type"] == "telemetry")


def _round_read(reader: LiveSocket, seq: int) -> bool:
    """Every sample of rounds 0..``seq`` reached the reader."""
    return _samples(reader) >= (seq + 1) * DRONES


def _telemetry(drone_id: str, seq: int) -> str:
    now_ms = int(time.time() * 1000)
    return json.dumps({"droneId": drone_id, "timestamp": now_ms, "seq": seq, "pad": "x" * 520})


def test_a_client_that_stops_reading_loses_counted_telemetry_and_does_not_hold_up_a_reader(
    redis_url: str, tmp_path: Path
) -> None:
    # One frame per publish (no coalescing), so that every sample is a frame delivered or dropped.
    web, token = web_with_user(
        redis_url,
        tmp_path,
        "watcher",
        "viewer",
        FLEETDECK_WS_MAX_RATE_HZ=str(RATE_HZ),
        FLEETDECK_WS_MIN_GAP_MS="0",
        FLEETDECK_WS_MAX_BACKLOG="5",
        # Read at the end, however long the rounds took on this host: not disconnected before.
        FLEETDECK_WS_SEND_STALL_S="3600",
    )
    stalled = reader = None
    pub = redis.Redis.from_url(redis_url)
    try:
        stalled = _stalled_client(web.port, token)
        reader = LiveSocket(f"ws://127.0.0.1:{web.port}/ws/fleet?token={token}")
        reader.wait(lambda f: f["type"] == "snapshot", "the snapshot")
        drones = [f"bp{uuid.uuid4().hex[:6]}{i:03d}" for i in range(DRONES)]
        for seq in range(ROUNDS):
            not_before = time.monotonic() + GAP_S
            pub.publish(keys.TELEMETRY_BATCH, batch.encode([(d, _telemetry(d, seq)) for d in drones]))
            # The stalled client's copy of the round is flushed with the reader's (same offers,
            # same buckets), before the next round can reach the hub.
            wait_until(partial(_round_read, reader, seq), 30, f"round {seq}", 0.002)
            time.sleep(max(0.0, not_before - time.monotonic()))
        pub.publish(keys.EVENTS, json.dumps(event_to_dict(LogLine(drones[0], 0, LogLevel.INFO, "the end"))))
        reader.wait(lambda f: f["type"] == "events", "the closing event", timeout_s=30)

        assert _samples(reader) == DRONES * ROUNDS  # the reader missed nothing
        assert not any(f["type"] == "dropped" for f in reader.snapshot())

        frames = _read_frames(stalled)
        delivered = sum(len(f["drones"]) for f in frames if f["type"] == "telemetry")
        dropped = sum(f["count"] for f in frames if f["type"] == "dropped")
        assert dropped > DRONES * ROUNDS // 2, (delivered, dropped)  # most of it never reached daphne
        assert delivered + dropped == DRONES * ROUNDS  # nothing lost without being counted
        assert frames[-1]["type"] == "events"  # events are never dropped, and come in order
    finally:
        if stalled is not None:
            stalled.close()
        if reader is not None:
            reader.close()
        pub.close()
        web.stop()


def _ended(sock: socket.socket, timeout_s: float) -> bool:
    """Read (and discard) until the server ends the connection; False if it is still open after
    ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    sock.settimeout(0.5)
    while time.monotonic() < deadline:
        try:
            if not sock.recv(1 << 20):
                return True
        except TimeoutError:
            continue
        except ConnectionResetError:
            return True
    return False


def test_a_client_that_reads_nothing_for_longer_than_the_bound_is_disconnected(
    redis_url: str, tmp_path: Path
) -> None:
    """Its sender waits on daphne's full buffer and would wait for ever, telling it nothing (a
    ``dropped`` notice waits behind the same sender): after ``FLEETDECK_WS_SEND_STALL_S`` the server
    closes the socket. Rounds are published until daphne says it disconnected the client (when its
    buffers fill depends on how fast the host moves the frames), and only then does the client
    read: so the stall cannot end early because the client read, and how fast the host is changes
    only how long the test takes."""
    web, token = web_with_user(
        redis_url, tmp_path, "stalled", "viewer", FLEETDECK_WS_MIN_GAP_MS="0", FLEETDECK_WS_SEND_STALL_S="1"
    )
    stalled = None
    pub = redis.Redis.from_url(redis_url)
    try:
        stalled = _stalled_client(web.port, token)
        drones = [f"st{uuid.uuid4().hex[:6]}{i:03d}" for i in range(DRONES)]
        deadline = time.monotonic() + 120
        seq = 0
        while STALL_LOGGED not in web.output():
            assert time.monotonic() < deadline, f"no disconnect after {seq} rounds:\n{web.output()}"
            pub.publish(keys.TELEMETRY_BATCH, batch.encode([(d, _telemetry(d, seq)) for d in drones]))
            seq += 1
            time.sleep(GAP_S)
        assert _ended(stalled, 30), "daphne logged the disconnect but kept the socket open"
    finally:
        if stalled is not None:
            stalled.close()
        pub.close()
        web.stop()
