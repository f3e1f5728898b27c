"""The bridge's settings: the strict parsers of fleet.domain.env, one Django error naming the variable;
the Redis URL's password never in an error."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import pytest
from django.core.exceptions import ImproperlyConfigured

from fleet.bridge.config import TELEMETRY_DEPTH, BridgeConfig
from fleet.bridge.service import Bridge, BridgeStartError


def test_defaults_load_from_an_empty_environment() -> None:
    config = BridgeConfig.load({})
    assert (config.history_interval_ms, config.retention_days, config.fleet.drone_timeout_ms) == (
        1000,
        30,
        5000,
    )
    assert config.telemetry_depth == TELEMETRY_DEPTH


@pytest.mark.parametrize(
    ("variable", "value", "expected"),
    [
        ("FLEETDECK_BRIDGE_DB_FLUSH_MS", "1s", "is not an integer"),
        ("FLEETDECK_TELEMETRY_RETENTION_DAYS", "0", "is not at least 1"),
        ("FLEETDECK_DRONE_TIMEOUT_MS", "-5", "is not at least 1"),
    ],
)
def test_a_bad_value_is_improperly_configured_naming_the_variable(
    variable: str, value: str, expected: str
) -> None:
    with pytest.raises(ImproperlyConfigured, match=rf"{variable}='{value}' {expected}"):
        BridgeConfig.load({variable: value})


def test_a_redis_it_cannot_reach_is_named_without_its_password(free_port: Callable[..., int]) -> None:
    url = f"redis://:s3cret-word@127.0.0.1:{free_port('tcp')}/0"
    bridge = Bridge(dataclasses.replace(BridgeConfig.load({}), redis_url=url))
    with pytest.raises(BridgeStartError) as failure:
        bridge.start()
    assert "s3cret-word" not in str(failure.value)
    assert f"redis://:***@127.0.0.1:{url.rsplit(':', 1)[1]}" in str(failure.value)
