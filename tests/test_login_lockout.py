"""The login lockout through daphne, the ASGI server ``./fleetdeck run`` uses: Django runs the
middleware on its async path there (django-axes' lockout page comes from another function than
under WSGI), on a real database configured by the environment variables. The server is told it
sits behind one proxy, so that each test is a client of its own address (``X-Forwarded-For``)."""

from __future__ import annotations

import http.cookiejar
import os
import re
import subprocess
import sys
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Iterator

import pytest

from fleet.tests.support import migrate
from tests.support.fleet import ROOT
from tests.support.ground import WebServer

LIMIT = 3
LOCKOUT_S = 120
PASSWORD = "a long enough passphrase"


@pytest.fixture(scope="module")
def web(redis_url: str, tmp_path_factory: pytest.TempPathFactory) -> Iterator[WebServer]:
    tmp = tmp_path_factory.mktemp("lockout")
    database_url = f"sqlite:///{tmp / 'db.sqlite3'}"
    migrate(database_url)
    env = {"DATABASE_URL": database_url, "REDIS_URL": redis_url}
    accounts = "".join(
        f"call_command('create_operator', {name!r}, role={role!r}, password={PASSWORD!r}); "
        for name, role in (("olga", "operator"), ("boss", "admin"), ("fresh", "operator"))
    )
    code = f"import django; django.setup(); from django.core.management import call_command; {accounts}"
    subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT,
        env={**os.environ, **env, "DJANGO_SETTINGS_MODULE": "webapp.settings"},
        check=True,
        capture_output=True,
        timeout=60,
    )
    server = WebServer(
        {
            **env,
            "FLEETDECK_LOGIN_FAILURE_LIMIT": str(LIMIT),
            "FLEETDECK_LOGIN_LOCKOUT_S": str(LOCKOUT_S),
            "FLEETDECK_TRUSTED_PROXIES": "1",
        }
    )
    yield server
    server.stop()


def _login(
    base_url: str, path: str, username: str, password: str, client: str
) -> tuple[int, dict[str, str], str]:
    """GET the form (for its CSRF token), POST it as from address ``client``; the status, headers
    and body of the answer."""
    jar = http.cookiejar.CookieJar()

    class NoRedirect(urllib.request.HTTPRedirectHandler):
        def redirect_request(self, *args: object, **kwargs: object) -> None:
            return None

    opener = urllib.request.build_opener(urllib.request.HTTPCookieProcessor(jar), NoRedirect)
    opener.addheaders = [("X-Forwarded-For", client)]
    with opener.open(base_url + path, timeout=30) as form:
        token = re.search(r'name="csrfmiddlewaretoken" value="([^"]+)"', form.read().decode())
    assert token is not None
    data = urllib.parse.urlencode(
        {"username": username, "password": password, "csrfmiddlewaretoken": token[1]}
    ).encode()
    request = urllib.request.Request(base_url + path, data=data, headers={"Referer": base_url + path})
    try:
        with opener.open(request, timeout=30) as reply:
            return reply.status, dict(reply.headers), reply.read().decode()
    except urllib.error.HTTPError as exc:
        return exc.code, dict(exc.headers), exc.read().decode()


@pytest.mark.parametrize(
    ("path", "username", "client"),
    [("/api-auth/login/", "olga", "203.0.113.1"), ("/admin/login/", "boss", "203.0.113.2")],
)
def test_daphne_locks_out_a_guessed_account_with_the_lockout_page(
    web: WebServer, path: str, username: str, client: str
) -> None:
    for _ in range(LIMIT - 1):
        status, _, page = _login(web.base_url, path, username, "wrong password", client)
        assert status == 200 and "csrfmiddlewaretoken" in page  # the form again
    status, headers, page = _login(web.base_url, path, username, "wrong password", client)
    assert status == 429, page
    status, headers, page = _login(web.base_url, path, username, PASSWORD, client)
    assert status == 429, page
    assert "Too many failed logins" in page and f"as <strong>{username}</strong>" in page
    assert "locked for the next 2 minutes" in page
    assert 0 < int(headers["Retry-After"]) <= LOCKOUT_S


def test_daphne_lets_the_right_password_in_below_the_limit(web: WebServer) -> None:
    for _ in range(LIMIT - 1):
        status, _, _ = _login(web.base_url, "/api-auth/login/", "fresh", "wrong password", "203.0.113.3")
        assert status == 200
    status, headers, _ = _login(web.base_url, "/api-auth/login/", "fresh", PASSWORD, "203.0.113.3")
    assert status == 302, headers
