"""The hub's per-client timer on a real event loop (no Redis: the reader is never started)."""

from __future__ import annotations

import asyncio
import json

from fleet.live.coalesce import LiveLimits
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
            sent.append(sorted(json.loads(text)["drones"]))
            if len(sent) == 4:
                done.set()

        client = LiveClient(hub, send, on_overflow=lambda: None)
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
