"""A bridge whose thread dies stops: heartbeat first, then the process, non-zero and loudly.

Half alive is the dangerous state: a bridge without its Redis writer shows a frozen fleet and
refuses every command while its monitor still publishes the ground heartbeat, so no drone takes
its link-loss action and no supervisor restarts it. Each case runs the real bridge process with
one fault armed in one thread (fleet/tests/faulty_bridge.py), fired once the test has seen the
bridge work.
"""

from __future__ import annotations

import json
import re
import subprocess
import time
from datetime import datetime
from pathlib import Path

import pytest

from fleet.bridge import keys
from fleet.tests.conftest import BRIDGE_ENV
from fleet.tests.support import BridgeProcess, DroneNode, wait_for

THREADS = ["redis-writer", "ingest", "db-writer", "command-pump", "monitor", "ros"]
#: Heartbeats this often, so that one going on while the bridge stops would be heard many times.
HEARTBEAT_MS = 50


class FaultyBridge(BridgeProcess):
    """The bridge with a thread that dies on request (fleet/tests/faulty_bridge.py)."""

    ARGV = ("-m", "fleet.tests.faulty_bridge")


def _death_ms(output: str, thread: str) -> int:
    """When the bridge logged the death (its log's local time, as this process reads it)."""
    line = re.search(rf"^(\S+ \S+) CRITICAL fleet\.bridge: bridge thread '{thread}' died", output, re.M)
    assert line, output[-4000:]
    stamp = datetime.strptime(line[1], "%Y-%m-%d %H:%M:%S,%f")
    return int(time.mktime(stamp.timetuple()) * 1000 + stamp.microsecond // 1000)


@pytest.mark.parametrize("thread", THREADS)
def test_a_dying_thread_stops_the_heartbeat_and_the_process(
    thread: str,
    bridge_redis_url: str,
    bridge_db: Path,
    topics: dict[str, str],
    tmp_path: Path,
) -> None:
    trigger = tmp_path / "fire"
    node = DroneNode(topics)
    bridge = FaultyBridge(
        bridge_redis_url,
        f"sqlite:///{bridge_db}",
        topics,
        FLEETDECK_TEST_FAULT=thread,
        FLEETDECK_TEST_FAULT_FILE=str(trigger),
        **{**BRIDGE_ENV, "FLEETDECK_HEARTBEAT_PERIOD_MS": str(HEARTBEAT_MS)},
    )
    try:
        wait_for(lambda: len(node.heartbeats) >= 2, 30, "the bridge's heartbeat")
        trigger.touch()
        try:
            code = bridge.proc.wait(30)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"the bridge runs on half alive:\n{bridge.output()[-4000:]}") from None
        output = bridge.output()
        assert code != 0, output[-4000:]
        assert "Traceback" in output
        assert f"CommandError: the bridge's {thread!r} thread died" in output
        # Cleared by the dying bridge, not left to expire: the API answers 503 at once.
        assert not bridge.redis.exists(keys.ALIVE)
        # Silent from the death on, not only once the process has flushed and stopped: one
        # heartbeat may have been on its way out as the thread died.
        died = _death_ms(output, thread)
        stamps = [json.loads(beat)["timestamp"] for beat in node.heartbeats]
        assert len([t for t in stamps if t > died]) <= 1, (died, stamps[-10:])
    finally:
        bridge.stop()
        node.close()
