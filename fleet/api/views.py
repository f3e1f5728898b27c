"""The drones endpoints (docs/api.md): authorise, parse, delegate, serialise.

Reads go to the fleet client (Redis, written by the bridge), commands through
:func:`fleet.api.commands.submit_command`, the log to the event-log table. Every error is raised
and turned into a response by :mod:`fleet.api.exceptions`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from django.http import StreamingHttpResponse
from drf_spectacular.types import OpenApiTypes
from drf_spectacular.utils import OpenApiParameter, OpenApiResponse, extend_schema, extend_schema_view
from rest_framework import status, viewsets
from rest_framework.decorators import action
from rest_framework.request import Request
from rest_framework.response import Response

from agent.protocol.schemas import DRONE_ID_CHARS, DRONE_ID_PATTERN
from fleet.api import serializers as s
from fleet.api.commands import command_source, submit_command
from fleet.api.deps import get_fleet_client
from fleet.api.logs import log_lines
from fleet.api.openapi import COMMAND_REF
from fleet.api.parsers import CommandParser
from fleet.api.permissions import IsAdmin, IsOperator, IsViewer
from fleet.api.renderers import PlainTextRenderer
from fleet.api.throttling import CommandRateThrottle
from fleet.domain.drone import filter_drones
from fleet.domain.errors import DroneNotFound

if TYPE_CHECKING:
    from rest_framework.permissions import _SupportsHasPermission

_ERROR_TEXT = {
    400: "Malformed request: `errors` names each bad field or parameter.",
    401: "Not authenticated (send `Authorization: Token <key>` or log in).",
    403: "Authenticated, but the role needed is missing.",
    404: "No drone with this id has been seen by the ground station.",
    409: "The drone cannot take this command now; `code` says why.",
    415: "The body is not `application/json`.",
    429: "Too many commands: see `Retry-After`.",
    503: "The fleet bridge is not running, or Redis cannot be reached.",
}
_NOT_FORGETTABLE = "The drone is still sending, or a mission holds it: `code` is `drone_not_forgettable`."
_DRONE_ID = OpenApiParameter(
    "id",
    OpenApiTypes.STR,
    OpenApiParameter.PATH,
    description="The drone id.",
    pattern=DRONE_ID_PATTERN,
)


def _errors(*codes: int, **texts: str) -> dict[int, OpenApiResponse]:
    """The documented error responses, JSON bodies (fleet.api.exceptions); ``texts`` (``e409=...``)
    replaces the usual description of a code."""
    return {
        code: OpenApiResponse(
            s.ConflictSerializer if code == 409 else s.ErrorSerializer,
            texts.get(f"e{code}", _ERROR_TEXT[code]),
        )
        for code in codes
    }


def _text_errors(*codes: int) -> dict[tuple[int, str], OpenApiResponse]:
    """Error responses of a text endpoint: ``<code>: <detail>`` as plain text."""
    return {(code, "text/plain"): OpenApiResponse(OpenApiTypes.STR, _ERROR_TEXT[code]) for code in codes}


@extend_schema_view(
    list=extend_schema(
        summary="List the drones",
        description="Every drone the ground station knows that matches the filters.",
        parameters=[s.DroneListQuery],
        responses={
            200: OpenApiResponse(s.DroneSerializer(many=True), "The matching drones, by id."),
            **_errors(400, 401, 403, 503),
        },
    ),
    retrieve=extend_schema(
        summary="One drone",
        description="The drone's data.",
        parameters=[_DRONE_ID, s.DroneDataQuery],
        responses={
            200: OpenApiResponse(s.DroneSerializer, "The drone."),
            **_errors(400, 401, 403, 404, 503),
        },
    ),
)
class DroneViewSet(viewsets.ViewSet):
    """``/api/drones``: the live fleet, its commands and its log."""

    lookup_field = "id"
    lookup_value_regex = DRONE_ID_CHARS
    permission_classes = [IsViewer]

    def get_permissions(self) -> Sequence[_SupportsHasPermission]:
        if self.action == "destroy":
            return [IsAdmin()]
        return super().get_permissions()

    def list(self, request: Request) -> Response:
        query = _query(s.DroneListQuery, request)
        views = {v.drone.drone_id: v for v in get_fleet_client().drones()}
        matching = filter_drones(
            [v.drone for v in views.values()], states=query["state"], sensors=query["sensors"]
        )
        chosen = sorted((views[d.drone_id] for d in matching), key=lambda v: v.drone.drone_id)
        return Response(s.DroneSerializer(chosen, many=True, context={"data": query["data"]}).data)

    def retrieve(self, request: Request, id: str) -> Response:
        query = _query(s.DroneDataQuery, request)
        view = get_fleet_client().drone(id)
        if view is None:
            raise DroneNotFound(f"no drone {id!r} has been seen by the ground station", drone_id=id)
        return Response(s.DroneSerializer(view, context={"data": query["data"]}).data)

    @extend_schema(
        summary="Send a command",
        description="Submit a command to the drone. 200 means the ground sent it, "
        "not that the drone executed it: follow its `cmdId` in the statuses, or pass `wait`. "
        "`return` is accepted in every state, also from a drone on a mission.",
        parameters=[_DRONE_ID, s.CommandQuery],
        request={"application/json": COMMAND_REF},
        responses={
            200: OpenApiResponse(s.CommandAcceptedSerializer, description="Submitted."),
            **_errors(400, 401, 403, 404, 409, 415, 429, 503),
        },
    )
    @action(
        detail=True,
        methods=["post"],
        permission_classes=[IsOperator],
        throttle_classes=[CommandRateThrottle],
        parser_classes=[CommandParser],
    )
    def cmd(self, request: Request, id: str) -> Response:
        query = _query(s.CommandQuery, request)
        result = submit_command(
            get_fleet_client(),
            id,
            request.data,
            command_source(request),
            wait=query.get("wait"),
            timeout_s=query["timeout"],
        )
        return Response(s.CommandAcceptedSerializer(result).data)

    @extend_schema(
        summary="Forget a drone",
        description="Remove a drone from the ground station (admins): decommissioned and test "
        "drones leave the fleet list and free their place under `FLEETDECK_MAX_DRONES`. Only a "
        "drone that has timed out and that no mission holds: one still sending would register "
        "again with its next message. Its event log stays, with a last line naming who forgot it; "
        "if it ever sends again, it is registered anew.",
        parameters=[_DRONE_ID],
        responses={
            204: OpenApiResponse(description="Forgotten."),
            **_errors(401, 403, 404, 409, 503, e409=_NOT_FORGETTABLE),
        },
    )
    def destroy(self, request: Request, id: str) -> Response:
        get_fleet_client().forget_drone(id, command_source(request))
        return Response(status=status.HTTP_204_NO_CONTENT)

    @extend_schema(
        summary="Read the event log",
        description="The drones' event log as plain text, one line per event, oldest first: "
        "`2021-01-24 17:04:15,369 INFO drone01 - Registered`.",
        parameters=[s.LogQuery],
        responses={
            (200, "text/plain"): OpenApiResponse(OpenApiTypes.STR, "The log lines."),
            **_text_errors(400, 401, 403),
        },
    )
    @action(detail=False, methods=["get"], renderer_classes=[PlainTextRenderer])
    def logs(self, request: Request) -> StreamingHttpResponse:
        query = _query(s.LogQuery, request)
        lines = log_lines(query["droneId"], query["loglevel"], query.get("limit"))
        return StreamingHttpResponse(lines, content_type="text/plain; charset=utf-8")


def _query(serializer_class: type[s.QuerySerializer], request: Request) -> dict:
    """The validated query parameters (400 naming each bad one)."""
    serializer = serializer_class(data=request.query_params)
    serializer.is_valid(raise_exception=True)
    return serializer.validated_data
