"""The API's JSON body parsers: the protocol's rules for JSON from outside, on every endpoint.

:class:`StrictJSONParser` (``REST_FRAMEWORK["DEFAULT_PARSER_CLASSES"]``) parses with
``agent.protocol.parse``: UTF-8, no key given twice, no lone surrogates, finite numbers, bounded
nesting, so a body some reader would take one way (``{"cmd": "land", "cmd": "arm"}``) is refused
with a 400 naming the key instead of read as its last value. :class:`CommandParser`
(``POST /api/drones/{id}/cmd``) adds the size limit of the ROS 2 topics and the command's shape,
and raises :class:`~agent.protocol.ProtocolError` so that a malformed body gets the same 400 body
(``invalid_command`` with ``errors``) as a schema error (:mod:`fleet.api.exceptions`).
"""

from __future__ import annotations

from typing import Any

from django.conf import settings
from rest_framework.exceptions import ParseError
from rest_framework.parsers import JSONParser

from agent.protocol import ProtocolError, loads, parse

#: Bodies larger than this are refused when Django sets no limit (``DATA_UPLOAD_MAX_MEMORY_SIZE``).
DEFAULT_MAX_BYTES = 2_621_440


class StrictJSONParser(JSONParser):
    def parse(self, stream: Any, media_type: str | None = None, parser_context: Any = None) -> Any:
        limit = settings.DATA_UPLOAD_MAX_MEMORY_SIZE or DEFAULT_MAX_BYTES
        try:
            return parse(stream.read(), max_bytes=limit)
        except ProtocolError as exc:
            raise ParseError(f"JSON parse error - {exc}") from None


class CommandParser(JSONParser):
    def parse(self, stream: Any, media_type: str | None = None, parser_context: Any = None) -> Any:
        return loads(stream.read())
