"""The example missions fly on the engine tests' fleet: the real bridge, agents and simulated
vehicles (sped up), reset before each test."""

from __future__ import annotations

from missions.engine.tests.conftest import fleet, flying

__all__ = ["fleet", "flying"]
