"""The fleet page in a real browser against the real stack (tests/browser/conftest.py): logging
in, the drones on the map and moving, a flight commanded from the panel and checked against the
simulator's ground truth, what a viewer sees, a refusal in words, the whole-fleet actions, and
the page recovering from a dropped websocket. Screenshots go to var/screenshots/.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import Any

from playwright.sync_api import Page, expect

from agent.protocol.schemas import COMMAND_MODES
from tests.browser.conftest import DRONE_TIMEOUT_MS, DRONES, BrowserPage, Stack
from tests.ros_probe import wait_until
from tests.support.browser import screenshot
from tests.support.fleet import distance_m
from tests.support.ground import Api

OpenPage = Callable[..., BrowserPage]
#: How close the simulated vehicle ends to a target (the agent's acceptance radius is 0.5 m).
ACCEPTANCE_M = 0.5
FLIGHT_S = 90


def command(cmd: str, **params: Any) -> dict[str, Any]:
    return {"mode": COMMAND_MODES[cmd], "cmd": cmd, **params}


def wait_ready(api: Api, drone_ids: list[str], timeout_s: float = 120) -> None:
    """Until the API shows every drone ready on the ground (a test starts from there)."""

    def ready() -> bool:
        states = {d["info"]["droneId"]: d["info"]["state"] for d in api.drones()}
        return all(states.get(drone_id) == "ready" for drone_id in drone_ids)

    wait_until(
        ready, timeout_s, f"{drone_ids} ready; API: {[d['info'] for d in api.drones()]}", interval_s=0.2
    )


def take_off(api: Api, drone_id: str, alt: float = 5) -> None:
    """Arm, then take off through the API. The autopilot disarms a drone left armed on the ground
    after a few (simulated) seconds; on a loaded machine that can fall between the two commands,
    and the take-off then fails with "disarmed": arm again, as an operator would."""
    for _ in range(3):
        assert api.status(drone_id, command("arm"), "end")["state"] == "success"
        finish = api.status(drone_id, command("takeoff", alt=alt), "end", 60)
        if finish["state"] != "failure" or finish.get("reason") != "disarmed":
            break
    assert finish["state"] == "finish", finish


def land(api: Api, drone_id: str) -> None:
    finish = api.status(drone_id, command("land"), "end", FLIGHT_S)
    assert finish["state"] == "finish", finish


def wait_live(page: Page) -> None:
    expect(page.locator("#link-badge")).to_have_attribute("data-state", "live", timeout=30_000)


def row(page: Page, drone_id: str) -> Any:
    return page.locator(f".drone-viewport .drone-row[data-drone='{drone_id}']")


def select(page: Page, drone_id: str) -> None:
    row(page, drone_id).click()
    expect(page.locator(".panel-title")).to_have_text(drone_id)


def confirm(page: Page, title: str) -> None:
    dialog = page.locator("dialog.confirm-dialog")
    expect(dialog).to_be_visible()
    expect(dialog.locator("h2")).to_have_text(title)
    dialog.locator("[data-confirm]").click()
    expect(dialog).to_have_count(0)


def result(page: Page, name: str) -> Any:
    return page.locator(f"[data-result='{name}']")


def on_map(page: Page, drone_id: str) -> dict[str, Any]:
    """Where the page drew the drone, where Leaflet puts its position, and the canvas pixel there."""
    return page.evaluate(
        """(id) => {
            const fd = window.fleetdeck;
            const view = fd.store.get(id);
            if (!view || !view.telemetry) return null;
            const p = view.telemetry.position;
            const expected = fd.map.latLngToContainerPoint([p.lat, p.lon]);
            const drawn = fd.layer.drawnAt(id);
            const canvas = document.querySelector("canvas.drone-canvas");
            const ratio = window.devicePixelRatio || 1;
            const [x, y] = [Math.round(expected.x * ratio), Math.round(expected.y * ratio)];
            const pixel = canvas.getContext("2d").getImageData(x, y, 1, 1).data;
            return {lat: p.lat, lon: p.lon, expected: {x: expected.x, y: expected.y}, drawn, alpha: pixel[3]};
        }""",
        drone_id,
    )


# -- logging in -----------------------------------------------------------------------------------


def test_a_visitor_logs_in_on_the_login_page_and_sees_the_fleet_with_user_and_role(
    stack: Stack, open_page: OpenPage
) -> None:
    page = open_page(None).page
    page.goto(f"{stack.base_url}/")
    expect(page).to_have_url(f"{stack.base_url}/login?next=/")
    expect(page.locator(".login-card h1")).to_have_text("Fleetdeck")
    screenshot(page, "login")
    page.fill("input[name=username]", stack.operator.name)
    page.fill("input[name=password]", "not the password")
    page.click("button[type=submit]")
    expect(page.locator(".form-errors")).to_contain_text("Please enter a correct username and password")
    screenshot(page, "login-refused")
    page.fill("input[name=password]", stack.operator.password)
    with page.expect_navigation():
        page.click("button[type=submit]")
    expect(page).to_have_url(f"{stack.base_url}/")
    expect(page.locator(".user-name")).to_have_text(stack.operator.name)
    expect(page.locator(".role")).to_have_text("operator")
    wait_live(page)
    expect(page.locator(".drone-viewport .drone-row:not([hidden])")).to_have_count(len(DRONES))
    screenshot(page, "fleet-operator-1366x768")


def test_the_page_fits_a_1920x1080_screen(stack: Stack, open_page: OpenPage) -> None:
    page = open_page(stack.operator, {"width": 1920, "height": 1080}).page
    wait_live(page)
    select(page, "drone01")
    side = page.locator(".fleet-side").bounding_box()
    assert side is not None and side["x"] + side["width"] <= 1920
    screenshot(page, "fleet-operator-1920x1080")


# -- the map --------------------------------------------------------------------------------------


def test_the_simulated_drones_are_drawn_on_the_map_where_they_are_and_move_with_them(
    stack: Stack, open_page: OpenPage
) -> None:
    api = stack.operator.api
    wait_ready(api, DRONES)
    page = open_page(stack.viewer).page
    wait_live(page)
    for drone_id in DRONES:
        wait_until(partial(on_map, page, drone_id), 20, f"{drone_id} on the map")
        seen = on_map(page, drone_id)
        assert seen["drawn"] is not None, seen
        # Drawn where Leaflet itself puts the drone's position, and the canvas is painted there.
        assert abs(seen["drawn"]["x"] - seen["expected"]["x"]) < 1.0, seen
        assert abs(seen["drawn"]["y"] - seen["expected"]["y"]) < 1.0, seen
        assert seen["alpha"] > 0, seen

    take_off(api, "drone02")
    before = on_map(page, "drone02")
    try:
        reply = api.cmd("drone02", command("move", y=20, speed=4), "start")
        assert reply.status == 200, reply

        def moved() -> dict[str, Any] | None:
            now = on_map(page, "drone02")
            far = distance_m(before["lat"], before["lon"], now["lat"], now["lon"]) >= 10
            return now if far else None

        after = wait_until(moved, 60, "drone02 to move 10 m on the page")
        dx = after["drawn"]["x"] - before["drawn"]["x"]
        dy = after["drawn"]["y"] - before["drawn"]["y"]
        assert (dx * dx + dy * dy) ** 0.5 >= 10, (before, after)  # the marker moved on the screen
        expect(row(page, "drone02").locator(".col-alt")).not_to_have_text("0.0 m")
        screenshot(page, "fleet-drone-moving")
    finally:
        land(api, "drone02")


# -- commanding from the panel --------------------------------------------------------------------


def test_an_operator_takes_off_goes_to_a_clicked_point_and_lands_from_the_panel(
    stack: Stack, open_page: OpenPage
) -> None:
    wait_ready(stack.operator.api, ["drone01"])
    page = open_page(stack.operator).page
    wait_live(page)
    select(page, "drone01")
    sim = stack.fleet

    page.click("[data-command='arm']")
    expect(result(page, "quick")).to_have_text("Done", timeout=20_000)
    wait_until(lambda: sim.truth("drone01")["armed"], 10, "drone01 armed")
    page.click("[data-command='disarm']")  # on the ground: no confirmation
    expect(result(page, "quick")).to_have_text("Done", timeout=20_000)
    wait_until(lambda: not sim.truth("drone01")["armed"], 10, "drone01 disarmed")
    # The page decides from the telemetry it has shown, which on a busy host arrives later.
    expect(page.locator("dd[data-field='Armed']")).to_have_text("disarmed", timeout=10_000)

    # Take off arms the disarmed drone first, then climbs.
    page.fill("input[name='takeoff-alt']", "5")
    page.click("[data-command='takeoff']")
    expect(page.locator("dialog.confirm-dialog")).to_contain_text(
        "will be armed, then climb to 5.0 m above home"
    )
    screenshot(page, "confirm-takeoff")
    confirm(page, "Take off drone01?")
    expect(result(page, "takeoff")).to_have_text("Finished", timeout=FLIGHT_S * 1000)
    assert abs(sim.truth("drone01")["relative_alt"] - 5) <= ACCEPTANCE_M

    # Pick the target 12 m east and 8 m north of the drone with a click on the map.
    start = on_map(page, "drone01")
    target = {"lat": start["lat"] + 8 / 111_195, "lon": start["lon"] + 12 / (111_195 * 0.7588)}
    point = page.evaluate("(t) => window.fleetdeck.map.latLngToContainerPoint([t.lat, t.lon])", target)
    page.click("[data-command='pick']")
    box = page.locator("#map").bounding_box()
    assert box is not None
    page.mouse.click(box["x"] + point["x"], box["y"] + point["y"])
    picked_lat = float(page.input_value("input[name='goto-lat']"))
    picked_lon = float(page.input_value("input[name='goto-lon']"))
    assert distance_m(picked_lat, picked_lon, target["lat"], target["lon"]) < 1.0  # a pixel or two
    page.fill("input[name='goto-alt']", "8")
    page.fill("input[name='goto-speed']", "3")
    page.click("[data-command='goto']")
    confirm(page, "Send drone01 to the picked point?")
    expect(result(page, "goto")).to_contain_text("Started", timeout=20_000)
    screenshot(page, "drone-panel-go-to")
    expect(result(page, "goto")).to_have_text("Finished", timeout=FLIGHT_S * 1000)
    truth = sim.truth("drone01")
    assert distance_m(truth["lat"], truth["lon"], picked_lat, picked_lon) <= ACCEPTANCE_M + 0.2, truth
    assert abs(truth["relative_alt"] - 8) <= ACCEPTANCE_M, truth

    page.click("[data-command='land']")
    expect(result(page, "quick")).to_have_text("Finished", timeout=FLIGHT_S * 1000)
    landed = sim.truth("drone01")
    assert landed["relative_alt"] < 0.3 and landed["landed"], landed
    # The log shows who sent each command, newest first.
    first = page.locator(".log-lines .log-line").first
    expect(page.locator(".log-lines")).to_contain_text(f"(by user {stack.operator.name})")
    expect(first).to_be_visible()


def test_a_viewer_sees_the_fleet_and_the_drone_but_no_command_controls(
    stack: Stack, open_page: OpenPage
) -> None:
    page = open_page(stack.viewer).page
    wait_live(page)
    expect(page.locator(".role")).to_have_text("viewer")
    select(page, "drone01")
    expect(page.locator("dd[data-field='Position']")).to_contain_text("40.6")
    expect(page.locator(".link-state")).to_contain_text("Link ok")
    expect(page.locator(".command-panel")).to_have_count(0)
    expect(page.locator("[data-command]")).to_have_count(0)
    expect(page.locator("[data-fleet-action]")).to_have_count(0)
    screenshot(page, "fleet-viewer")


def test_a_refused_command_is_explained_in_words_next_to_its_control(
    stack: Stack, open_page: OpenPage
) -> None:
    opened = open_page(stack.operator)
    page = opened.page
    wait_live(page)
    wait_ready(stack.operator.api, ["drone03"])
    stack.fleet.kill_agent("drone03")
    try:
        expect(row(page, "drone03").locator(".col-state")).to_have_text(
            "unknown", timeout=DRONE_TIMEOUT_MS + 15_000
        )
        select(page, "drone03")
        expect(page.locator(".link-state")).to_contain_text("TIMED OUT")
        # Chromium logs every answer of 400 or more as a console error: this 409 is the one expected.
        with opened.console.expect(r"status of 409 \(Conflict\) \(http://[^)]*/api/drones/drone03/cmd\)"):
            page.click("[data-command='arm']")
            expect(result(page, "quick")).to_have_text(
                "Refused: the ground has lost contact with the drone. "
                "Drone03 cannot take 'arm': it timed out (no message received recently)."
            )
        screenshot(page, "refused-409")
    finally:
        stack.fleet.start_agent("drone03")
    wait_ready(stack.operator.api, ["drone03"])


# -- the whole fleet ------------------------------------------------------------------------------


def test_hold_all_then_return_all_report_each_drone(stack: Stack, open_page: OpenPage) -> None:
    api = stack.operator.api
    wait_ready(api, DRONES)
    page = open_page(stack.operator).page
    wait_live(page)
    home = stack.fleet.truth("drone03")["home"]
    take_off(api, "drone03")
    away = {"lat": home["lat"] + 60 / 111_195, "lon": home["lon"]}
    assert api.cmd("drone03", command("goto", speed=2, **away), "start").status == 200
    expect(row(page, "drone03").locator(".col-state")).to_have_text("active")

    page.click("[data-fleet-action='cancel']")
    confirm(page, "Hold all: 1 drone?")
    card = page.locator(".fleet-card")
    expect(card.locator("li[data-drone='drone03'] .command-result")).to_have_text("Done", timeout=20_000)
    for other in ("drone01", "drone02"):
        expect(card.locator(f"li[data-drone='{other}']")).to_contain_text("Not sent: nothing to stop (ready)")
    wait_until(lambda: stack.fleet.truth("drone03")["speed"] < 0.3, 30, "drone03 to hold its position")

    page.click("[data-fleet-action='return']")
    confirm(page, "Return all: 1 drone?")
    expect(card.locator("li[data-drone='drone03'] .command-result")).to_contain_text(
        "Started", timeout=20_000
    )
    screenshot(page, "fleet-return-all")
    expect(card.locator("li[data-drone='drone03'] .command-result")).to_have_text(
        "Finished", timeout=FLIGHT_S * 2000
    )
    landed = stack.fleet.truth("drone03")
    assert distance_m(landed["lat"], landed["lon"], home["lat"], home["lon"]) <= 1.5, landed
    assert landed["relative_alt"] < 0.3, landed


# -- the live link --------------------------------------------------------------------------------


def test_the_page_shows_the_dropped_websocket_and_recovers_when_the_server_is_back(
    stack: Stack, open_page: OpenPage
) -> None:
    opened = open_page(stack.operator)
    page = opened.page
    wait_live(page)
    select(page, "drone01")
    # While the server is down the browser reports the refused connections: those, and only
    # those, are expected.
    with opened.console.expect(
        r"WebSocket connection to .* failed", r"net::ERR_", r"Failed to load resource"
    ):
        stack.ground.stop_web()
        try:
            expect(page.locator("#link-badge")).to_have_attribute(
                "data-state", "reconnecting", timeout=15_000
            )
            expect(page.locator(".link-state")).to_have_text(
                "This page is not live: values may be out of date."
            )
            screenshot(page, "websocket-reconnecting")
        finally:
            stack.ground.start_web()
        wait_live(page)
    stamp = page.evaluate("() => window.fleetdeck.store.get('drone01').telemetry.timestamp")
    wait_until(
        lambda: page.evaluate("() => window.fleetdeck.store.get('drone01').telemetry.timestamp") > stamp,
        15,
        "fresh telemetry after the reconnection",
    )
    expect(page.locator(".link-state")).to_contain_text("Link ok")


def test_logging_out_leads_back_to_the_login_page(stack: Stack, open_page: OpenPage) -> None:
    page = open_page(stack.viewer).page
    wait_live(page)
    with page.expect_navigation():
        page.click(".logout-form button")
    expect(page).to_have_url(f"{stack.base_url}/login")
    page.goto(f"{stack.base_url}/")
    expect(page).to_have_url(f"{stack.base_url}/login?next=/")
