"""The browser pages as Django serves them: who gets which page, what each page is told, and
the tags that load the front-end build."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from django.contrib.auth import get_user_model
from django.http import FileResponse
from django.test import Client

from accounts.roles import Role, grant_role
from webapp.pages.assets import FrontendNotBuilt, Manifest
from webapp.pages.settings import Position

pytestmark = pytest.mark.django_db
PASSWORD = "a long enough passphrase"


def _user(name: str, role: Role | None) -> Any:
    user = get_user_model().objects.create_user(name, password=PASSWORD)
    if role is not None:
        grant_role(user, role)
    return user


def _config(response: Any) -> dict[str, Any]:
    html = response.content.decode()
    start = html.index('<script id="fleetdeck-config" type="application/json">') + len(
        '<script id="fleetdeck-config" type="application/json">'
    )
    return json.loads(html[start : html.index("</script>", start)])


def test_an_anonymous_visitor_is_sent_to_the_login_page(client: Client, dist: Path) -> None:
    response = client.get("/")
    assert response.status_code == 302
    assert response["Location"] == "/login?next=/"


def test_the_login_page_is_the_products_and_logs_in_to_the_fleet_page(client: Client, dist: Path) -> None:
    _user("olga", Role.OPERATOR)
    page = client.get("/login")
    assert page.status_code == 200
    html = page.content.decode()
    assert 'class="login-card"' in html and "csrfmiddlewaretoken" in html
    assert '<link rel="stylesheet" href="/static/assets/main-BBBBbbbb.css">' in html
    response = client.post("/login", {"username": "olga", "password": PASSWORD, "next": "/"})
    assert (response.status_code, response["Location"]) == (302, "/")
    assert client.get("/").status_code == 200


def test_a_wrong_password_shows_the_form_again_with_an_error(client: Client, dist: Path) -> None:
    _user("olga", Role.OPERATOR)
    response = client.post("/login", {"username": "olga", "password": "wrong"})
    assert response.status_code == 200
    assert 'class="form-errors"' in response.content.decode()
    assert "_auth_user_id" not in client.session


def test_logging_out_ends_the_session_and_returns_to_the_login_page(client: Client, dist: Path) -> None:
    client.force_login(_user("olga", Role.OPERATOR))
    response = client.post("/logout")
    assert (response.status_code, response["Location"]) == (302, "/login")
    assert client.get("/").status_code == 302


def test_an_operator_is_told_it_may_command(client: Client, dist: Path) -> None:
    client.force_login(_user("olga", Role.OPERATOR))
    response = client.get("/")
    config = _config(response)
    assert config["user"] == {"name": "olga", "role": "operator"}
    assert config["canCommand"] is True
    assert config["csrfToken"]
    html = response.content.decode()
    assert 'data-role="operator"' in html and 'data-page="fleet"' in html


def test_a_viewer_is_told_it_may_not_command(client: Client, dist: Path) -> None:
    client.force_login(_user("vera", Role.VIEWER))
    config = _config(client.get("/"))
    assert config["user"]["role"] == "viewer"
    assert config["canCommand"] is False


def test_a_user_without_a_role_gets_an_explanation_instead_of_the_fleet(client: Client, dist: Path) -> None:
    client.force_login(_user("nobody", None))
    response = client.get("/")
    assert response.status_code == 403
    assert "Your account has no role" in response.content.decode()
    assert "fleetdeck-config" not in response.content.decode()


def test_the_map_settings_reach_the_page(client: Client, dist: Path, settings: Any) -> None:
    settings.FLEETDECK_TILE_URL = None
    settings.FLEETDECK_GROUND_POSITION = Position(40.63349, -8.66081, 8.2)
    settings.FLEETDECK_TRAIL_MINUTES = 2.5
    client.force_login(_user("olga", Role.OPERATOR))
    config = _config(client.get("/"))
    assert config["map"]["tileUrl"] is None
    assert config["map"]["ground"] == {"lat": 40.63349, "lon": -8.66081, "alt": 8.2}
    assert config["trailMinutes"] == 2.5


def test_a_page_loads_its_entry_and_its_own_module_with_their_styles(client: Client, dist: Path) -> None:
    client.force_login(_user("olga", Role.OPERATOR))
    html = client.get("/").content.decode()
    head = html[: html.index("</head>")]
    assert head.count('rel="stylesheet"') == 3
    for css in ("main-BBBBbbbb.css", "shared-FFFFffff.css", "fleet-EEEEeeee.css"):
        assert f'href="/static/assets/{css}"' in head
    assert '<link rel="modulepreload" href="/static/assets/shared-DDDDdddd.js">' in head
    assert '<link rel="modulepreload" href="/static/assets/fleet-CCCCcccc.js">' in head
    assert '<script type="module" src="/static/assets/main-AAAAaaaa.js"></script>' in head


def test_without_a_build_the_error_says_how_to_make_one(tmp_path: Path) -> None:
    with pytest.raises(FrontendNotBuilt, match=r"not built .* run \./fleetdeck run"):
        Manifest(tmp_path).assets("fleet")


def test_a_rebuild_is_picked_up_without_a_restart(dist: Path) -> None:
    manifest = Manifest(dist)
    assert manifest.assets(None).script == "assets/main-AAAAaaaa.js"
    path = dist / ".vite" / "manifest.json"
    body = json.loads(path.read_text())
    body["src/main.ts"]["file"] = "assets/main-ZZZZzzzz.js"
    path.write_text(json.dumps(body, indent=1))  # another size: a new stamp even on a coarse clock
    assert manifest.assets(None).script == "assets/main-ZZZZzzzz.js"


def test_a_manifest_without_the_entry_is_refused(dist: Path) -> None:
    (dist / ".vite" / "manifest.json").write_text('{"other.ts": {"file": "x.js"}}')
    with pytest.raises(FrontendNotBuilt, match=r"has no entry 'src/main\.ts'"):
        Manifest(dist).assets(None)


def test_local_tiles_are_served_to_logged_in_users(client: Client, tmp_path: Path, settings: Any) -> None:
    tile = tmp_path / "tiles" / "17" / "62341" / "49012.png"
    tile.parent.mkdir(parents=True)
    tile.write_bytes(b"\x89PNG\r\n\x1a\n fake")
    settings.FLEETDECK_TILES_DIR = tmp_path / "tiles"
    assert client.get("/tiles/17/62341/49012.png").status_code == 302  # to the login page
    client.force_login(_user("vera", Role.VIEWER))
    response = client.get("/tiles/17/62341/49012.png")
    assert response.status_code == 200
    assert response["Content-Type"] == "image/png"
    assert isinstance(response, FileResponse)
    assert b"".join(response.streaming_content).endswith(b"fake")
    assert client.get("/tiles/17/62341/49013.png").status_code == 404
    assert client.get("/tiles/17/62341/49012.exe").status_code == 404


def test_without_a_tile_folder_no_tile_is_served(client: Client, settings: Any) -> None:
    settings.FLEETDECK_TILES_DIR = None
    client.force_login(_user("vera", Role.VIEWER))
    assert client.get("/tiles/1/0/0.png").status_code == 404


def test_the_api_docs_page_loads_swagger_ui_from_this_server(client: Client) -> None:
    html = client.get("/api/docs").content.decode()
    assert "/static/drf_spectacular_sidecar/swagger-ui-dist/swagger-ui-bundle.js" in html
    assert "cdn" not in html.lower()
