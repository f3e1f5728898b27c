"""The real stack for the browser tests, once per module: a ground station (bridge and daphne on
one SQLite file and one Redis database), three simulated drones with their agents, an operator
and a viewer with passwords, and Debian's Chromium. Each test gets its own browser context
(1366x768) logged in through the login form, and fails on any console error of its page.

The map shows the coordinate grid only (``FLEETDECK_TILE_URL=none``): this machine has no
internet, and a test must not depend on a tile server.
"""

from __future__ import annotations

import secrets
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import pytest
import redis
from playwright.sync_api import Browser, Page, ViewportSize

from tests.support.browser import ChromiumMissing, ConsoleWatch, chromium, log_in
from tests.support.ground import Api, GroundStation
from tests.support.ground_fleet import GroundFleet

#: Redis database of this package (other modules: 0, 5, 7, 8).
REDIS_DB = 9
DRONES = ["drone01", "drone02", "drone03"]
#: Near the simulator's spawn point (40.633490, -8.660815), so the map frames both.
GROUND_POSITION = "40.63340,-8.66070,8.2"
DRONE_TIMEOUT_MS = 2000
BRIDGE_ENV = {
    "FLEETDECK_DRONE_TIMEOUT_MS": str(DRONE_TIMEOUT_MS),
    "FLEETDECK_MONITOR_PERIOD_MS": "100",
    "FLEETDECK_HEARTBEAT_PERIOD_MS": "200",
}
WEB_ENV = {
    "FLEETDECK_TILE_URL": "none",
    "FLEETDECK_GROUND_POSITION": GROUND_POSITION,
    "FLEETDECK_CMD_WAIT_MAX_S": "120",
}
VIEWPORT: ViewportSize = {"width": 1366, "height": 768}
#: Simulated time runs twice as fast as wall time. Not faster: the autopilot disarms a drone left
#: armed on the ground after 10 simulated seconds, and on a loaded machine the take-off that
#: follows an arm can take seconds to arrive.
SPEEDUP = 2.0


@dataclass
class Person:
    name: str
    password: str
    api: Api


@dataclass
class Stack:
    ground: GroundStation
    fleet: GroundFleet
    operator: Person
    viewer: Person

    @property
    def base_url(self) -> str:
        assert self.ground.web is not None
        return self.ground.web.base_url


@dataclass
class BrowserPage:
    page: Page
    console: ConsoleWatch


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    try:
        with chromium() as launched:
            yield launched
    except ChromiumMissing as exc:
        pytest.fail(str(exc), pytrace=False)


@pytest.fixture(scope="module")
def stack(redis_url: str, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    url = redis_url.rsplit("/", 1)[0] + f"/{REDIS_DB}"
    client = redis.Redis.from_url(url)
    client.flushdb()
    ground = GroundStation(url, tmp_path_factory.mktemp("ground"), BRIDGE_ENV, WEB_ENV)
    fleet = None
    try:
        people = {}
        for role in ("operator", "viewer"):
            password = secrets.token_urlsafe(12)
            token = ground.user(f"browser-{role}", role, password)
            people[role] = Person(f"browser-{role}", password, ground.api(token))
        fleet = GroundFleet(ground, tmp_path_factory.mktemp("fleet"), DRONES, speedup=SPEEDUP)
        yield Stack(ground, fleet, people["operator"], people["viewer"])
    finally:
        if fleet is not None:
            fleet.stop()
        ground.stop()
        client.flushdb()
        client.close()


@pytest.fixture
def open_page(stack: Stack, browser: Browser) -> Iterator[Callable[[Person], BrowserPage]]:
    """``open_page(person)``: a fresh context logged in as ``person`` on the fleet page; at the end
    of the test, the page must have logged no console error."""
    opened: list[tuple[BrowserPage, object]] = []

    def open_as(person: Person | None, viewport: ViewportSize = VIEWPORT) -> BrowserPage:
        """Logged in as ``person``; None: a visitor, on a blank page."""
        context = browser.new_context(viewport=viewport)
        page = context.new_page()
        # The machine is shared: generous deadlines (every wait ends as soon as its condition holds).
        page.set_default_timeout(60_000)
        watched = BrowserPage(page, ConsoleWatch(page))
        opened.append((watched, context))
        if person is not None:
            log_in(page, stack.base_url, person.name, person.password)
        return watched

    yield open_as
    try:
        for watched, _ in opened:
            assert watched.console.errors == [], f"console errors: {watched.console.errors}"
    finally:
        for _, context in opened:
            context.close()  # type: ignore[attr-defined]


@pytest.fixture(autouse=True)
def process_logs(stack: Stack) -> Iterator[None]:
    """The processes' logs follow each test (pytest shows them when it fails)."""
    yield
    print(stack.ground.outputs() + stack.fleet.outputs())
