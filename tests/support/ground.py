"""The whole ground station as real processes, for end-to-end tests through the REST API.

:class:`GroundStation` runs, on one migrated SQLite file and one Redis database, the fleet bridge
(``manage.py fleet_bridge``, :class:`fleet.tests.support.BridgeProcess`) and the ASGI web server
(``daphne webapp.asgi:application``): the API then reads exactly the live state and the event log
that the bridge writes, with no database sharing trick inside the test process. Users and their
API tokens are created with ``manage.py create_operator``, as an administrator would.

:class:`Api` is a small HTTP client (urllib) and :class:`LiveSocket` a real websocket client
on a thread of its own.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import secrets
import subprocess
import sys
import threading
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect as websocket_connect

from fleet.tests.support import BridgeProcess, migrate, unique_topics
from tests.isolation import free_port
from tests.ros_probe import wait_until
from tests.support.fleet import ROOT, ManagedProcess

Json = dict[str, Any]
_TOKEN_LINE = re.compile(r"API token of '(?P<name>[^']+)': (?P<key>[0-9a-f]{40})")


@dataclass
class Response:
    status: int
    headers: dict[str, str]
    text: str

    def json(self) -> Any:
        return json.loads(self.text)

    def __str__(self) -> str:
        return f"HTTP {self.status}: {self.text[:2000]}"


class Api:
    """``Authorization: Token <key>`` requests against the web server; never raises on a status."""

    def __init__(self, base_url: str, token: str | None = None):
        self.base_url = base_url
        self.token = token

    def request(
        self,
        method: str,
        path: str,
        query: list[tuple[str, Any]] | None = None,
        body: Any = None,
        timeout_s: float = 30,
    ) -> Response:
        url = self.base_url + path + (f"?{urllib.parse.urlencode(query)}" if query else "")
        headers = {"Accept": "application/json, text/plain"}
        if self.token is not None:
            headers["Authorization"] = f"Token {self.token}"
        data = None
        if body is not None:
            data = json.dumps(body).encode()
            headers["Content-Type"] = "application/json"
        req = urllib.request.Request(url, data=data, method=method, headers=headers)
        try:
            with urllib.request.urlopen(req, timeout=timeout_s) as reply:
                return Response(reply.status, dict(reply.headers), reply.read().decode())
        except urllib.error.HTTPError as exc:
            return Response(exc.code, dict(exc.headers), exc.read().decode())

    # The drones endpoints ----------------------------------------------------------------------
    def drones(self, **filters: Any) -> list[Json]:
        """``GET /api/drones`` with repeatable filters (lists); asserts a 200."""
        query = [
            (k, v) for k, values in filters.items() for v in ([values] if isinstance(values, str) else values)
        ]
        reply = self.request("GET", "/api/drones", query)
        assert reply.status == 200, reply
        return reply.json()

    def drone(self, drone_id: str) -> Json:
        reply = self.request("GET", f"/api/drones/{drone_id}")
        assert reply.status == 200, reply
        return reply.json()

    def cmd(self, drone_id: str, body: Json, wait: str | None = None, timeout_s: float = 10) -> Response:
        """``POST /api/drones/{id}/cmd``, waiting (``wait=start|end``) up to ``timeout_s``."""
        query = [("wait", wait), ("timeout", timeout_s)] if wait else None
        return self.request("POST", f"/api/drones/{drone_id}/cmd", query, body, timeout_s=timeout_s + 15)

    def status(self, drone_id: str, body: Json, wait: str = "end", timeout_s: float = 10) -> Json:
        """The awaited status of a command that must be accepted (200 with a status)."""
        reply = self.cmd(drone_id, body, wait, timeout_s)
        assert reply.status == 200, f"{body}: {reply}"
        status = reply.json()["status"]
        assert status is not None, f"no {wait} status of {body} within {timeout_s} s: {reply}"
        return status

    def log_lines(self, drone_id: str) -> list[str]:
        """``GET /api/drones/logs?droneId=...`` as lines."""
        reply = self.request("GET", "/api/drones/logs", [("droneId", drone_id)])
        assert reply.status == 200, reply
        assert reply.headers.get("Content-Type", "").startswith("text/plain"), reply.headers
        return reply.text.splitlines()


def log_texts(lines: list[str], drone_id: str) -> list[str]:
    """The text of each log line (``<date> <time> LEVEL drone01 - text``), without time and level."""
    marker = f" {drone_id} - "
    return [line.split(marker, 1)[1] for line in lines if marker in line]


def create_user(database_url: str, redis_url: str, name: str, role: str, password: str | None = None) -> str:
    """Create a user with ``role`` by ``manage.py create_operator``, as an administrator would, and
    return its API token; ``password`` is generated unless given (to log in through a page)."""
    done = subprocess.run(
        [
            sys.executable,
            "manage.py",
            "create_operator",
            name,
            "--role",
            role,
            "--token",
            f"--password={password or secrets.token_urlsafe(12)}",  # "=": a generated one may start with "-"
        ],
        cwd=ROOT,
        env={**os.environ, "DATABASE_URL": database_url, "REDIS_URL": redis_url},
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    match = _TOKEN_LINE.search(done.stdout)
    assert done.returncode == 0 and match, f"create_operator {name}: {done.stdout}{done.stderr}"
    return match["key"]


class WebServer(ManagedProcess):
    """``python -m daphne webapp.asgi:application`` on a free port, or on ``port`` (a restart)."""

    def __init__(self, env: dict[str, str], port: int | None = None):
        self.env = env
        self.port = free_port("tcp") if port is None else port
        self.base_url = f"http://127.0.0.1:{self.port}"
        argv = [sys.executable, "-m", "daphne", "-b", "127.0.0.1", "-p", str(self.port)]
        argv += ["--access-log", os.devnull]  # one line per poll would bury the errors
        super().__init__(f"daphne-{self.port}", [*argv, "webapp.asgi:application"], env)
        wait_until(self._answers, 60, "the web server to answer")

    def _answers(self) -> bool:
        if self.proc.poll() is not None:
            raise AssertionError(f"daphne exited with {self.proc.returncode}:\n{self.output()}")
        with contextlib.suppress(OSError):
            return Api(self.base_url).request("GET", "/api/drones", timeout_s=2).status == 401
        return False


def web_with_user(redis_url: str, tmp: Path, name: str, role: str, **env: str) -> tuple[WebServer, str]:
    """A web server alone on a fresh migrated SQLite file, with one user of ``role``: it and the
    user's API token."""
    database_url = f"sqlite:///{tmp / 'web.sqlite3'}"
    migrate(database_url)
    token = create_user(database_url, redis_url, name, role)
    return WebServer({"REDIS_URL": redis_url, "DATABASE_URL": database_url, **env}), token


class GroundStation:
    """Bridge and web server on one SQLite file and one Redis database; always :meth:`stop` it."""

    def __init__(self, redis_url: str, tmp: Path, bridge_env: dict[str, str], web_env: dict[str, str]):
        self.topics = unique_topics()
        self.db_path = tmp / "ground.sqlite3"
        self.database_url = f"sqlite:///{self.db_path}"
        self.redis_url = redis_url
        migrate(self.database_url)
        self.bridge: BridgeProcess | None = None
        self.web: WebServer | None = None
        try:
            self.bridge = BridgeProcess(redis_url, self.database_url, self.topics, **bridge_env)
            self.web = WebServer({"REDIS_URL": redis_url, "DATABASE_URL": self.database_url, **web_env})
        except BaseException:
            self.stop()
            raise

    def api(self, token: str | None = None) -> Api:
        assert self.web is not None
        return Api(self.web.base_url, token)

    def user(self, name: str, role: str, password: str | None = None) -> str:
        """Create a user with ``role`` by ``manage.py create_operator`` and return its API token."""
        return create_user(self.database_url, self.redis_url, name, role, password)

    def stop_web(self) -> None:
        """Stop the web server (every websocket drops); :meth:`start_web` brings it back."""
        assert self.web is not None
        self.web.stop()

    def start_web(self) -> None:
        """The web server again, on the port it had."""
        assert self.web is not None
        self.web = WebServer(self.web.env, self.web.port)

    def ws_url(self, token: str) -> str:
        assert self.web is not None
        return f"ws://127.0.0.1:{self.web.port}/ws/fleet?token={token}"

    def outputs(self) -> str:
        return "".join(
            f"----- {proc.name} -----\n{proc.output()[-6000:]}\n" for proc in (self.bridge, self.web) if proc
        )

    def stop(self) -> None:
        for proc in (self.web, self.bridge):
            if proc is not None:
                proc.stop()


class LiveSocket:
    """A real websocket client (the ``websockets`` library) collecting every JSON frame the server
    sends, on a thread of its own so the test can act meanwhile."""

    def __init__(self, url: str, timeout_s: float = 15):
        self.frames: list[Json] = []
        self.closed: int | None = None
        self._lock = threading.Lock()
        self._exit = contextlib.ExitStack()
        self._ws = self._exit.enter_context(websocket_connect(url, open_timeout=timeout_s))
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        try:
            for message in self._ws:
                with self._lock:
                    self.frames.append(json.loads(message))
        except ConnectionClosed:
            pass
        finally:
            close = self._ws.close_code
            self.closed = 1006 if close is None else close

    def snapshot(self) -> list[Json]:
        with self._lock:
            return list(self.frames)

    def events(self) -> list[Json]:
        """Every event received so far, in order (they come batched in ``events`` frames)."""
        return [event for f in self.snapshot() if f["type"] == "events" for event in f["events"]]

    def wait(self, predicate: Callable[[Json], bool], what: str, timeout_s: float = 15) -> Json:
        """The first frame matching ``predicate``."""
        return self._wait(self.snapshot, predicate, f"a websocket frame with {what}", timeout_s)

    def wait_event(self, predicate: Callable[[Json], bool], what: str, timeout_s: float = 15) -> Json:
        """The first event matching ``predicate``."""
        return self._wait(self.events, predicate, f"a websocket event: {what}", timeout_s)

    def _wait(
        self, items: Callable[[], list[Json]], predicate: Callable[[Json], bool], what: str, timeout_s: float
    ) -> Json:
        def found() -> Json | None:
            item = next((i for i in items() if predicate(i)), None)
            assert item or self.closed is None, f"the websocket closed ({self.closed}) before {what}"
            return item

        return wait_until(found, timeout_s, what)

    def close(self) -> None:
        self._exit.close()
        self._thread.join(5)
