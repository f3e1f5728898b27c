from __future__ import annotations

import pytest
from django.contrib.auth.models import User
from django.test import Client

from accounts.roles import Role, grant_role


@pytest.mark.django_db
def test_an_operator_logs_in_on_the_login_page_and_then_reads_the_drones(client: Client) -> None:
    user = User.objects.create_user("olga", password="a long enough passphrase")
    grant_role(user, Role.OPERATOR)
    assert client.get("/api/drones").status_code == 401
    page = client.get("/api-auth/login/")
    assert page.status_code == 200 and b"csrfmiddlewaretoken" in page.content
    response = client.post("/api-auth/login/", {"username": "olga", "password": "a long enough passphrase"})
    assert response.status_code == 302
    # Logged in: no longer refused (503 says no bridge runs in this test, which is the API's answer).
    assert client.get("/api/drones").status_code in (200, 503)


@pytest.mark.django_db
def test_a_wrong_password_does_not_log_in(client: Client) -> None:
    User.objects.create_user("olga", password="a long enough passphrase")
    response = client.post("/api-auth/login/", {"username": "olga", "password": "wrong"})
    assert response.status_code == 200  # the form again, with its error
    assert "_auth_user_id" not in client.session
