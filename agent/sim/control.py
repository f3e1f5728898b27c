"""JSON-lines control socket: faults at run time and the true state for tests.

One JSON object per line in, one JSON object per line out:

- ``{"vehicle": 0, "fault": "gps_loss", "duration_s": 5}`` -> ``{"ok": true}``
  (any fault of :data:`agent.sim.config.FAULT_TYPES`, with ``"clear": true`` to end one early)
- ``{"vehicle": 0, "query": "state"}`` -> ``{"ok": true, "lat": ..., "lon": ..., ...}``
- ``{"query": "vehicles"}`` -> ``{"ok": true, "vehicles": [...]}``
- ``{"query": "time"}`` -> ``{"ok": true, "sim_time_s": ..., "speedup": ...}``

Errors answer ``{"ok": false, "error": "..."}`` naming what was wrong; the connection stays open.
"""

from __future__ import annotations

import json
import selectors
import socket
from collections.abc import Callable
from typing import Any

from agent.sim.transport import listen_tcp

Request = dict[str, Any]
Responder = Callable[[Request], dict[str, Any]]
MAX_LINE = 65536


class ControlServer:
    def __init__(self, sel: selectors.BaseSelector, bind: str, port: int, respond: Responder):
        self.sel = sel
        self.respond = respond
        self.sock = listen_tcp(bind, port, "control port")
        self.port = self.sock.getsockname()[1]
        self.clients: dict[socket.socket, bytearray] = {}
        sel.register(self.sock, selectors.EVENT_READ, self._accept)

    def _accept(self, _mask: int) -> None:
        try:
            sock, _ = self.sock.accept()
        except OSError:
            return
        sock.setblocking(True)
        sock.settimeout(1.0)
        self.clients[sock] = bytearray()
        self.sel.register(sock, selectors.EVENT_READ, lambda m, s=sock: self._readable(s))

    def _readable(self, sock: socket.socket) -> None:
        try:
            data = sock.recv(65536)
        except OSError:
            data = b""
        if not data:
            self._close(sock)
            return
        buf = self.clients[sock]
        buf += data
        while b"\n" in buf:
            line, _, rest = bytes(buf).partition(b"\n")
            buf[:] = rest
            if line.strip():
                self._reply(sock, self.handle_line(line))
        if len(buf) > MAX_LINE:
            self._reply(sock, {"ok": False, "error": "line too long"})
            self._close(sock)

    def handle_line(self, line: bytes) -> dict[str, Any]:
        try:
            req = json.loads(line)
        except (ValueError, UnicodeDecodeError) as exc:
            return {"ok": False, "error": f"invalid JSON: {exc}"}
        if not isinstance(req, dict):
            return {"ok": False, "error": "request must be a JSON object"}
        return self.respond(req)

    def _reply(self, sock: socket.socket, resp: dict[str, Any]) -> None:
        try:
            sock.sendall(json.dumps(resp).encode() + b"\n")
        except OSError:
            self._close(sock)

    def _close(self, sock: socket.socket) -> None:
        if sock in self.clients:
            del self.clients[sock]
            self.sel.unregister(sock)
            sock.close()

    def close(self) -> None:
        for s in list(self.clients):
            self._close(s)
        self.sel.unregister(self.sock)
        self.sock.close()


def request(port: int, req: Request, host: str = "127.0.0.1", timeout: float = 5.0) -> dict[str, Any]:
    """Client helper for tests and scripts: one request, one answer."""
    with socket.create_connection((host, port), timeout=timeout) as s:
        s.sendall(json.dumps(req).encode() + b"\n")
        buf = b""
        while not buf.endswith(b"\n"):
            chunk = s.recv(65536)
            if not chunk:
                break
            buf += chunk
    return json.loads(buf)
