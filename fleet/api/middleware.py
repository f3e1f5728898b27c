"""JSON errors on every ``/api/`` path, also those Django answers itself.

The API's views answer their errors through :mod:`fleet.api.exceptions`. What happens before or
around them -- a path that no route matches (a drone id longer than 64 characters, or with a
control character such as ``%00``, ``%0A``, ``%C2%84``), a ``Host`` that is not allowed, an
unexpected exception -- Django answers with an HTML error page (its debug pages when ``DEBUG`` is
on). Under ``/api/`` such a page is replaced by ``{"code", "detail"}`` in JSON with the same status;
every other path keeps Django's pages. First in ``MIDDLEWARE``, so that it sees every answer.
"""

from __future__ import annotations

from django.http import HttpRequest, HttpResponseBase, JsonResponse
from django.utils.deprecation import MiddlewareMixin
from rest_framework.response import Response

from fleet.api.exceptions import django_error_body

API_PREFIX = "/api/"
#: Headers of Django's error answer that still hold for the JSON one.
_KEPT_HEADERS = ("Allow", "Retry-After", "WWW-Authenticate", "Vary")


def is_api_path(path: str) -> bool:
    return path.startswith(API_PREFIX) or path == API_PREFIX.rstrip("/")


class ApiErrorMiddleware(MiddlewareMixin):
    def process_response(self, request: HttpRequest, response: HttpResponseBase) -> HttpResponseBase:
        if response.status_code < 400 or isinstance(response, Response) or not is_api_path(request.path_info):
            return response  # a success, an answer of the API's own views, or a page
        if response.get("Content-Type", "").startswith("application/json"):
            return response
        status = response.status_code
        body = django_error_body(request, status)
        replacement = JsonResponse(body, status=status, json_dumps_params={"separators": (",", ":")})
        for name in _KEPT_HEADERS:
            if name in response:
                replacement[name] = response[name]
        return replacement
