"""``manage.py create_operator``: idempotent account bootstrap for the run script."""

from __future__ import annotations

from io import StringIO
from typing import Any

import pytest
from django.contrib.auth import authenticate, get_user_model
from django.core.management import CommandError, call_command
from django.test import RequestFactory

from accounts.roles import Role, role_of
from accounts.tokens import user_of_token

pytestmark = pytest.mark.django_db


def _login(username: str, password: str) -> Any:
    """The user these credentials log in, as a login page asks (with its request, which the
    login lockout needs)."""
    return authenticate(RequestFactory().post("/api-auth/login/"), username=username, password=password)


def _run(*args: str, **env: Any) -> str:
    out = StringIO()
    call_command("create_operator", *args, stdout=out)
    return out.getvalue()


def test_it_creates_an_operator_with_the_given_password() -> None:
    output = _run("ops", "--password", "a-long-test-password")
    assert "Created operator 'ops'" in output
    assert "a-long-test-password" not in output  # a given password is not echoed
    user = _login("ops", "a-long-test-password")
    assert user is not None and role_of(user) is Role.OPERATOR


def test_without_a_password_it_generates_one_and_prints_it(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("FLEETDECK_OPERATOR_PASSWORD", raising=False)
    output = _run("ops")
    password = output.strip().rsplit(" ", 1)[-1]
    assert _login("ops", password) is not None


def test_the_password_may_come_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("FLEETDECK_OPERATOR_PASSWORD", "from-the-environment")
    _run("ops")
    assert _login("ops", "from-the-environment") is not None


def test_a_second_run_leaves_the_user_unchanged() -> None:
    _run("ops", "--password", "first-password-here")
    output = _run("ops", "--password", "second-password-here")
    assert "exists; left unchanged" in output
    assert _login("ops", "first-password-here") is not None


def test_reset_password_changes_it() -> None:
    _run("ops", "--password", "first-password-here")
    _run("ops", "--password", "second-password-here", "--reset-password")
    assert _login("ops", "second-password-here") is not None


def test_it_can_create_an_admin_and_print_a_token() -> None:
    output = _run("boss", "--role", "admin", "--password", "boss-password-here", "--token")
    user = get_user_model().objects.get(username="boss")
    assert role_of(user) is Role.ADMIN and user.is_staff
    key = output.strip().rsplit(" ", 1)[-1]
    assert f"API token of 'boss': {key}" in output
    assert getattr(user_of_token(key), "pk", None) == user.pk


def test_each_token_it_prints_replaces_the_one_before() -> None:
    first = _run("ops", "--password", "a-long-test-password", "--token").strip().rsplit(" ", 1)[-1]
    second = _run("ops", "--token").strip().rsplit(" ", 1)[-1]
    assert first != second
    assert user_of_token(first) is None
    assert getattr(user_of_token(second), "username", None) == "ops"


def test_an_empty_username_is_refused() -> None:
    with pytest.raises(CommandError, match="username"):
        _run("  ")
