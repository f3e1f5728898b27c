"""Upgrading a database that holds rest_framework.authtoken's keys in clear: the tokens keep working,
and the clear keys are gone (accounts/migrations/0002_apitoken.py), on the configured database."""

from __future__ import annotations

import datetime
import secrets
from collections.abc import Iterator

import pytest
from django.contrib.auth import get_user_model
from django.db import connection
from django.db.migrations.executor import MigrationExecutor
from django.db.migrations.recorder import MigrationRecorder

from accounts.models import ApiToken
from accounts.tokens import user_of_token

LEGACY = "authtoken_token"
#: The table as rest_framework.authtoken's migrations made it.
_LEGACY_DDL = {
    "sqlite": 'CREATE TABLE "authtoken_token" ("key" varchar(40) NOT NULL PRIMARY KEY, '
    '"created" datetime NOT NULL, "user_id" integer NOT NULL UNIQUE REFERENCES "auth_user" ("id"))',
    "postgresql": 'CREATE TABLE "authtoken_token" ("key" varchar(40) NOT NULL PRIMARY KEY, '
    '"created" timestamp with time zone NOT NULL, '
    '"user_id" integer NOT NULL UNIQUE REFERENCES "auth_user" ("id"))',
}


def _migrate(target: tuple[str, str]) -> None:
    executor = MigrationExecutor(connection)
    executor.migrate([target])


@pytest.fixture
def before_digests(django_db_serialized_rollback: None, transactional_db: None) -> Iterator[None]:
    """The accounts app as it was before 0002, with a legacy token table beside it. Migrations
    need a transactional database; serialized rollback puts back what the data migrations made
    (as the other transactional tests expect to find it), instead of a flush recreating content
    types under new ids."""
    _migrate(("accounts", "0001_roles"))
    yield
    with connection.cursor() as cursor:
        cursor.execute(f"DROP TABLE IF EXISTS {LEGACY}")
    _migrate(("accounts", "0002_apitoken"))


def test_existing_tokens_keep_working_and_their_clear_keys_are_dropped(before_digests: None) -> None:
    users = [get_user_model().objects.create_user(f"legacy{i}") for i in range(3)]
    keys = [secrets.token_hex(20) for _ in users]
    created = datetime.datetime(2025, 3, 1, 12, 30, tzinfo=datetime.UTC)
    with connection.cursor() as cursor:
        cursor.execute(_LEGACY_DDL[connection.vendor])
        for user, key in zip(users, keys, strict=True):
            cursor.execute(
                f'INSERT INTO {LEGACY} ("key", "created", "user_id") VALUES (%s, %s, %s)',
                [key, created if connection.vendor == "postgresql" else "2025-03-01 12:30:00", user.pk],
            )
    MigrationRecorder(connection).record_applied("authtoken", "0004_alter_tokenproxy_options")

    _migrate(("accounts", "0002_apitoken"))

    assert [getattr(user_of_token(key), "pk", None) for key in keys] == [u.pk for u in users]
    assert {t.created for t in ApiToken.objects.all()} == {created}
    assert LEGACY not in connection.introspection.table_names()
    assert not MigrationRecorder(connection).migration_qs.filter(app="authtoken").exists()


def test_a_database_that_never_had_legacy_tokens_migrates_too(before_digests: None) -> None:
    _migrate(("accounts", "0002_apitoken"))
    assert ApiToken.objects.count() == 0
    assert ApiToken._meta.db_table in connection.introspection.table_names()
