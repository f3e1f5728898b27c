"""The hub's per-client timer and sender on a real event loop (no Redis: the reader is never started)."""

from __future__ import annotations

import asyncio
import json
import logging

import pytest

from fleet.live.coalesce import LiveLimits, snapshot_frames
from fleet.live.hub import Hub, LiveClient


def test_a_drone_with_a_token_is_not_held_behind_a_rate_limited_one() -> None:
    """The flush timer set for a drone waiting for its token (0.5 s here) is moved forward when a
    drone that may send now has a message: it goes out first, well before the waiting one."""

    async def scenario() -> list[list[str]]:
        loop = asyncio.get_running_loop()
        hub = Hub("redis://unused", LiveLimits(max_rate_hz=2, min_gap_s=0.0), loop)
        sent: list[list[str]] = []
        done = asyncio.Event()

        async def send(text: str) -> None:
            frame = json.loads(text)
            if frame["type"] == "telemetry":
                sent.append(sorted(frame["drones"]))
            if len(sent) == 4:
                done.set()

        client = LiveClient(hub, send, close_socket=lambda code: None)
        client.snapshot(snapshot_frames([]))
        try:
            for seq in range(3):  # two pass with the burst, the third waits ~0.5 s for a token
                client.telemetry("slow", json.dumps({"seq": seq}))
                await asyncio.sleep(0.001)
            await asyncio.sleep(0.05)
            client.telemetry("fresh", json.dumps({"seq": 9}))
            await asyncio.wait_for(done.wait(), 5)
        finally:
            client.close()
        return sent

    assert asyncio.run(scenario()) == [["slow"], ["slow"], ["fresh"], ["slow"]]


class _Closes:
    """A client's ``close_socket``: the codes it was given, and an event set at the first."""

    def __init__(self) -> None:
        self.codes: list[int] = []
        self.closed = asyncio.Event()

    def __call__(self, code: int) -> None:
        self.codes.append(code)
        self.closed.set()


def test_a_frame_that_cannot_be_sent_closes_the_socket_with_4011_and_a_log_line(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """The web server refuses a frame (daphne: a message over its size limit): the client is not
    left open and silent, its socket is closed and the reason logged."""

    async def scenario() -> list[int]:
        loop = asyncio.get_running_loop()
        hub = Hub("redis://unused", LiveLimits(), loop)
        closes = _Closes()

        async def send(text: str) -> None:
            raise ValueError("tried to send a message exceeding the payload limit")

        client = LiveClient(hub, send, closes)
        try:
            client.snapshot(snapshot_frames([]))
            await asyncio.wait_for(closes.closed.wait(), 5)
            client.telemetry("d1", json.dumps({"seq": 1}))  # after the failure: nothing more
            await asyncio.sleep(0.05)
        finally:
            client.close()
        return closes.codes

    with caplog.at_level(logging.ERROR, logger="fleet.live"):
        assert asyncio.run(scenario()) == [4011]
    assert "could not send" in caplog.text and "payload limit" in caplog.text


def test_a_sender_stuck_longer_than_the_bound_closes_the_socket_with_4008_and_a_log_line(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """The server stops taking frames (its buffer for a client that reads nothing stays full, so
    the send never returns): the client's telemetry piles up and is dropped, and the ``dropped``
    notice waits behind the same send. After ``send_stall_s`` the socket is closed with 4008, so the
    page reconnects instead of staying connected and blind. The send never returns here, so how
    fast the host is changes only when the close comes, never whether."""

    async def scenario() -> tuple[list[int], int]:
        loop = asyncio.get_running_loop()
        hub = Hub("redis://unused", LiveLimits(min_gap_s=0.0, max_backlog=2, send_stall_s=0.2), loop)
        closes = _Closes()
        taken = 0

        async def send(text: str) -> None:
            nonlocal taken
            taken += 1
            if taken > 1:  # the snapshot goes; then the server's buffer is full for good
                await asyncio.Event().wait()

        client = LiveClient(hub, send, closes)
        try:
            client.snapshot(snapshot_frames([]))
            for seq in range(20):
                client.telemetry(f"d{seq}", json.dumps({"seq": seq}))
                await asyncio.sleep(0.001)
            await asyncio.wait_for(closes.closed.wait(), 30)
        finally:
            client.close()
        return closes.codes, client.stream.dropped_total

    with caplog.at_level(logging.WARNING, logger="fleet.live"):
        codes, dropped = asyncio.run(scenario())
    assert codes == [4008]
    assert dropped > 0  # what it lost meanwhile was counted, if never announced: hence the close
    assert "took no frame for 0.2 s" in caplog.text
