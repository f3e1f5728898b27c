"""``/ws/fleet`` end to end in one process: the real ASGI application, a real Redis, and messages
published on ``fd:telem-batch`` and ``fd:events`` exactly as the bridge's Redis writer does."""

from __future__ import annotations

import asyncio
import json
import time
import uuid
from collections.abc import Awaitable, Callable, Iterator
from typing import Any

import pytest
import redis
import redis.asyncio as aioredis
from asgiref.sync import async_to_sync
from channels.db import database_sync_to_async
from channels.testing import WebsocketCommunicator
from django.contrib.auth import get_user_model
from django.test import Client

from accounts.models import ApiToken
from accounts.roles import Role, grant_role
from accounts.tokens import issue_token
from fleet.bridge import batch, keys
from fleet.domain.descriptions import LogLevel
from fleet.domain.drone import DroneState
from fleet.domain.events import LiveStateRebuilt, LogLine, StateChanged, event_to_dict
from fleet.live.hub import Hub

#: Redis database of these tests (keys only: pub/sub ignores the database index, hence unique ids).
REDIS_DB = 5
ORIGIN = (b"origin", b"http://localhost")
#: The handshake's own host, as a browser on that origin sends it (fleet.live.origin compares them).
HOST = (b"host", b"localhost")


@pytest.fixture
def live_redis(redis_url: str, settings: Any) -> Iterator[str]:
    url = redis_url.rsplit("/", 1)[0] + f"/{REDIS_DB}"
    settings.REDIS_URL = url
    client = redis.Redis.from_url(url)
    client.flushdb()
    yield url
    client.flushdb()
    client.close()


@pytest.fixture
def user_with(django_db_serialized_rollback: None, transactional_db: None) -> Callable[[Role | None], Any]:
    """Users in a transactional test database: the consumer's ``database_sync_to_async`` calls
    ``close_old_connections``, which on PostgreSQL closes a connection held in a test's
    transaction (the ``db`` fixture), and every later query fails. Serialized rollback brings
    back the role groups of the data migration, which a transactional test's flush removes."""

    def make(role: Role | None) -> Any:
        user = get_user_model().objects.create_user(f"u-{uuid.uuid4().hex[:8]}")
        if role is not None:
            grant_role(user, role)
        return user

    return make


def session_cookie(user: Any) -> tuple[bytes, bytes]:
    client = Client()
    client.force_login(user)
    return (b"cookie", f"sessionid={client.cookies['sessionid'].value}".encode())


def communicator(
    path: str = "/ws/fleet",
    headers: list[tuple[bytes, bytes]] | None = None,
    subprotocols: list[str] | None = None,
    output_limit: int = 0,
    origin: tuple[bytes, bytes] | None = ORIGIN,
) -> WebsocketCommunicator:
    from webapp.asgi import application

    sent = [HOST, origin] if origin else [HOST]
    comm = WebsocketCommunicator(
        application, path, headers=[*sent, *(headers or [])], subprotocols=subprotocols
    )
    if output_limit:
        # A transport with back-pressure (like a full TCP window): the server's send waits.
        comm._output_queue = asyncio.Queue(maxsize=output_limit)
    return comm


def run(scenario: Callable[[], Awaitable[None]]) -> None:
    """Run an async scenario; database work of the consumer comes back to this thread (db fixture)."""
    async_to_sync(scenario)()


async def close_code(comm: WebsocketCommunicator) -> int:
    connected, _ = await comm.connect()
    assert connected
    message = await comm.receive_output(timeout=5)
    assert message["type"] == "websocket.close"
    await comm.send_input({"type": "websocket.disconnect", "code": message["code"]})  # as daphne does
    await comm.wait(timeout=5)
    return message["code"]


async def frames_until(
    comm: WebsocketCommunicator, done: Callable[[list[dict]], bool], timeout_s: float = 10.0
) -> list[dict]:
    frames: list[dict] = []
    deadline = time.monotonic() + timeout_s
    while not done(frames):
        left = deadline - time.monotonic()
        assert left > 0, f"timed out; got {len(frames)} frames, last {frames[-1:]}"
        frames.append(json.loads(await comm.receive_from(timeout=left)))
    return frames


def events_in(frames: list[dict]) -> list[dict]:
    """Every event of the frames, in order (events come in batches)."""
    return [event for f in frames if f["type"] == "events" for event in f["events"]]


def telemetry(drone_id: str, seq: int) -> str:
    return json.dumps({"droneId": drone_id, "timestamp": int(time.time() * 1000), "seq": seq, "battery": 0.9})


def state_event(drone_id: str, at_ms: int) -> str:
    return json.dumps(event_to_dict(StateChanged(drone_id, at_ms, DroneState.UNKNOWN, DroneState.READY)))


def log_event(drone_id: str, index: int) -> str:
    return json.dumps(event_to_dict(LogLine(drone_id, index, LogLevel.INFO, f"line {index}")))


def new_id() -> str:
    return f"ws{uuid.uuid4().hex[:8]}"


def known_drone(url: str) -> tuple[redis.Redis, str]:
    """A drone the ground knows (record ``ready``, telemetry ``seq`` 0), and a client of its Redis."""
    drone = new_id()
    rdb = redis.Redis.from_url(url)
    rdb.sadd(keys.DRONES, drone)
    rdb.set(keys.record(drone), json.dumps({"droneId": drone, "state": "ready"}))
    rdb.set(keys.telem(drone), telemetry(drone, 0))
    return rdb, drone


# -- who may connect ------------------------------------------------------------------------------


def test_an_anonymous_client_is_closed_with_4401(live_redis: str, db: None) -> None:
    async def scenario() -> None:
        assert await close_code(communicator()) == 4401

    run(scenario)


def test_an_unknown_token_is_closed_with_4401(live_redis: str, db: None) -> None:
    async def scenario() -> None:
        assert await close_code(communicator("/ws/fleet?token=nope")) == 4401

    run(scenario)


def test_a_user_without_a_role_is_closed_with_4403(live_redis: str, user_with: Callable) -> None:
    cookie = session_cookie(user_with(None))

    async def scenario() -> None:
        assert await close_code(communicator(headers=[cookie])) == 4403

    run(scenario)


def test_a_token_in_the_subprotocol_is_accepted_and_not_echoed(live_redis: str, user_with: Callable) -> None:
    token = issue_token(user_with(Role.VIEWER))

    async def scenario() -> None:
        comm = communicator(subprotocols=["fleetdeck", f"token.{token}"])
        connected, subprotocol = await comm.connect(timeout=5)
        assert connected
        assert subprotocol == "fleetdeck"
        assert json.loads(await comm.receive_from(timeout=5))["type"] == "snapshot"
        await comm.disconnect()

    run(scenario)


def test_a_page_of_another_site_is_refused_even_with_a_session(live_redis: str, user_with: Callable) -> None:
    cookie = session_cookie(user_with(Role.ADMIN))

    async def scenario() -> None:
        comm = communicator(headers=[cookie], origin=(b"origin", b"https://evil.example"))
        connected, _ = await comm.connect(timeout=5)
        assert not connected

    run(scenario)


@pytest.mark.parametrize(
    ("origin", "connects"),
    [("http://localhost:9999", False), ("https://localhost", False), ("http://localhost:80", True)],
)
def test_a_page_of_another_port_or_scheme_of_the_same_host_is_refused(
    live_redis: str, user_with: Callable, origin: str, connects: bool
) -> None:
    cookie = session_cookie(user_with(Role.ADMIN))

    async def scenario() -> None:
        comm = communicator(headers=[cookie], origin=(b"origin", origin.encode()))
        connected, _ = await comm.connect(timeout=5)
        assert connected is connects
        if connected:
            assert json.loads(await comm.receive_from(timeout=5))["type"] == "snapshot"
            await comm.disconnect()

    run(scenario)


def test_an_api_client_without_origin_connects_with_its_token(live_redis: str, user_with: Callable) -> None:
    token = issue_token(user_with(Role.VIEWER))

    async def scenario() -> None:
        comm = communicator(f"/ws/fleet?token={token}", origin=None)
        assert (await comm.connect(timeout=5))[0]
        assert json.loads(await comm.receive_from(timeout=5))["type"] == "snapshot"
        await comm.disconnect()

    run(scenario)


# -- access withdrawn while the socket is open --------------------------------------------------------


async def closed_later(comm: WebsocketCommunicator, timeout_s: float = 5.0) -> int:
    """The close code the server sends after the stream has started (frames before it skipped)."""
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        message = await comm.receive_output(timeout=left)
        if message["type"] == "websocket.close":
            await comm.send_input({"type": "websocket.disconnect", "code": message["code"]})
            await comm.wait(timeout=5)
            return message["code"]
    raise AssertionError(f"not closed within {timeout_s}s")


def _withdrawn(user: Any, how: str) -> None:
    from django.contrib.sessions.models import Session

    if how == "token deleted":
        ApiToken.objects.filter(user=user).delete()
    elif how == "user deactivated":
        get_user_model().objects.filter(pk=user.pk).update(is_active=False)
    elif how == "role withdrawn":
        user.groups.clear()
    elif how == "logged out":
        Session.objects.all().delete()


#: (how the client authenticated, what is withdrawn, the close code it gets)
WITHDRAWALS = [
    ("token", "token deleted", 4401),
    ("token", "user deactivated", 4401),
    ("token", "role withdrawn", 4403),
    ("session", "logged out", 4401),
    ("session", "user deactivated", 4401),
    ("session", "role withdrawn", 4403),
]


@pytest.mark.parametrize("case", WITHDRAWALS, ids=[f"{a}-{h}" for a, h, _ in WITHDRAWALS])
def test_an_open_stream_ends_when_its_access_is_withdrawn(
    live_redis: str, user_with: Callable, settings: Any, case: tuple[str, str, int]
) -> None:
    auth, how, code = case
    settings.FLEETDECK_WS_AUTH_RECHECK_S = 0.1
    user = user_with(Role.VIEWER)
    if auth == "token":
        comm = communicator(f"/ws/fleet?token={issue_token(user)}")
    else:
        comm = communicator(headers=[session_cookie(user)])

    async def scenario() -> None:
        assert (await comm.connect(timeout=5))[0]
        assert json.loads(await comm.receive_from(timeout=5))["type"] == "snapshot"
        await asyncio.sleep(0.35)  # a few checks pass while access holds
        assert await comm.receive_nothing(timeout=0.05)
        await database_sync_to_async(_withdrawn)(user, how)
        assert await closed_later(comm) == code

    run(scenario)


@pytest.mark.parametrize("auth", ["token", "session"])
def test_a_stream_whose_access_holds_stays_open_through_the_checks(
    live_redis: str, user_with: Callable, settings: Any, auth: str
) -> None:
    settings.FLEETDECK_WS_AUTH_RECHECK_S = 0.05
    user = user_with(Role.VIEWER)
    headers = [session_cookie(user)] if auth == "session" else None
    path = f"/ws/fleet?token={issue_token(user)}" if auth == "token" else "/ws/fleet"
    drone = new_id()

    async def scenario() -> None:
        comm = communicator(path, headers=headers)
        assert (await comm.connect(timeout=5))[0]
        assert json.loads(await comm.receive_from(timeout=5))["type"] == "snapshot"
        await asyncio.sleep(0.5)  # ten checks
        pub = aioredis.Redis.from_url(live_redis)
        await pub.publish(keys.TELEMETRY_BATCH, batch.encode([(drone, telemetry(drone, 1))]))
        frames = await frames_until(comm, lambda f: any(x["type"] == "telemetry" for x in f))
        assert frames[-1]["drones"][drone]["seq"] == 1
        await pub.aclose()
        await comm.disconnect()

    run(scenario)


# -- what a viewer receives -------------------------------------------------------------------------


def test_a_viewer_gets_a_snapshot_then_telemetry_and_events(live_redis: str, user_with: Callable) -> None:
    token = issue_token(user_with(Role.VIEWER))
    rdb, drone = known_drone(live_redis)

    async def scenario() -> None:
        comm = communicator(f"/ws/fleet?token={token}")
        assert (await comm.connect(timeout=5))[0]
        snapshot = json.loads(await comm.receive_from(timeout=5))
        assert snapshot["type"] == "snapshot"
        assert snapshot["drones"][drone]["record"]["state"] == "ready"
        assert snapshot["drones"][drone]["telemetry"]["seq"] == 0
        pub = aioredis.Redis.from_url(live_redis)
        await pub.publish(keys.TELEMETRY_BATCH, batch.encode([(drone, telemetry(drone, 1))]))
        await pub.publish(keys.EVENTS, state_event(drone, 123))
        frames = await frames_until(comm, lambda f: len(f) >= 2)
        kinds = {f["type"]: f for f in frames}
        assert kinds["telemetry"]["drones"][drone]["seq"] == 1
        assert kinds["events"]["events"][0] == {
            "event": "StateChanged",
            "drone_id": drone,
            "at_ms": 123,
            "old": "unknown",
            "new": "ready",
        }
        await pub.aclose()
        await comm.disconnect()

    run(scenario)
    rdb.close()


def test_telemetry_is_coalesced_to_the_configured_rate(
    live_redis: str, user_with: Callable, settings: Any
) -> None:
    settings.FLEETDECK_WS_MAX_RATE_HZ = 4.0
    cookie = session_cookie(user_with(Role.VIEWER))
    drones = [new_id(), new_id()]
    duration_s = 2.0

    async def scenario() -> None:
        comm = communicator(headers=[cookie])
        assert (await comm.connect(timeout=5))[0]
        await comm.receive_from(timeout=5)  # snapshot
        pub = aioredis.Redis.from_url(live_redis)
        started = time.monotonic()
        published = 0
        last_seq: dict[str, int] = {}
        while time.monotonic() - started < duration_s:  # ~100 Hz per drone, 25x the limit
            for drone in drones:
                published += 1
                last_seq[drone] = published
                await pub.publish(keys.TELEMETRY_BATCH, batch.encode([(drone, telemetry(drone, published))]))
            await asyncio.sleep(0.01)

        def sent(frames: list[dict], drone: str) -> list[int]:
            return [
                f["drones"][drone]["seq"] for f in frames if f["type"] == "telemetry" and drone in f["drones"]
            ]

        # Coalescing never loses the newest message: each drone's last one arrives (within a period).
        frames = await frames_until(comm, lambda f: all(last_seq[d] in sent(f, d) for d in drones))
        elapsed = time.monotonic() - started
        allowed = 4.0 * elapsed + 2  # the rate over the whole time, plus the burst
        per_drone = {d: len(sent(frames, d)) for d in drones}
        assert all(3 <= count <= allowed for count in per_drone.values()), (per_drone, allowed, published)
        await pub.aclose()
        await comm.disconnect()

    run(scenario)


def test_events_are_delivered_in_order_and_never_dropped(live_redis: str, user_with: Callable) -> None:
    cookie = session_cookie(user_with(Role.OPERATOR))
    drone = new_id()
    count = 2000

    async def scenario() -> None:
        comm = communicator(headers=[cookie])
        assert (await comm.connect(timeout=5))[0]
        await comm.receive_from(timeout=5)
        pub = aioredis.Redis.from_url(live_redis)
        pipe = pub.pipeline(transaction=False)
        for index in range(count):  # as the bridge's writer does: one pipeline, telemetry mixed in
            pipe.publish(keys.EVENTS, log_event(drone, index))
            pipe.publish(keys.TELEMETRY_BATCH, batch.encode([(drone, telemetry(drone, index))]))
        await pipe.execute()
        frames = await frames_until(comm, lambda f: len(events_in(f)) >= count, 30)
        texts = [e["text"] for e in events_in(frames)]
        assert texts == [f"line {index}" for index in range(count)]
        await pub.aclose()
        await comm.disconnect()

    run(scenario)


def test_a_slow_client_does_not_hold_up_others_and_is_told_what_it_lost(
    live_redis: str, user_with: Callable, settings: Any
) -> None:
    settings.FLEETDECK_WS_MAX_RATE_HZ = 50.0
    settings.FLEETDECK_WS_MIN_GAP_MS = 0.0
    settings.FLEETDECK_WS_MAX_BACKLOG = 5
    cookie = session_cookie(user_with(Role.VIEWER))
    drone = new_id()
    rounds = 100

    async def scenario() -> None:
        slow = communicator(headers=[cookie], output_limit=3)  # reads nothing until the end
        fast = communicator(headers=[cookie])
        assert (await slow.connect(timeout=5))[0]
        assert (await fast.connect(timeout=5))[0]
        await fast.receive_from(timeout=5)
        pub = aioredis.Redis.from_url(live_redis)
        for index in range(rounds):
            await pub.publish(keys.TELEMETRY_BATCH, batch.encode([(drone, telemetry(drone, index))]))
            await asyncio.sleep(0.03)  # slower than the 50 Hz limit: each one is a frame
        await pub.publish(keys.EVENTS, log_event(drone, 0))
        fast_frames = await frames_until(fast, lambda f: bool(f) and f[-1]["type"] == "events")
        fast_seqs = [f["drones"][drone]["seq"] for f in fast_frames if f["type"] == "telemetry"]
        assert len(fast_seqs) >= rounds * 0.9, len(fast_seqs)  # the fast one got (nearly) all
        assert not any(f["type"] == "dropped" for f in fast_frames)

        slow_frames = await frames_until(slow, lambda f: bool(f) and f[-1]["type"] == "events")
        dropped = sum(f["count"] for f in slow_frames if f["type"] == "dropped")
        slow_telemetry = [f for f in slow_frames if f["type"] == "telemetry"]
        assert dropped >= rounds - 20, dropped
        # Nothing is lost silently: every sample is either delivered or counted as dropped.
        assert len(slow_telemetry) + dropped == len(fast_seqs)
        assert slow_telemetry[-1]["drones"][drone]["seq"] == fast_seqs[-1]
        await pub.aclose()
        await slow.disconnect()
        await fast.disconnect()

    run(scenario)


def test_after_the_bridge_rebuilt_an_empty_redis_every_client_gets_a_new_snapshot(
    live_redis: str, user_with: Callable
) -> None:
    """A snapshot read while Redis was empty (it restarted) missed drones the bridge then wrote
    back; the bridge's LiveStateRebuilt event sends each client the fleet again."""
    token = issue_token(user_with(Role.VIEWER))
    drone = new_id()
    rdb = redis.Redis.from_url(live_redis)

    async def scenario() -> None:
        comm = communicator(f"/ws/fleet?token={token}")
        assert (await comm.connect(timeout=5))[0]
        first = json.loads(await comm.receive_from(timeout=5))
        assert first["type"] == "snapshot" and drone not in first["drones"]
        rdb.sadd(keys.DRONES, drone)
        rdb.set(keys.record(drone), json.dumps({"droneId": drone, "state": "ready"}))
        pub = aioredis.Redis.from_url(live_redis)
        await pub.publish(
            keys.EVENTS, json.dumps(event_to_dict(LiveStateRebuilt(1, 1)), separators=(",", ":"))
        )
        frames = await frames_until(comm, lambda f: any(x["type"] == "snapshot" for x in f))
        assert events_in(frames)[0]["event"] == "LiveStateRebuilt"  # the event first, then the fleet
        assert frames[-1]["drones"][drone]["record"]["state"] == "ready"
        await pub.aclose()
        await comm.disconnect()

    run(scenario)


def test_telemetry_arriving_while_the_snapshot_is_read_waits_behind_it(
    live_redis: str, user_with: Callable, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The snapshot is read from Redis after the subscription is live; a telemetry batch published
    meanwhile reaches the hub first, and flushed at once it would go out before the snapshot. The
    read is made slow here (a batch published, then time for a flush) so that the batch comes
    during it on every run."""
    token = issue_token(user_with(Role.VIEWER))
    rdb, drone = known_drone(live_redis)
    read_snapshot = Hub.snapshot

    async def slow_snapshot(redis_client: aioredis.Redis, clients: Any) -> list[str]:
        frames = await read_snapshot(redis_client, clients)
        await redis_client.publish(keys.TELEMETRY_BATCH, batch.encode([(drone, telemetry(drone, 1))]))
        await asyncio.sleep(0.3)  # the reader hands the batch on and the flush timer fires
        return frames

    monkeypatch.setattr(Hub, "snapshot", staticmethod(slow_snapshot))

    async def scenario() -> None:
        comm = communicator(f"/ws/fleet?token={token}")
        assert (await comm.connect(timeout=5))[0]
        frames = await frames_until(comm, lambda f: any(x["type"] == "telemetry" for x in f))
        assert [f["type"] for f in frames] == ["snapshot", "telemetry"]
        assert frames[0]["drones"][drone]["telemetry"]["seq"] == 0
        assert frames[1]["drones"][drone]["seq"] == 1
        await comm.disconnect()

    run(scenario)
    rdb.close()
