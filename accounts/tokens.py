"""API tokens: issued as a random key shown once, stored as its digest, and read back on every
request with the user and that user's role in one query.

A request with a token needs both, the user to authenticate it and the role to let it through. DRF's
``TokenAuthentication`` reads the token with its user, then the role check reads the user's groups:
two ORM queries, which cost ~0.58 ms of CPU a request on SQLite, most of it Django compiling the
SQL. One raw statement, the role a subquery of it, costs ~0.09 ms (measured by
``bench/bench_api.py``, see ``docs/performance.md``). On the command endpoint that was a fifth of
the request's CPU, and every query is one more wait for a CPU on a busy machine. Hashing the key
adds microseconds, not a query; a key that is not a key's shape is refused without a query.
"""

from __future__ import annotations

import hashlib
import re
import secrets
from functools import cache
from typing import Any

from django.utils.translation import gettext_lazy as _
from rest_framework import authentication, exceptions

from accounts.columns import column_of
from accounts.roles import remember_role, role_rank_sql

#: A key is 20 random bytes in lowercase hex, the form DRF's tokens had (so old keys still fit).
KEY_PATTERN = re.compile(r"[0-9a-f]{40}")


def new_key() -> str:
    """A fresh API token key."""
    return secrets.token_hex(20)


def digest_of(key: str) -> str:
    """What the database keeps of ``key``: its SHA-256, in hex."""
    return hashlib.sha256(key.encode("ascii")).hexdigest()


def issue_token(user: Any) -> str:
    """Give ``user`` a new API token, replacing any earlier one (which stops working), and return
    its key: the only time it is known."""
    from django.db import transaction

    from accounts.models import ApiToken

    key = new_key()
    with transaction.atomic():
        ApiToken.objects.filter(user=user).delete()
        ApiToken.objects.create(digest=digest_of(key), user=user)
    return key


@cache
def _query() -> tuple[str, tuple[str, ...]]:
    """The statement (the user's columns, then its role's rank) and its fixed parameters."""
    from django.contrib.auth import get_user_model
    from django.db import connection

    from accounts.models import ApiToken

    quote = connection.ops.quote_name
    user = get_user_model()._meta
    token = ApiToken._meta
    user_pk = f"u.{quote(column_of(user.pk))}"
    rank, params = role_rank_sql(user_pk)
    columns = ", ".join(f"u.{quote(column_of(f))}" for f in user.concrete_fields)
    sql = (
        f"SELECT {columns}, {rank} AS fleetdeck_role_rank"
        f" FROM {quote(token.db_table)} t JOIN {quote(user.db_table)} u"
        f" ON {user_pk} = t.{quote(column_of(token.get_field('user')))}"
        f" WHERE t.{quote(column_of(token.pk))} = %s"
    )
    return sql, tuple(params)


def user_of_token(key: str) -> Any | None:
    """The user whose API token is ``key`` (active or not), its role already known to
    ``role_of``; None when there is no such token."""
    from django.contrib.auth import get_user_model

    if not KEY_PATTERN.fullmatch(key):
        return None
    sql, params = _query()
    # A raw query: each user also carries the selected fleetdeck_role_rank.
    found: list[Any] = list(get_user_model().objects.raw(sql, [*params, digest_of(key)]))
    if not found:
        return None
    user = found[0]
    remember_role(user, user.fleetdeck_role_rank)
    return user


class TokenRoleAuthentication(authentication.TokenAuthentication):
    """DRF's token authentication (same ``Authorization: Token <key>`` header, same errors), on
    digests, reading the user and the role in one query. ``request.auth`` is the token (its digest
    and user; its ``created`` is not read)."""

    def authenticate_credentials(self, key: str) -> tuple[Any, Any]:
        from accounts.models import ApiToken

        user = user_of_token(key)
        if user is None:
            raise exceptions.AuthenticationFailed(_("Invalid token."))
        if not user.is_active:
            raise exceptions.AuthenticationFailed(_("User inactive or deleted."))
        return user, ApiToken(digest=digest_of(key), user=user)
