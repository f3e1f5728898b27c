"""OpenAPI components taken from the wire protocol, so the API documents exactly what it validates.

The command a client POSTs, the telemetry it reads and the statuses it may wait for are defined
once, in :mod:`agent.protocol.schemas` (JSON Schema 2020-12, the dialect of OpenAPI 3.1). The
postprocessing hook :func:`add_protocol_components` publishes them as components; serializers and
views refer to them through the ``*_REF`` constants.
"""

from __future__ import annotations

import copy
from typing import Any

from agent.protocol import schemas

TELEMETRY_REF = {"$ref": "#/components/schemas/Telemetry"}
COMMAND_REF = {"$ref": "#/components/schemas/Command"}
COMMAND_STATUS_REF = {"$ref": "#/components/schemas/CommandStatus"}


def command_component() -> dict[str, Any]:
    """One of the commands of the protocol, as a client writes it (no droneId, no timestamp)."""
    variants = []
    for cmd in schemas.COMMAND_MODES:
        body = copy.deepcopy(schemas.command_body_schema(cmd))
        body["title"] = cmd
        variants.append(body)
    return {
        "description": "A command of the protocol without `droneId` and `timestamp` (the ground adds "
        "them, and a `cmdId` when the client gives none). Unknown parameters are refused.",
        "oneOf": variants,
    }


def telemetry_component() -> dict[str, Any]:
    schema = copy.deepcopy(schemas.TELEMETRY_SCHEMA)
    schema["description"] = (
        "The drone's latest telemetry message, as the agent sent it (`info.lastMessage` says when "
        "the ground received it)."
    )
    return schema


def command_status_component() -> dict[str, Any]:
    schema = copy.deepcopy(schemas.STATUS_SCHEMA)
    schema["description"] = "A status message about the command, as the agent sent it."
    schema["properties"]["terminal"] = {
        "type": "boolean",
        "description": "True when the command will report nothing more (finish, success, failure ...).",
    }
    return schema


def add_protocol_components(result: dict[str, Any], generator: Any, request: Any, public: bool) -> dict:
    """drf-spectacular postprocessing hook (``SPECTACULAR_SETTINGS["POSTPROCESSING_HOOKS"]``)."""
    components = result.setdefault("components", {}).setdefault("schemas", {})
    components["Telemetry"] = telemetry_component()
    components["Command"] = command_component()
    components["CommandStatus"] = command_status_component()
    # A raw request schema cannot say "required" through extend_schema: the command body is.
    for path in result.get("paths", {}).values():
        for operation in path.values():
            body = operation.get("requestBody", {}) if isinstance(operation, dict) else {}
            if body.get("content", {}).get("application/json", {}).get("schema") == COMMAND_REF:
                body["required"] = True
    return result
