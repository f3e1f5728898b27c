"""Login lockout (django-axes, configured in ``webapp/settings.py``): who a login attempt comes from,
and what a locked-out client is told.

Failed logins are counted per user name and per client address in the database; too many within
the lockout period lock that name, or that address, for the period after the last failure. Every
login page built on Django's authentication form is covered (``/api-auth/login/``,
``/admin/login/``, the pages' login), because axes sits in ``authenticate()``. API tokens are not
passwords and are never locked out.
"""

from __future__ import annotations

import math
from datetime import datetime
from typing import Any

from django.db.models import Max, Q
from django.http import HttpRequest, HttpResponse
from django.shortcuts import render
from django.utils import timezone
from rest_framework.throttling import BaseThrottle


def client_address(request: HttpRequest) -> str | None:
    """The client's address as the command throttle sees it: ``REMOTE_ADDR``, or behind
    ``FLEETDECK_TRUSTED_PROXIES`` reverse proxies the address the outermost of them received the
    request from (``X-Forwarded-For``, DRF's ``NUM_PROXIES`` rule). Without it, behind a proxy,
    every client would share the proxy's address and one attacker would lock everyone out."""
    # get_ident reads only request.META, the same on Django's request; the stubs ask for DRF's.
    return BaseThrottle().get_ident(request)  # type: ignore[arg-type]


def lock_ends(request: HttpRequest) -> datetime:
    """When the lock on this request's user name and address ends at the latest: the cool-off
    after the last counted failure of either (failures while locked are not counted)."""
    from axes.helpers import get_client_username, get_cool_off
    from axes.models import AccessAttempt

    cool_off = get_cool_off(request)
    assert cool_off is not None  # settings.AXES_COOLOFF_TIME is always set
    now = timezone.now()
    username = get_client_username(request, getattr(request, "axes_credentials", None))
    address = getattr(request, "axes_ip_address", None) or client_address(request)
    latest = AccessAttempt.objects.filter(
        Q(username=username) | Q(ip_address=address), attempt_time__gte=now - cool_off
    ).aggregate(latest=Max("attempt_time"))["latest"]
    return (latest or now) + cool_off


def lockout_response(request: HttpRequest, *_: Any) -> HttpResponse:
    """axes' answer to a locked-out login (``AXES_LOCKOUT_CALLABLE``): 429 with ``Retry-After``
    and a page saying why, until when, and how an admin lifts the lock. axes passes the original
    response and the credentials in an order that differs between its sync and async paths, so
    only the request is read."""
    from django.conf import settings

    ends = lock_ends(request)
    seconds = max(1, math.ceil((ends - timezone.now()).total_seconds()))
    context = {
        "username": request.POST.get("username", ""),
        "failures": settings.AXES_FAILURE_LIMIT,
        "period_minutes": math.ceil(settings.AXES_COOLOFF_TIME.total_seconds() / 60),
        "minutes": math.ceil(seconds / 60),
        "until": timezone.localtime(ends),
    }
    response = render(request, "accounts/login_locked.html", context, status=429)
    response["Retry-After"] = str(seconds)
    return response
