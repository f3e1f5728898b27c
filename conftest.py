"""Repository-wide pytest set-up, at the root so that it applies to every test directory
(agent/*/tests, webapp/tests, tests/ ...) however pytest is invoked.

Each run claims its own ROS 2 domain and keeps discovery on this host, exported into os.environ
before any test starts so that rclpy in this process and every subprocess (simulator, agents,
sensors) inherit it: two concurrent runs on one machine never hear each other. Under pytest-xdist
every worker is a run of its own here: its own domain, its own private Redis (``redis_url``),
its own Django test database (pytest-django adds the worker's name).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator

import pytest

from agent.ros_env import apply_defaults
from tests.isolation import DomainClaim, claim_ros_domain, free_port

# The data migrations' rows stay in the test database whatever order xdist runs the tests in;
# the longest modules run first (tests/module_order.py).
pytest_plugins = ["tests.migration_data", "tests.module_order"]

_claim: DomainClaim | None = None


def pytest_configure(config: pytest.Config) -> None:
    global _claim  # noqa: PLW0603 -- one claim per run, held until pytest_unconfigure
    _claim = claim_ros_domain()
    os.environ["ROS_DOMAIN_ID"] = str(_claim.domain_id)
    # Forced, not defaulted: a developer's shell may point at a LAN-wide discovery range.
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    apply_defaults(os.environ)


def pytest_unconfigure(config: pytest.Config) -> None:
    global _claim  # noqa: PLW0603
    if _claim is not None:
        _claim.release()
        _claim = None


def pytest_report_header(config: pytest.Config) -> str:
    return f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')} (claimed for this run)"


@pytest.fixture(name="free_port")
def free_port_fixture() -> Callable[..., int]:
    """``free_port(kind="both"|"tcp"|"udp")`` as a fixture, for tests that prefer injection."""
    return free_port


@pytest.fixture(scope="session")
def redis_url() -> Iterator[str]:
    """URL of a real Redis for this run: ``REDIS_URL`` when set, otherwise a private server
    (exported as ``REDIS_URL`` so that subprocesses use the same one).

    A pytest-xdist worker always starts a private server of its own: the test modules take fixed
    database numbers (the bridge's 7, the websocket's 5 ...) and flush them, so two workers on one
    server would empty each other's databases."""
    from webapp.redis_server import ensure_redis

    previous = os.environ.get("REDIS_URL")
    url = ensure_redis({} if os.environ.get("PYTEST_XDIST_WORKER") else None)
    os.environ["REDIS_URL"] = url
    yield url
    if previous is None:
        os.environ.pop("REDIS_URL", None)
