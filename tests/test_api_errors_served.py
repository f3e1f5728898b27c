"""The API's errors as a client of the running web server gets them (daphne decodes the path and
reads the body itself): each case found by probing the stack answers JSON ``{code, detail}``."""

from __future__ import annotations

import json
import urllib.error
import urllib.request
from collections.abc import Iterator

import pytest

from fleet.tests.support import migrate
from tests.support.ground import WebServer, create_user


@pytest.fixture(scope="module")
def served(redis_url: str, tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[WebServer, str]]:
    database_url = f"sqlite:///{tmp_path_factory.mktemp('errors') / 'db.sqlite3'}"
    migrate(database_url)
    token = create_user(database_url, redis_url, "olga", "operator")
    server = WebServer({"DATABASE_URL": database_url, "REDIS_URL": redis_url})
    yield server, token
    server.stop()


def _request(url: str, token: str, method: str = "GET", body: bytes | None = None) -> tuple[int, str, dict]:
    headers = {"Authorization": f"Token {token}", "Content-Type": "application/json"}
    request = urllib.request.Request(url, data=body, method=method, headers=headers)
    try:
        with urllib.request.urlopen(request, timeout=60) as reply:
            return reply.status, reply.headers["Content-Type"], json.loads(reply.read())
    except urllib.error.HTTPError as exc:
        return exc.code, exc.headers["Content-Type"], json.loads(exc.read())


_LAND = b'{"mode": "action", "cmd": "land"}'
_HUGE = b'{"cmd": "' + b"x" * 10_000_000 + b'"}'
#: method, path, body; the status and code of the answer.
CASES = {
    "10 MB body": ("POST", "/api/drones/drone01/cmd", _HUGE, 413, "request_too_large"),
    "65-character id": ("GET", "/api/drones/" + "d" * 65, None, 404, "not_found"),
    "65-character id, command": ("POST", "/api/drones/" + "d" * 65 + "/cmd", _LAND, 404, "not_found"),
    "%00": ("GET", "/api/drones/drone%0001", None, 404, "not_found"),
    "%0A": ("GET", "/api/drones/drone%0A01", None, 404, "not_found"),
    "%C2%84": ("GET", "/api/drones/drone%C2%8401", None, 404, "not_found"),
}  # fmt: skip


@pytest.mark.parametrize("case", CASES)
def test_each_case_is_answered_in_json(served: tuple[WebServer, str], case: str) -> None:
    server, token = served
    method, path, body, status, code = CASES[case]
    got_status, content_type, got = _request(server.base_url + path, token, method, body)
    assert (got_status, content_type) == (status, "application/json"), got
    assert got["code"] == code and got["detail"], got


def test_the_docs_page_with_a_bad_token_is_401_in_json(served: tuple[WebServer, str]) -> None:
    server, _ = served
    status, content_type, got = _request(f"{server.base_url}/api/docs", "0" * 40)
    assert (status, content_type, got["code"]) == (401, "application/json", "authentication_failed")
