"""Keep what the data migrations wrote (role groups, content types, permissions) in the test
database for every test, whatever order the tests run in.

A transactional test (``transactional_db``, ``django_db(transaction=True)``) empties every table
when it ends; with serialized rollback, Django restores the migrations' data at the start of the
next transactional test only. Django's runner and pytest-django therefore run all transactional
tests after the others, but pytest-xdist's ``--dist loadscope`` hands a worker whole modules,
the longest first (tests/module_order.py), so a transactional module can run before, say, the
API's tests, which then find no role groups. This plugin puts the data back before such a test,
and refuses a transactional test without serialized rollback: its flush would recreate content
types under new ids, which the saved data could not be written over.
"""

from __future__ import annotations

from collections.abc import Generator

import pytest
from pytest_django.fixtures import validate_django_db
from pytest_django.plugin import blocking_manager_key

#: Set when a transactional test has ended in this process, cleared once the data is back.
_emptied = pytest.StashKey[bool]()


def _uses(item: pytest.Item) -> tuple[bool, bool, bool]:
    """Whether ``item`` uses the database, transactionally, and with serialized rollback."""
    names = getattr(item, "fixturenames", ())
    marker = item.get_closest_marker("django_db")
    transaction = reset_sequences = serialized = False
    if marker is not None:
        transaction, reset_sequences, _, serialized, _ = validate_django_db(marker)
    transactional = bool(transaction or reset_sequences or {"transactional_db", "live_server"} & set(names))
    serialized = bool(serialized) or "django_db_serialized_rollback" in names
    return marker is not None or transactional or "db" in names, transactional, serialized


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    unserialized = [item.nodeid for item in items if _uses(item)[1] and not _uses(item)[2]]
    if unserialized:
        raise pytest.UsageError(
            "transactional tests need serialized rollback (django_db(transaction=True, "
            "serialized_rollback=True) or the django_db_serialized_rollback fixture): "
            + ", ".join(unserialized)
        )


def _restore(config: pytest.Config) -> None:
    """Write the data Django saved when it created the test database back, where it is missing."""
    from django.contrib.contenttypes.models import ContentType
    from django.db import connections

    with config.stash[blocking_manager_key].unblock():
        for connection in connections.all():
            # Saved by Django's create_test_db(serialize=True); what TransactionTestCase restores.
            saved = getattr(connection, "_test_serialized_contents", None)
            if saved and not ContentType.objects.using(connection.alias).exists():
                connection.creation.deserialize_db_from_string(saved)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_setup(item: pytest.Item) -> Generator[None, None, None]:
    uses_db, transactional, _ = _uses(item)
    if uses_db and not transactional and item.config.stash.get(_emptied, False):
        _restore(item.config)  # before the test's own transaction begins
        item.config.stash[_emptied] = False
    return (yield)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_teardown(item: pytest.Item) -> Generator[None, None, None]:
    try:
        return (yield)
    finally:
        if _uses(item)[1]:
            item.config.stash[_emptied] = True
