"""The three roles of Fleetdeck and how a user gets one.

A role is membership of a Django group of the same name, so an admin manages roles in the Django
admin like any other group. Roles are ranked: an operator may do everything a viewer may, an admin
everything an operator may. Superusers are admins. A user in no role group may log in but reads
nothing: access is granted, never assumed.

- viewer: reads drones, telemetry and the event log;
- operator: also sends commands to drones;
- admin: also manages users and their API tokens (Django admin, ``is_staff``; the group holds
  every permission on users, groups and tokens, given by ``accounts/migrations/0001_roles.py``).
"""

from __future__ import annotations

from enum import StrEnum
from typing import Any

from accounts.columns import column_of, table_of


class Role(StrEnum):
    VIEWER = "viewer"
    OPERATOR = "operator"
    ADMIN = "admin"

    @property
    def rank(self) -> int:
        return _RANK[self]


_RANK = {Role.VIEWER: 1, Role.OPERATOR: 2, Role.ADMIN: 3}
_BY_RANK = {rank: role for role, rank in _RANK.items()}


def role_of(user: Any) -> Role | None:
    """The highest role of ``user``, or None for anonymous, inactive and role-less users."""
    if user is None or not user.is_authenticated or not user.is_active:
        return None
    if user.is_superuser:
        return Role.ADMIN
    # Cached on the user object: one query per request, whatever the number of permission checks.
    cached: Role | bool | None = getattr(user, "_fleetdeck_role", False)
    if not isinstance(cached, bool):
        return cached
    names = set(user.groups.values_list("name", flat=True))
    roles = [r for r in Role if r.value in names]
    remember_role(user, max(r.rank for r in roles) if roles else None)
    return user._fleetdeck_role


def role_rank_sql(user_id_column: str) -> tuple[str, list[str]]:
    """The rule of :func:`role_of` in SQL, for a query that reads the user anyway: a subquery
    giving the rank of the highest role of the user whose id is in ``user_id_column`` (NULL when
    the user has none), and its parameters. Pass the rank to :func:`remember_role`."""
    from django.contrib.auth import get_user_model
    from django.contrib.auth.models import Group
    from django.db import connection

    quote = connection.ops.quote_name
    groups = get_user_model()._meta.get_field("groups")
    through = table_of(groups.remote_field.through)
    cases = " ".join(f"WHEN %s THEN {rank}" for rank in sorted(_BY_RANK))
    sql = (
        f"(SELECT MAX(CASE g.{quote('name')} {cases} END)"
        f" FROM {quote(through)} ug JOIN {quote(Group._meta.db_table)} g"
        f" ON g.{quote(column_of(Group._meta.pk))} = ug.{quote(groups.m2m_reverse_name())}"
        f" WHERE ug.{quote(groups.m2m_column_name())} = {user_id_column})"
    )
    return sql, [_BY_RANK[rank].value for rank in sorted(_BY_RANK)]


def remember_role(user: Any, rank: int | None) -> None:
    """Give ``user`` the role :func:`role_rank_sql` found, so that :func:`role_of` asks nothing."""
    user._fleetdeck_role = None if rank is None else _BY_RANK[rank]


def has_role(user: Any, needed: Role) -> bool:
    """Whether ``user`` holds ``needed`` or a higher role."""
    role = role_of(user)
    return role is not None and role.rank >= needed.rank


def grant_role(user: Any, role: Role) -> None:
    """Make ``role`` the user's only role; an admin also gets ``is_staff`` (the Django admin)."""
    from django.contrib.auth.models import Group

    group = Group.objects.get(name=role.value)  # created by accounts/migrations/0001_roles.py
    others = Group.objects.filter(name__in=[r.value for r in Role if r is not role])
    user.groups.remove(*others)
    user.groups.add(group)
    if role is Role.ADMIN and not user.is_staff:
        user.is_staff = True
        user.save(update_fields=["is_staff"])
    user.__dict__.pop("_fleetdeck_role", None)
