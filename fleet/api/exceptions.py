"""The one place where errors become HTTP responses (``REST_FRAMEWORK["EXCEPTION_HANDLER"]``).

Every error body has the same shape, ``{"code": ..., "detail": ...}`` plus the error's data:

- :class:`~agent.protocol.ProtocolError` (a malformed or unknown command) → 400 with ``errors``,
  the field-level messages of the shared schemas (``{"lat": ["91 is greater than the maximum of 90"]}``);
- a DRF ``ValidationError`` (bad query parameter) → 400 with ``errors`` in the same form;
- :class:`~fleet.domain.errors.DroneNotFound` → 404, every other
  :class:`~fleet.domain.errors.DroneConflict` → 409, with the domain error's ``to_dict()`` (its
  ``code`` says why: ``drone_manual_mode``, ``drone_assigned_to_mission`` ...);
- the fleet client's ``BridgeNotRunning`` (no heartbeat) and ``BridgeTimeout`` (no answer), and an
  unreachable Redis → 503;
- every other DRF error (401, 403, 405, 415, 429 ...) keeps its status and headers
  (``WWW-Authenticate``, ``Retry-After``) and gets the common shape.
"""

from __future__ import annotations

from typing import Any

import redis.exceptions
from django.core.exceptions import PermissionDenied as DjangoPermissionDenied
from django.http import Http404
from rest_framework import status
from rest_framework.exceptions import APIException, NotFound, PermissionDenied, ValidationError
from rest_framework.response import Response
from rest_framework.views import exception_handler

from agent.protocol import ProtocolError
from fleet.client import BridgeNotRunning, BridgeTimeout
from fleet.domain.errors import DroneConflict, DroneNotFound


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
    response = exception_handler(exc, context)
    if response is None or not isinstance(exc, APIException):
        return response  # not ours: Django's 500 handling (and its logging) applies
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
