"""Login lockout on both login pages, on the configured database: per user name, per address, for
the configured time after the last failure, with a page that says so; API tokens unaffected."""

from __future__ import annotations

from datetime import timedelta
from typing import Any

import pytest
from axes.models import AccessAttempt
from django.contrib.auth import get_user_model
from django.db.models import F
from django.test import Client

from accounts.roles import Role, grant_role
from accounts.tokens import issue_token

pytestmark = pytest.mark.django_db

PASSWORD = "a long enough passphrase"
LIMIT = 4
LOCKOUT = timedelta(minutes=15)
#: Both login pages, and the user each lets in (the admin's wants staff).
LOGIN_PAGES = {"/api-auth/login/": Role.OPERATOR, "/admin/login/": Role.ADMIN}


@pytest.fixture(autouse=True)
def lockout_settings(settings: Any) -> None:
    settings.AXES_FAILURE_LIMIT = LIMIT
    settings.AXES_COOLOFF_TIME = LOCKOUT


def _user(name: str, role: Role = Role.OPERATOR) -> Any:
    user = get_user_model().objects.create_user(name, password=PASSWORD)
    grant_role(user, role)
    return user


def _login(path: str, username: str, password: str, address: str = "10.0.0.1", **headers: Any) -> Any:
    client = Client()
    response: Any = client.post(
        path, {"username": username, "password": password}, REMOTE_ADDR=address, **headers
    )
    response.logged_in = "_auth_user_id" in client.session
    return response


def _fail(path: str, username: str, times: int, address: str = "10.0.0.1", **headers: str) -> None:
    for _ in range(times):
        response = _login(path, username, "wrong password", address, **headers)
        assert response.status_code == 200 and not response.logged_in  # the form, with its error


def _lock(path: str, username: str, address: str = "10.0.0.1") -> None:
    """Fail until locked: the failure that reaches the limit already gets the lockout page."""
    _fail(path, username, LIMIT - 1, address)
    _assert_locked(_login(path, username, "wrong password", address))


def _assert_locked(response: Any) -> None:
    assert response.status_code == 429
    assert not response.logged_in
    page = response.content.decode()
    assert "Too many failed logins" in page
    assert f"After {LIMIT} failed attempts within 15 minutes" in page
    assert "locked for the next 15 minutes" in page
    assert "even with the right password" in page
    assert LOCKOUT.total_seconds() - 60 < int(response["Retry-After"]) <= LOCKOUT.total_seconds()


@pytest.mark.parametrize("path", LOGIN_PAGES)
def test_below_the_limit_the_right_password_still_logs_in(path: str) -> None:
    _user("olga", LOGIN_PAGES[path])
    _fail(path, "olga", LIMIT - 1)
    response = _login(path, "olga", PASSWORD)
    assert response.status_code == 302 and response.logged_in


@pytest.mark.parametrize("path", LOGIN_PAGES)
def test_at_the_limit_even_the_right_password_is_refused_with_a_clear_page(path: str) -> None:
    _user("olga", LOGIN_PAGES[path])
    _lock(path, "olga")
    response = _login(path, "olga", PASSWORD)
    _assert_locked(response)
    assert "as <strong>olga</strong>" in response.content.decode()


@pytest.mark.parametrize("path", LOGIN_PAGES)
def test_the_account_is_locked_from_every_address(path: str) -> None:
    _user("olga", LOGIN_PAGES[path])
    for i in range(LIMIT - 1):
        _fail(path, "olga", 1, address=f"10.0.1.{i}")  # one failure from each of several addresses
    _assert_locked(_login(path, "olga", "wrong password", address="10.0.1.99"))
    _assert_locked(_login(path, "olga", PASSWORD, address="10.0.2.1"))


@pytest.mark.parametrize("path", LOGIN_PAGES)
def test_the_address_is_locked_for_every_account_and_other_addresses_are_not(path: str) -> None:
    _user("ivan", LOGIN_PAGES[path])
    for i in range(LIMIT - 1):
        _fail(path, f"guess{i}", 1, address="10.0.0.66")  # a different name each time
    _assert_locked(_login(path, "guess-last", "wrong password", address="10.0.0.66"))
    _assert_locked(_login(path, "ivan", PASSWORD, address="10.0.0.66"))
    response = _login(path, "ivan", PASSWORD, address="10.0.0.7")
    assert response.status_code == 302 and response.logged_in


@pytest.mark.parametrize("path", LOGIN_PAGES)
def test_the_lock_ends_after_the_lockout_period_and_attempts_meanwhile_do_not_extend_it(path: str) -> None:
    _user("olga", LOGIN_PAGES[path])
    _lock(path, "olga")
    first_end = int(_login(path, "olga", PASSWORD)["Retry-After"])
    # Time passes (the attempts are made older, in the database): half the period, then the rest.
    AccessAttempt.objects.update(attempt_time=F("attempt_time") - LOCKOUT / 2)
    still = _login(path, "olga", "wrong password")
    assert still.status_code == 429
    assert int(still["Retry-After"]) <= first_end - LOCKOUT.total_seconds() / 2 + 1
    AccessAttempt.objects.update(attempt_time=F("attempt_time") - LOCKOUT / 2 - timedelta(seconds=1))
    response = _login(path, "olga", PASSWORD)
    assert response.status_code == 302 and response.logged_in


def test_behind_a_trusted_proxy_the_forwarded_address_counts(settings: Any) -> None:
    settings.REST_FRAMEWORK = {**settings.REST_FRAMEWORK, "NUM_PROXIES": 1}
    _user("ivan")
    proxy = "127.0.0.1"  # every request reaches the web process from the reverse proxy
    for i in range(LIMIT - 1):
        _fail("/api-auth/login/", f"guess{i}", 1, address=proxy, HTTP_X_FORWARDED_FOR="203.0.113.9")
    _fail("/api-auth/login/", "guess-other-client", 1, address=proxy, HTTP_X_FORWARDED_FOR="203.0.113.10")
    assert (
        _login(
            "/api-auth/login/", "guess-last", "wrong", proxy, HTTP_X_FORWARDED_FOR="203.0.113.9"
        ).status_code
        == 429
    )
    locked = _login("/api-auth/login/", "ivan", PASSWORD, address=proxy, HTTP_X_FORWARDED_FOR="203.0.113.9")
    assert locked.status_code == 429
    # A forged left-hand entry does not escape: the proxy appends the address it saw.
    forged = _login(
        "/api-auth/login/", "ivan", PASSWORD, address=proxy, HTTP_X_FORWARDED_FOR="198.51.100.1, 203.0.113.9"
    )
    assert forged.status_code == 429
    other = _login("/api-auth/login/", "ivan", PASSWORD, address=proxy, HTTP_X_FORWARDED_FOR="203.0.113.10")
    assert other.status_code == 302 and other.logged_in


def test_a_locked_out_users_api_token_keeps_working(settings: Any, redis_url: str) -> None:
    settings.REDIS_URL = redis_url
    user = _user("olga")
    key = issue_token(user)
    _lock("/api-auth/login/", "olga")
    assert _login("/api-auth/login/", "olga", PASSWORD).status_code == 429
    response = Client().get("/api/drones", HTTP_AUTHORIZATION=f"Token {key}")
    assert response.status_code in (200, 503)  # 503: no bridge runs in this test; not 401 or 429


def test_an_admin_lifts_a_lock_in_the_django_admin() -> None:
    _user("olga")
    _lock("/api-auth/login/", "olga")
    boss = _user("boss", Role.ADMIN)  # the admin role's permissions, not a superuser's
    admin = Client()
    admin.force_login(boss)
    listing = admin.get("/admin/axes/accessattempt/")
    assert listing.status_code == 200 and b"olga" in listing.content
    attempts = [str(pk) for pk in AccessAttempt.objects.values_list("pk", flat=True)]
    lifted = admin.post(
        "/admin/axes/accessattempt/",
        {"action": "delete_selected", "_selected_action": attempts, "post": "yes"},
    )
    assert lifted.status_code == 302 and not AccessAttempt.objects.exists()
    response = _login("/api-auth/login/", "olga", PASSWORD)
    assert response.status_code == 302 and response.logged_in
