"""The body parser of ``POST /api/drones/{id}/cmd``: the protocol's own ``loads``.

Size limit, JSON syntax, a JSON object, finite numbers: the same rules as on the ROS 2 topics,
and the same 400 body (``invalid_command`` with ``errors``) as a schema error, raised as
:class:`~agent.protocol.ProtocolError` for :mod:`fleet.api.exceptions`.
"""

from __future__ import annotations

from typing import Any

from rest_framework.parsers import JSONParser

from agent.protocol import loads


class CommandParser(JSONParser):
    def parse(self, stream: Any, media_type: str | None = None, parser_context: Any = None) -> Any:
        return loads(stream.read())
