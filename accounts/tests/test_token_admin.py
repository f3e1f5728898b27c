"""An admin issues and revokes API tokens in the Django admin; the key is shown once."""

from __future__ import annotations

import re
from typing import Any

import pytest
from django.contrib.auth import get_user_model
from django.test import Client

from accounts.models import ApiToken
from accounts.roles import Role, grant_role
from accounts.tokens import issue_token, user_of_token

pytestmark = pytest.mark.django_db

_SHOWN_KEY = re.compile(r"The API token of (\w+) is ([0-9a-f]{40})")


@pytest.fixture
def admin_client() -> Client:
    boss = get_user_model().objects.create_user("boss")
    grant_role(boss, Role.ADMIN)  # the admin role's group permissions, not a superuser's
    client = Client()
    client.force_login(boss)
    return client


def _operator() -> Any:
    user = get_user_model().objects.create_user("olga")
    grant_role(user, Role.OPERATOR)
    return user


def test_an_admin_issues_a_token_and_sees_its_key_once(admin_client: Client) -> None:
    user = _operator()
    response = admin_client.post("/admin/accounts/apitoken/add/", {"user": user.pk}, follow=True)
    assert response.status_code == 200
    shown = _SHOWN_KEY.search(response.content.decode())
    assert shown is not None and shown[1] == "olga"
    assert getattr(user_of_token(shown[2]), "pk", None) == user.pk
    listing = admin_client.get("/admin/accounts/apitoken/").content.decode()
    assert "olga" in listing and shown[2] not in listing


def test_a_token_cannot_be_edited_only_revoked(admin_client: Client) -> None:
    user = _operator()
    key = issue_token(user)
    token = ApiToken.objects.get(user=user)
    page = admin_client.get(f"/admin/accounts/apitoken/{token.pk}/change/")
    assert page.status_code == 200 and b'name="user"' not in page.content  # read-only
    response = admin_client.post(f"/admin/accounts/apitoken/{token.pk}/delete/", {"post": "yes"})
    assert response.status_code == 302
    assert user_of_token(key) is None


def test_a_user_with_a_token_gets_no_second_one_from_the_admin(admin_client: Client) -> None:
    user = _operator()
    key = issue_token(user)
    response = admin_client.post("/admin/accounts/apitoken/add/", {"user": user.pk})
    assert response.status_code == 200  # the form again, with its error
    assert b"already exists" in response.content
    assert getattr(user_of_token(key), "pk", None) == user.pk
