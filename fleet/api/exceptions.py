"""The one place where errors become HTTP responses (``REST_FRAMEWORK["EXCEPTION_HANDLER"]``).

Every error body has the same shape, ``{"code": ..., "detail": ...}`` plus the error's data:

- :class:`~agent.protocol.ProtocolError` (a malformed or unknown command) → 400 with ``errors``,
  the field-level messages of the shared schemas (``{"lat": ["91 is greater than the maximum of 90"]}``);
- a DRF ``ValidationError`` (bad query parameter) → 400 with ``errors`` in the same form;
- a :class:`~missions.errors.MissionError` → its ``http_status`` with its ``to_dict()`` (a bad
  launch request's ``errors``, a source's ``problems`` with line and column);
- :class:`~fleet.domain.errors.DroneNotFound` → 404, every other
  :class:`~fleet.domain.errors.DroneConflict` → 409, with the domain error's ``to_dict()`` (its
  ``code`` says why: ``drone_manual_mode``, ``drone_assigned_to_mission`` ...);
- the fleet client's ``BridgeNotRunning`` (no heartbeat) and ``BridgeTimeout`` (no answer), and an
  unreachable Redis → 503;
- a body over ``DATA_UPLOAD_MAX_MEMORY_SIZE`` (Django's ``RequestDataTooBig``) → 413, any other
  request Django refuses as suspicious → 400;
- every other DRF error (401, 403, 405, 415, 429 ...) keeps its status and headers
  (``WWW-Authenticate``, ``Retry-After``) and gets the common shape.

The body is JSON whatever the endpoint renders on success (the OpenAPI schema's YAML, the docs
page's HTML), except for the two renderers that show the same body faithfully: the browsable API (a
browser asking for HTML sees the JSON in its page) and the event log's plain text (``code: detail``).

What Django answers itself on an ``/api/`` path, before or around these views (no route matches,
an unexpected exception), :func:`django_error_body` words and :mod:`fleet.api.middleware` sends.
"""

from __future__ import annotations

from http import HTTPStatus
from typing import Any

import redis.exceptions
from django.conf import settings
from django.core.exceptions import PermissionDenied as DjangoPermissionDenied
from django.core.exceptions import RequestDataTooBig, SuspiciousOperation
from django.http import Http404, HttpRequest
from rest_framework import status
from rest_framework.exceptions import (
    APIException,
    MethodNotAllowed,
    NotFound,
    ParseError,
    PermissionDenied,
    ValidationError,
)
from rest_framework.renderers import BrowsableAPIRenderer, JSONRenderer
from rest_framework.response import Response
from rest_framework.views import exception_handler

from agent.protocol import ProtocolError
from agent.protocol.schemas import DRONE_ID_CHARS
from fleet.api.renderers import PlainTextRenderer
from fleet.client import BridgeNotRunning, BridgeTimeout
from fleet.domain.errors import DroneConflict, DroneNotFound
from missions.errors import MissionError


class BridgeUnavailable(APIException):
    """The fleet bridge is not running: a command would wait in Redis with nobody to send it."""

    status_code = status.HTTP_503_SERVICE_UNAVAILABLE
    default_code = "bridge_not_running"
    default_detail = (
        "the fleet bridge is not running (no heartbeat in Redis): commands cannot reach the drones. "
        "Under `./fleetdeck run` it is restarted within seconds (its output says when): send the "
        "command again then. Otherwise start `python manage.py fleet_bridge` (or have your service "
        "manager restart it)"
    )


class BridgeNotAnswering(BridgeUnavailable):
    """The bridge was asked to change the fleet (forget a drone) and did not answer in time."""

    default_code = "bridge_not_answering"
    default_detail = "the fleet bridge did not answer in time; the change may or may not have been made"


class LiveStateUnavailable(APIException):
    """Redis, where the live drone state lives, cannot be reached."""

    status_code = status.HTTP_503_SERVICE_UNAVAILABLE
    default_code = "live_state_unavailable"
    default_detail = "the live drone state (Redis) cannot be reached"


class RequestTooLarge(APIException):
    """The request body is larger than Django reads into memory (``DATA_UPLOAD_MAX_MEMORY_SIZE``)."""

    status_code = status.HTTP_413_REQUEST_ENTITY_TOO_LARGE
    default_code = "request_too_large"

    def __init__(self) -> None:
        limit = settings.DATA_UPLOAD_MAX_MEMORY_SIZE
        super().__init__(f"the request body is larger than the {limit}-byte limit")


class BadRequest(ParseError):
    """A request Django refuses as malformed or suspicious (its ``SuspiciousOperation``)."""

    default_code = "bad_request"


def _field_errors(detail: Any, prefix: str = "") -> dict[str, list[str]]:
    """DRF's nested error detail flattened to ``{"field.sub": ["message", ...]}`` like ProtocolError."""
    if isinstance(detail, dict):
        flat: dict[str, list[str]] = {}
        for key, value in detail.items():
            name = "message" if key == "non_field_errors" and not prefix else str(key)
            flat.update(_field_errors(value, f"{prefix}.{name}" if prefix else name))
        return flat
    if isinstance(detail, list) and all(not isinstance(d, (dict, list)) for d in detail):
        return {prefix or "message": [str(d) for d in detail]}
    if isinstance(detail, list):
        flat = {}
        for i, value in enumerate(detail):
            flat.update(_field_errors(value, f"{prefix}.{i}" if prefix else str(i)))
        return flat
    return {prefix or "message": [str(detail)]}


def _summary(errors: dict[str, list[str]]) -> str:
    return "; ".join(f"{field}: {', '.join(messages)}" for field, messages in errors.items())


def handle_exception(exc: Exception, context: dict[str, Any]) -> Response | None:
    """DRF exception handler: domain and protocol errors first, then DRF's own, reshaped."""
    if isinstance(exc, ProtocolError):
        body = {"code": "invalid_command", "detail": str(exc), "errors": exc.errors}
        return Response(body, status=status.HTTP_400_BAD_REQUEST)
    if isinstance(exc, MissionError):
        return Response(exc.to_dict(), status=exc.http_status)
    if isinstance(exc, DroneNotFound):
        return Response(exc.to_dict(), status=status.HTTP_404_NOT_FOUND)
    if isinstance(exc, DroneConflict):
        return Response(exc.to_dict(), status=status.HTTP_409_CONFLICT)
    if isinstance(exc, BridgeNotRunning):
        exc = BridgeUnavailable()
    elif isinstance(exc, BridgeTimeout):
        exc = BridgeNotAnswering()
    elif isinstance(exc, (redis.exceptions.ConnectionError, redis.exceptions.TimeoutError)):
        exc = LiveStateUnavailable()
    elif isinstance(exc, Http404):
        exc = NotFound()
    elif isinstance(exc, DjangoPermissionDenied):
        exc = PermissionDenied()
    elif isinstance(exc, RequestDataTooBig):
        exc = RequestTooLarge()
    elif isinstance(exc, SuspiciousOperation):
        exc = BadRequest(f"the request was refused: {exc}")
    response = exception_handler(exc, context)
    if response is None or not isinstance(exc, APIException):
        return response  # not ours: Django's 500 handling (and its logging) applies
    _render_errors_readably(context.get("request"))
    if isinstance(exc, ValidationError):
        errors = _field_errors(exc.detail)
        response.data = {"code": "invalid", "detail": _summary(errors), "errors": errors}
    else:
        codes = exc.get_codes()
        response.data = {
            "code": codes if isinstance(codes, str) else exc.default_code,
            "detail": str(exc.detail),
        }
    return response


def _render_errors_readably(request: Any) -> None:
    """JSON for an error, unless the negotiated renderer shows the error body as it is."""
    renderer = getattr(request, "accepted_renderer", None)
    if isinstance(renderer, (BrowsableAPIRenderer, PlainTextRenderer)):
        return
    if isinstance(renderer, JSONRenderer) and renderer.media_type == "application/json":
        return
    if request is not None:  # finalize_response renders with the request's renderer
        request.accepted_renderer = JSONRenderer()
        request.accepted_media_type = JSONRenderer.media_type


#: The codes of the errors Django answers itself (the DRF ones, where they exist).
_DJANGO_ERROR_CODES = {
    400: BadRequest.default_code,
    403: PermissionDenied.default_code,
    404: NotFound.default_code,
    405: MethodNotAllowed.default_code,
    413: RequestTooLarge.default_code,
    500: "server_error",
}


def error_code(status_code: int) -> str:
    """The ``code`` of an error answered outside the API's views: DRF's name where it has one,
    else the status's phrase (``service_unavailable``)."""
    return _DJANGO_ERROR_CODES.get(status_code) or HTTPStatus(status_code).phrase.lower().replace(" ", "_")


def django_error_body(request: HttpRequest, status_code: int) -> dict[str, str]:
    """``{code, detail}`` for an error page Django made for an API path (no DRF view answered)."""
    code = error_code(status_code)
    if status_code == 404 and getattr(request, "resolver_match", None) is None:
        path = request.path_info if len(request.path_info) <= 100 else f"{request.path_info[:100]}..."
        detail = f"no API endpoint matches {request.method} {path!r} (drone ids match {DRONE_ID_CHARS})"
    elif status_code >= 500:
        detail = "internal server error: the request failed on the server, whose log has the details"
    else:
        detail = f"{HTTPStatus(status_code).phrase.lower()}: the request was refused"
    return {"code": code, "detail": detail}
