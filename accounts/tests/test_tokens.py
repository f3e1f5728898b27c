"""A token's user and role come from one query, and are what the ORM and ``role_of`` say; the
database keeps only the digest of a key."""

from __future__ import annotations

from typing import Any

import pytest
from django.contrib.auth import get_user_model
from django.contrib.auth.models import Group
from django.db import connection
from django.test.utils import CaptureQueriesContext
from django.utils import timezone
from rest_framework.exceptions import AuthenticationFailed

from accounts.models import ApiToken
from accounts.roles import Role, grant_role, has_role, role_of
from accounts.tokens import TokenRoleAuthentication, digest_of, issue_token, user_of_token

pytestmark = pytest.mark.django_db


def _token(name: str, role: Role | None = None, **extra: Any) -> tuple[Any, str]:
    user = get_user_model().objects.create_user(name, email=f"{name}@example.org", **extra)
    if role is not None:
        grant_role(user, role)
    return user, issue_token(user)


@pytest.mark.parametrize("role", [Role.VIEWER, Role.OPERATOR, Role.ADMIN, None])
def test_the_role_comes_with_the_user_and_agrees_with_the_groups(role: Role | None) -> None:
    user, key = _token(f"u-{role}", role)
    with CaptureQueriesContext(connection) as queries:
        found = user_of_token(key)
        assert role_of(found) is role
        has_role(found, Role.VIEWER)
    assert len(queries) == 1, [q["sql"] for q in queries]
    fresh = get_user_model().objects.get(pk=user.pk)
    assert role_of(fresh) is role  # the ORM's answer (the user object carries no cached role)


def test_the_highest_of_several_role_groups_counts_and_other_groups_do_not() -> None:
    user, key = _token("several", Role.VIEWER)
    user.groups.add(Group.objects.get(name="admin"), Group.objects.create(name="pilots"))
    assert role_of(user_of_token(key)) is Role.ADMIN


def test_a_superuser_is_an_admin_without_any_group() -> None:
    _, key = _token("root", is_superuser=True)
    assert role_of(user_of_token(key)) is Role.ADMIN


def test_the_user_is_read_as_the_orm_reads_it() -> None:
    user, key = _token("fields", Role.OPERATOR, first_name="Ana")
    user.last_login = timezone.now()
    user.save()
    found = user_of_token(key)
    fresh = get_user_model().objects.get(pk=user.pk)
    for field in get_user_model()._meta.concrete_fields:
        assert getattr(found, field.attname) == getattr(fresh, field.attname), field.name
    assert found is not None and found.last_login.tzinfo is not None


def test_an_unknown_token_has_no_user() -> None:
    _token("someone", Role.OPERATOR)
    assert user_of_token("0" * 40) is None
    with pytest.raises(AuthenticationFailed, match="Invalid token"):
        TokenRoleAuthentication().authenticate_credentials("0" * 40)


def test_an_inactive_users_token_is_found_but_refused() -> None:
    _, key = _token("gone", Role.OPERATOR, is_active=False)
    assert getattr(user_of_token(key), "is_active", None) is False  # the websocket's check decides on it too
    with pytest.raises(AuthenticationFailed, match="inactive"):
        TokenRoleAuthentication().authenticate_credentials(key)


def test_the_authenticated_pair_is_the_user_and_its_token() -> None:
    user, key = _token("pair", Role.VIEWER)
    found, token = TokenRoleAuthentication().authenticate_credentials(key)
    assert found.pk == user.pk
    assert (token.pk, token.user_id) == (digest_of(key), user.pk)


def test_the_database_keeps_the_digest_of_a_key_and_never_the_key() -> None:
    user, key = _token("stored", Role.OPERATOR)
    stored = ApiToken.objects.get(user=user)
    assert stored.digest == digest_of(key) != key
    assert len(stored.digest) == 64
    with connection.cursor() as cursor:
        cursor.execute(f"SELECT * FROM {connection.ops.quote_name(ApiToken._meta.db_table)}")
        rows = cursor.fetchall()
    assert not any(key in str(value) for row in rows for value in row)


def test_the_digest_itself_is_not_a_token() -> None:
    _, key = _token("digest", Role.OPERATOR)
    assert user_of_token(digest_of(key)) is None
    assert user_of_token(digest_of(key)[:40]) is None


def test_a_new_token_replaces_the_old_one() -> None:
    user, first = _token("renewed", Role.OPERATOR)
    second = issue_token(user)
    assert user_of_token(first) is None
    assert getattr(user_of_token(second), "pk", None) == user.pk
    assert ApiToken.objects.filter(user=user).count() == 1


@pytest.mark.parametrize("key", ["", "short", "G" * 40, "A" * 40, "0" * 41, "0" * 39 + "\n", "\x00" * 40])
def test_a_key_of_the_wrong_shape_is_refused_without_a_query(key: str) -> None:
    with CaptureQueriesContext(connection) as queries:
        assert user_of_token(key) is None
        with pytest.raises(AuthenticationFailed, match="Invalid token"):
            TokenRoleAuthentication().authenticate_credentials(key)
    assert len(queries) == 0
