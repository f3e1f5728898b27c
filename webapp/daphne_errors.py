"""JSON for the errors daphne answers itself, before Django sees the request.

daphne refuses some requests on its own with an HTML page: a header value holding a character
RFC 9110 forbids (``\x0b``, ``\x85`` ...), and, should they happen, an exception of the
application or a response slower than ``--http-timeout``. Those answers now have the API's shape,
``{"code": ..., "detail": ...}`` in JSON (docs/api.md), on every path: a browser shows the JSON as
well as it would the page. What Twisted's HTTP parser refuses before daphne sees it (a raw
non-ASCII path or query string, a malformed header name or request line) gets a bare
``400 Bad Request`` with no body.

daphne builds one ``WebRequest`` per request from the name in its module, so :func:`install`
puts this subclass under that name; the ASGI module calls it, which daphne imports before it
serves anything.
"""

from __future__ import annotations

import json
from typing import Any

from daphne import http_protocol

from fleet.api.exceptions import error_code


class JsonErrorRequest(http_protocol.WebRequest):
    """daphne's request, whose own error answers are JSON."""

    def basic_error(self, status: int, status_text: bytes, body: Any) -> None:
        detail = f"{status_text.decode('ascii').lower()}: {body}"
        payload = json.dumps({"code": error_code(status), "detail": detail}, separators=(",", ":"))
        self.handle_reply(
            {
                "type": "http.response.start",
                "status": status,
                "headers": [(b"Content-Type", b"application/json")],
            }
        )
        self.handle_reply({"type": "http.response.body", "body": payload.encode()})


def install() -> None:
    """Make daphne answer its own errors with :class:`JsonErrorRequest`."""
    http_protocol.WebRequest = JsonErrorRequest
