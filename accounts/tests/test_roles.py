"""Roles are Django groups created by the data migration; ranks make an operator a viewer too."""

from __future__ import annotations

from typing import Any

import pytest
from django.contrib.auth import get_user_model
from django.contrib.auth.models import AnonymousUser, Group

from accounts.roles import Role, grant_role, has_role, role_of

pytestmark = pytest.mark.django_db


def _user(name: str, **extra: Any) -> Any:
    return get_user_model().objects.create_user(name, password="pw-for-tests-only", **extra)


def test_the_migration_creates_one_group_per_role() -> None:
    assert set(Group.objects.values_list("name", flat=True)) >= {"viewer", "operator", "admin"}


def test_the_admin_group_may_manage_users_and_tokens() -> None:
    codenames = set(Group.objects.get(name="admin").permissions.values_list("codename", flat=True))
    assert {
        "add_user",
        "change_user",
        "delete_user",
        "change_group",
        "add_apitoken",
        "delete_apitoken",
        "view_apitoken",
        "view_accessattempt",  # the login lockout's records: an admin lifts a lock by deleting them
        "delete_accessattempt",
    } <= codenames


def test_a_user_without_a_group_has_no_role() -> None:
    user = _user("plain")
    assert role_of(user) is None
    assert not has_role(user, Role.VIEWER)


def test_anonymous_and_inactive_users_have_no_role() -> None:
    assert role_of(AnonymousUser()) is None
    user = _user("inactive")
    grant_role(user, Role.ADMIN)
    user.is_active = False
    assert role_of(user) is None


def test_an_operator_is_also_a_viewer_but_not_an_admin() -> None:
    user = _user("op")
    grant_role(user, Role.OPERATOR)
    assert has_role(user, Role.VIEWER) and has_role(user, Role.OPERATOR)
    assert not has_role(user, Role.ADMIN)


def test_granting_a_role_replaces_the_previous_one_and_admins_get_staff() -> None:
    user = _user("promoted")
    grant_role(user, Role.VIEWER)
    grant_role(user, Role.ADMIN)
    user.refresh_from_db()
    assert list(user.groups.values_list("name", flat=True)) == ["admin"]
    assert user.is_staff
    assert role_of(user) is Role.ADMIN


def test_superusers_are_admins_without_a_group() -> None:
    user = get_user_model().objects.create_superuser("root", password="pw-for-tests-only")
    assert role_of(user) is Role.ADMIN
