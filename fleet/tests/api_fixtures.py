"""Fixtures of the API tests, loaded by each test_api module with
``pytest_plugins = ["fleet.tests.api_fixtures"]`` (a plugin module, so that pytest rewrites its
asserts; the helpers live in :mod:`fleet.tests.api_support`)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest
import redis
from django.contrib.auth import get_user_model
from rest_framework.test import APIClient

from accounts.roles import Role, grant_role
from accounts.tokens import issue_token
from agent.protocol import now_ms
from fleet.bridge import keys
from fleet.tests.api_support import FleetSeed


@pytest.fixture
def fleet_redis(redis_url: str, settings: Any) -> Iterator[redis.Redis]:
    """The test run's Redis, emptied of Fleetdeck keys, with the API pointed at it."""
    settings.REDIS_URL = redis_url
    client = redis.Redis.from_url(redis_url)

    def clear() -> None:
        names = list(client.scan_iter(match=f"{keys.PREFIX}*", count=1000))
        if names:
            client.delete(*names)

    clear()  # the command throttle's windows too (keys.throttle)
    yield client
    clear()
    client.close()


@pytest.fixture
def bridge_running(fleet_redis: redis.Redis) -> redis.Redis:
    """The bridge's liveness key, as a running bridge keeps it."""
    fleet_redis.set(keys.ALIVE, str(now_ms()), ex=60)
    return fleet_redis


@pytest.fixture
def seed(fleet_redis: redis.Redis) -> FleetSeed:
    return FleetSeed(fleet_redis)


@pytest.fixture
def make_user(db: None) -> Callable[..., Any]:
    """Users without a password (the tests log them in directly): hashing one costs 0.3 s."""

    def make(name: str, role: Role | None) -> Any:
        user = get_user_model().objects.create_user(name)
        if role is not None:
            grant_role(user, role)
        return user

    return make


@pytest.fixture
def client_as(make_user: Callable[..., Any]) -> Callable[..., APIClient]:
    """``client_as(persona, auth="session"|"token")``: an API client logged in as the persona."""

    def make(persona: str, auth: str = "session") -> APIClient:
        client = APIClient()
        if persona == "anonymous":
            return client
        user = make_user(persona, None if persona == "nobody" else Role(persona))
        if auth == "token":
            client.credentials(HTTP_AUTHORIZATION=f"Token {issue_token(user)}")
        else:
            client.force_login(user)
        return client

    return make


@pytest.fixture
def operator(client_as: Callable[..., APIClient]) -> APIClient:
    return client_as("operator")


@pytest.fixture
def viewer(client_as: Callable[..., APIClient]) -> APIClient:
    return client_as("viewer")
