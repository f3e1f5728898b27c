"""API tokens: the user of a token and that user's role, in one query.

A request with a token needs both, the user to authenticate it and the role to let it through. DRF's
``TokenAuthentication`` reads the token with its user, then the role check reads the user's groups:
two ORM queries, which cost ~0.58 ms of CPU a request on SQLite, most of it Django compiling the
SQL. One raw statement, the role a subquery of it, costs ~0.09 ms (measured by
``bench/bench_api.py`` and ``docs/performance.md``, third session). On the command endpoint that
was a fifth of the request's CPU, and every query is one more wait for a CPU on a busy machine.
"""

from __future__ import annotations

from functools import cache
from typing import Any

from django.utils.translation import gettext_lazy as _
from rest_framework import authentication, exceptions

from accounts.roles import remember_role, role_rank_sql


@cache
def _query() -> tuple[str, tuple[str, ...]]:
    """The statement (the user's columns, then its role's rank) and its fixed parameters."""
    from django.contrib.auth import get_user_model
    from django.db import connection
    from rest_framework.authtoken.models import Token

    quote = connection.ops.quote_name
    user = get_user_model()._meta
    token = Token._meta
    user_pk = f"u.{quote(user.pk.column)}"
    rank, params = role_rank_sql(user_pk)
    columns = ", ".join(f"u.{quote(f.column)}" for f in user.concrete_fields)
    sql = (
        f"SELECT {columns}, {rank} AS fleetdeck_role_rank"
        f" FROM {quote(token.db_table)} t JOIN {quote(user.db_table)} u"
        f" ON {user_pk} = t.{quote(token.get_field('user').column)}"
        f" WHERE t.{quote(token.pk.column)} = %s"
    )
    return sql, tuple(params)


def user_of_token(key: str) -> Any | None:
    """The user whose API token is ``key`` (active or not), its role already known to
    ``role_of``; None when there is no such token."""
    from django.contrib.auth import get_user_model

    sql, params = _query()
    found = list(get_user_model().objects.raw(sql, [*params, key]))
    if not found:
        return None
    user = found[0]
    remember_role(user, user.fleetdeck_role_rank)
    return user


class TokenRoleAuthentication(authentication.TokenAuthentication):
    """DRF's token authentication (same header, same errors), reading the user and the role in
    one query. ``request.auth`` is the token with its key and user (its ``created`` is not read)."""

    def authenticate_credentials(self, key: str) -> tuple[Any, Any]:
        from rest_framework.authtoken.models import Token

        user = user_of_token(key)
        if user is None:
            raise exceptions.AuthenticationFailed(_("Invalid token."))
        if not user.is_active:
            raise exceptions.AuthenticationFailed(_("User inactive or deleted."))
        return user, Token(key=key, user=user)
