"""The fleet's requests to end a mission reach its control through the mission's end stream
(``missions/engine/fleet_end.py``): written by the bridge's real Redis writer on a real Redis, read
by the follower, whenever it starts; garbage is skipped and counted; a Redis that cannot be reached
is retried."""

from __future__ import annotations

import logging
import threading
from collections.abc import Iterator

import pytest
from redis.typing import EncodableT, FieldT

from fleet.bridge import keys
from fleet.bridge.counters import Counters
from fleet.bridge.redis_writer import RedisWriter
from fleet.client import FleetClient
from fleet.domain.events import MissionEndCause, MissionEndRequested, SensorLost
from fleet.domain.mission_end import EndRequest, from_event
from missions.engine.api import ControlEvent, MissionControl
from missions.engine.causes import Cause
from missions.engine.fleet_end import follow_end_requests
from missions.engine.tests.support import wait_for
from tests.isolation import free_port
from webapp.redis_server import RedisServer


class Follower:
    """``follow_end_requests`` on a thread, as the application runs it beside a mission."""

    def __init__(self, fleet: FleetClient, mission_id: str):
        self.control = MissionControl()
        self.stop = threading.Event()
        self.thread = threading.Thread(
            target=follow_end_requests, args=(fleet, mission_id, self.control, self.stop), daemon=True
        )
        self.thread.start()

    def next(self, timeout_s: float = 10) -> ControlEvent | None:
        return self.control.next_event(timeout_s)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(5)
        assert not self.thread.is_alive(), "the follower did not return once stopped"


@pytest.fixture
def fleet(bare_fleet: FleetClient) -> Iterator[FleetClient]:
    bare_fleet.redis.flushdb()
    yield bare_fleet
    bare_fleet.redis.flushdb()


def write(fleet: FleetClient, *requests: EndRequest) -> None:
    """As the bridge does: through its Redis writer (one pipeline)."""
    writer = RedisWriter(fleet.redis, Counters())
    writer._write(  # the writer's thread is not started: one batch written here
        [
            ("append", keys.mission_end(r.mission_id), r.to_fields(), keys.MISSION_END_MAXLEN, 60)
            for r in requests
        ]
    )


def garbled(request: EndRequest, **changes: str) -> dict[FieldT, EncodableT]:
    """``request``'s stream entry with ``changes``, as the dict redis-py's ``xadd`` takes (a
    ``dict[str, str]`` is not one: dict is invariant in its types)."""
    return dict({**request.to_fields(), **changes}.items())


def test_a_request_written_before_the_follower_started_reaches_the_mission(fleet: FleetClient) -> None:
    written = from_event(MissionEndRequested("drone01", 1000, "m-1", MissionEndCause.MANUAL, "manual mode"))
    assert written is not None
    write(fleet, written)
    assert 0 < fleet.redis.ttl(keys.mission_end("m-1")) <= 60
    follower = Follower(fleet, "m-1")
    try:
        event = follower.next()
        assert event == ControlEvent("end", drone_id="drone01", cause=Cause.MANUAL, detail="manual mode")
        lost = from_event(SensorLost("drone01", 2000, "temperature", "m-1"))
        assert lost is not None
        write(fleet, lost)  # and one written while it follows
        event = follower.next()
        assert event == ControlEvent(
            "end",
            drone_id="drone01",
            cause=Cause.SENSOR,
            detail="temperature sensor lost",
            sensor="temperature",
        )
        assert follower.next(1.0) is None  # each request once
    finally:
        follower.close()


def test_another_missions_requests_are_not_this_ones(fleet: FleetClient) -> None:
    other = from_event(MissionEndRequested("drone02", 1000, "m-2", MissionEndCause.TIMEOUT, "silent"))
    assert other is not None
    write(fleet, other)
    follower = Follower(fleet, "m-1")
    try:
        assert follower.next(1.5) is None
    finally:
        follower.close()


def test_garbage_in_the_stream_is_skipped_counted_and_logged(
    fleet: FleetClient, caplog: pytest.LogCaptureFixture
) -> None:
    key = keys.mission_end("m-3")
    fleet.redis.xadd(key, {"hello": "world"})
    good = EndRequest("drone01", "m-3", MissionEndCause.DRONE_ERROR, "gyro", 5)
    fleet.redis.xadd(key, garbled(good, cause="tired"))
    fleet.redis.xadd(key, garbled(good, atMs="soon"))
    fleet.redis.xadd(key, garbled(good, missionId="m-4"))
    write(fleet, good)
    with caplog.at_level(logging.ERROR, logger="fleet.client"):
        follower = Follower(fleet, "m-3")
        try:
            event = follower.next()
            assert event == ControlEvent("end", drone_id="drone01", cause=Cause.DRONE_ERROR, detail="gyro")
            assert follower.next(1.0) is None
        finally:
            follower.close()
    assert fleet.redis.hget(keys.MISSION_COUNTERS, "end_requests.malformed") == "4"
    skipped = [r.getMessage() for r in caplog.records if "skipped end request" in r.getMessage()]
    assert len(skipped) == 4, skipped
    assert any("missing droneId, missionId, cause, detail, atMs" in s for s in skipped), skipped
    assert any("unknown cause 'tired'" in s for s in skipped), skipped
    assert any("atMs must be milliseconds, not 'soon'" in s for s in skipped), skipped
    assert any("it names mission 'm-4'" in s for s in skipped), skipped


def test_an_unreachable_redis_is_retried_with_a_log_line_and_stop_still_ends_it(
    caplog: pytest.LogCaptureFixture,
) -> None:
    nowhere = FleetClient(f"redis://127.0.0.1:{free_port('tcp')}/0")
    with caplog.at_level(logging.WARNING, logger="missions.engine.fleet_end"):
        follower = Follower(nowhere, "m-5")
        try:
            assert follower.next(2.5) is None
            assert follower.thread.is_alive()
        finally:
            follower.close()
    lines = [r.getMessage() for r in caplog.records]
    assert any("m-5: cannot read the fleet's end requests (ConnectionError" in t for t in lines), lines


def test_a_follower_that_started_while_redis_was_down_reads_once_it_is_back(
    caplog: pytest.LogCaptureFixture,
) -> None:
    server = RedisServer()
    server.start()
    try:
        port, url = server.port, server.url
        server.stop()
        fleet = FleetClient(url)
        with caplog.at_level(logging.WARNING, logger="missions.engine.fleet_end"):
            follower = Follower(fleet, "m-6")
            try:
                wait_for(lambda: "cannot read" in caplog.text, "the follower to find Redis down")
                server.start(port=port)
                request = EndRequest("drone03", "m-6", MissionEndCause.TIMEOUT, "no message for 4.1s", 7)
                write(fleet, request)
                event = follower.next(15)
                assert event == ControlEvent(
                    "end", drone_id="drone03", cause=Cause.TIMEOUT, detail="no message for 4.1s"
                )
            finally:
                follower.close()
        assert "m-6: reading the fleet's end requests again after" in caplog.text
    finally:
        server.stop()
