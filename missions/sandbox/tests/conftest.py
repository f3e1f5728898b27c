"""Missions that use no drone run against a real Redis where no bridge runs."""

from missions.engine.tests.support import bare_fleet

__all__ = ["bare_fleet"]
