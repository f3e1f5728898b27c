"""The API's errors as a client of the running web server gets them (daphne decodes the path and
reads the body itself): each case found by probing the stack answers JSON ``{code, detail}``."""

from __future__ import annotations

import json
import socket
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


def _raw(server: WebServer, request: bytes) -> tuple[int, str, bytes]:
    """Send ``request`` as bytes (what no HTTP library lets through) and read the answer
    (HTTP/1.0: the body ends with the connection, not in chunks): status, type and body."""
    with socket.create_connection(("127.0.0.1", server.port), timeout=30) as sock:
        sock.sendall(request + b"Host: 127.0.0.1\r\n\r\n")
        answer = b""
        while chunk := sock.recv(65536):
            answer += chunk
    head, _, body = answer.partition(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")
    headers = dict(line.split(": ", 1) for line in lines[1:])
    return int(lines[0].split()[1]), headers.get("Content-Type", ""), body


@pytest.mark.parametrize("value", [b"a\x0bb", b"a\x85b"], ids=["\\x0b", "\\x85"])
def test_a_header_value_daphne_refuses_itself_is_answered_in_json(
    served: tuple[WebServer, str], value: bytes
) -> None:
    server, _ = served
    status, content_type, body = _raw(server, b"GET /api/drones HTTP/1.0\r\nX-Y: " + value + b"\r\n")
    got = json.loads(body)
    assert (status, content_type, got) == (
        400,
        "application/json",
        {"code": "bad_request", "detail": "bad request: Invalid header value"},
    )


#: Requests Twisted's parser refuses before daphne sees them: a bare 400, no page to mistake for JSON.
UNPARSED = {
    "raw non-ASCII path": b"GET /api/drones/dr\xc3\xa9 HTTP/1.0\r\n",
    "raw non-ASCII query": b"GET /api/drones?state=r\xc3\xa9 HTTP/1.0\r\n",
    "bad header name": b"GET /api/drones HTTP/1.0\r\nX(Y): 1\r\n",
}


@pytest.mark.parametrize("case", UNPARSED)
def test_a_request_http_cannot_parse_gets_a_bare_400(served: tuple[WebServer, str], case: str) -> None:
    server, _ = served
    assert _raw(server, UNPARSED[case]) == (400, "", b"")
