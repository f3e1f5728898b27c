"""Role checks of the API (accounts.roles): viewers read, operators also command.

Anonymous requests fail authentication first (401 with ``WWW-Authenticate: Token``); an
authenticated user without the role gets 403 naming the role needed.
"""

from __future__ import annotations

from typing import Any, ClassVar

from rest_framework.permissions import BasePermission
from rest_framework.request import Request

from accounts.roles import Role, has_role


class HasRole(BasePermission):
    """Grant access to users holding :attr:`role` or a higher one."""

    role: ClassVar[Role]

    @property
    def message(self) -> str:  # read by DRF when the check fails
        return f"this needs the {self.role} role (or higher); ask an admin to grant it"

    def has_permission(self, request: Request, view: Any) -> bool:
        return has_role(request.user, self.role)


class IsViewer(HasRole):
    role = Role.VIEWER


class IsOperator(HasRole):
    role = Role.OPERATOR


class IsAdmin(HasRole):
    role = Role.ADMIN
