"""``/api/missions``: authorise, parse, delegate to :mod:`missions.actions` and
:mod:`missions.history`, serialise. Every error is raised and turned into a response by
``fleet/api/exceptions.py``."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from django.conf import settings
from drf_spectacular.utils import OpenApiParameter, OpenApiResponse, extend_schema, extend_schema_view
from rest_framework import status, viewsets
from rest_framework.decorators import action
from rest_framework.pagination import PageNumberPagination
from rest_framework.parsers import MultiPartParser
from rest_framework.request import Request
from rest_framework.response import Response

from fleet.api.parsers import StrictJSONParser
from fleet.api.permissions import IsOperator, IsViewer
from fleet.api.serializers import ErrorSerializer
from missions import actions, history
from missions.api import serializers as s
from missions.errors import InvalidMission, InvalidSource
from missions.launch import FILE_FIELD, Launch, check_launch

if TYPE_CHECKING:
    from rest_framework.permissions import _SupportsHasPermission

_ERRORS = {
    400: "Malformed request: `errors` names each bad field.",
    401: "Not authenticated (send `Authorization: Token <key>` or log in).",
    403: "Authenticated, but the role needed is missing (operators launch and control missions).",
    404: "No mission with this id.",
    409: "The mission is not in a state this applies to: `code` is `mission_ended` or "
    "`mission_not_running`, `status` says which it is in.",
}
_MISSION_ID = OpenApiParameter("id", str, OpenApiParameter.PATH, description="The mission id.")


def _errors(*codes: int) -> dict[int, OpenApiResponse]:
    return {code: OpenApiResponse(ErrorSerializer, _ERRORS[code]) for code in codes}


_LAUNCH_BODY = {"application/json": s.LaunchSerializer, "multipart/form-data": s.UploadSerializer}
_SOURCE_ERRORS = {
    400: OpenApiResponse(
        s.InvalidSourceSerializer,
        "A bad field (`code` invalid, with `errors`), or a source that does not compile (`code` "
        "invalid_source, with `problems`: line, column, message each). Nothing was stored or queued.",
    )
}


class MissionPagination(PageNumberPagination):
    page_size = 20
    page_size_query_param = "page_size"
    max_page_size = s.MAX_PAGE_SIZE


@extend_schema_view(
    list=extend_schema(
        summary="The mission history",
        description="Missions matching the filters, newest first, a page at a time.",
        parameters=[s.MissionListQuery],
        responses={200: s.MissionSerializer(many=True), **_errors(400, 401, 403, 404)},
    ),
    retrieve=extend_schema(
        summary="One mission",
        description="The mission's record, source, log, events, latest trace steps and its drones' tracks.",
        parameters=[_MISSION_ID],
        responses={200: s.MissionDetailSerializer, **_errors(401, 403, 404)},
    ),
    create=extend_schema(
        summary="Launch a mission",
        description="A JSON body, or a `multipart/form-data` upload of the `.py` file (field `file`) "
        "with the other fields beside it. It is checked (syntax and the sandbox's rules, with line "
        "and column) before anything is stored; it then waits for a worker (or for `start_at`).",
        request=_LAUNCH_BODY,
        responses={201: s.MissionDetailSerializer, **_SOURCE_ERRORS, **_errors(401, 403)},
    ),
    destroy=extend_schema(
        summary="Cancel a mission",
        description="A pending mission is cancelled at once. A running one is stopped (its code "
        "at its next statement, or its sandbox killed), its drones get its `on_end`: 200 once it "
        "has ended, 202 if it had not within `FLEETDECK_MISSION_CANCEL_WAIT_S`.",
        parameters=[_MISSION_ID],
        responses={
            200: OpenApiResponse(s.MissionSerializer, "Cancelled."),
            202: OpenApiResponse(s.MissionSerializer, "Asked to end; still ending."),
            **_errors(401, 403, 404, 409),
        },
    ),
)
class MissionViewSet(viewsets.ViewSet):
    permission_classes = [IsViewer]
    parser_classes = [StrictJSONParser, MultiPartParser]
    lookup_value_regex = r"[A-Za-z0-9_-]{1,32}"

    def get_permissions(self) -> Sequence[_SupportsHasPermission]:
        if self.action in ("create", "destroy", "pause", "resume"):
            return [IsOperator()]
        return super().get_permissions()

    def list(self, request: Request) -> Response:
        query = s.MissionListQuery(data=request.query_params)
        query.is_valid(raise_exception=True)
        found = history.search(
            query.validated_data["status"],
            query.validated_data.get("author"),
            query.validated_data.get("drone"),
        )
        paginator = MissionPagination()
        page = paginator.paginate_queryset(found.prefetch_related("drones"), request, view=self)
        return paginator.get_paginated_response(s.MissionSerializer(page, many=True).data)

    def retrieve(self, request: Request, pk: str) -> Response:
        return Response(_detail(actions.get_mission(pk)))

    def create(self, request: Request) -> Response:
        mission = actions.launch(_launch_request(request), request.user)
        return Response(
            _detail(mission),
            status=status.HTTP_201_CREATED,
            headers={"Location": f"/api/missions/{mission.id}"},
        )

    def destroy(self, request: Request, pk: str) -> Response:
        mission = actions.cancel(pk, request.user)
        code = status.HTTP_200_OK if mission.final else status.HTTP_202_ACCEPTED
        return Response(s.MissionSerializer(mission).data, status=code)

    @extend_schema(
        summary="Check a mission without launching it",
        description="The problems that would refuse it at launch (syntax and the sandbox's rules, "
        "with line and column), or none. Bad fields are a 400 as at launch.",
        request=_LAUNCH_BODY,
        responses={200: s.ValidationResultSerializer, **_errors(400, 401, 403)},
    )
    @action(detail=False, methods=["post"])
    def validate(self, request: Request) -> Response:
        try:
            _launch_request(request)
        except InvalidSource as exc:
            return Response({"valid": False, "problems": exc.data["problems"]})
        return Response({"valid": True, "problems": []})

    @extend_schema(
        summary="Pause a mission",
        description="Its drones hold where they are (commands in flight are cancelled and carried "
        "on at resume); its code goes on until its next command, which waits.",
        request=None,
        parameters=[_MISSION_ID],
        responses={200: s.MissionSerializer, **_errors(401, 403, 404, 409)},
    )
    @action(detail=True, methods=["post"])
    def pause(self, request: Request, pk: str) -> Response:
        return Response(s.MissionSerializer(actions.pause(pk, request.user)).data)

    @extend_schema(
        summary="Resume a paused mission",
        request=None,
        parameters=[_MISSION_ID],
        responses={200: s.MissionSerializer, **_errors(401, 403, 404, 409)},
    )
    @action(detail=True, methods=["post"])
    def resume(self, request: Request, pk: str) -> Response:
        return Response(s.MissionSerializer(actions.resume(pk, request.user)).data)


def _launch_request(request: Request) -> Launch:
    """The launch the request asks for, from a JSON body or an upload."""
    data: Any = request.data
    upload = None
    if hasattr(data, "getlist"):  # multipart: the file and plain fields
        if FILE_FIELD not in request.FILES:
            raise InvalidMission({FILE_FIELD: ["upload the mission's .py file in this field"]})
        file = request.FILES[FILE_FIELD]
        upload = (file.name or "", file.read(settings.FLEETDECK_MISSION_MAX_SOURCE_BYTES + 1))
        data = {key: data.get(key) for key in data if key != FILE_FIELD}
    elif not isinstance(data, dict):
        raise InvalidMission({"message": ["the body must be a JSON object or a multipart upload"]})
    return check_launch(data, upload)


def _detail(mission: Any) -> dict[str, Any]:
    trace, total = history.latest_trace(mission)
    context = {"trace": trace, "trace_total": total, "tracks": history.tracks(mission)}
    return s.MissionDetailSerializer(mission, context=context).data
