"""API tokens kept as digests (accounts.models.ApiToken) instead of rest_framework.authtoken's keys.

Existing tokens keep working: the digest of each key in ``authtoken_token`` is stored, then that
table (the keys in clear) is dropped and authtoken's migration records removed, so the app could be
installed again later from scratch. The admin group gets the permissions on the new model.
"""

from __future__ import annotations

import datetime
import hashlib

import django.db.models.deletion
import django.utils.timezone
from django.conf import settings
from django.db import migrations, models
from django.db.migrations.recorder import MigrationRecorder
from django.utils.dateparse import parse_datetime

from accounts.migrations._grants import grant_to_admins

LEGACY_TABLE = "authtoken_token"


def _aware(value):
    """A raw cursor gives SQLite's datetimes as text or naive values, in UTC."""
    if isinstance(value, str):
        value = parse_datetime(value)
    if value is not None and django.utils.timezone.is_naive(value):
        value = django.utils.timezone.make_aware(value, datetime.timezone.utc)
    return value or django.utils.timezone.now()


def digest_legacy_tokens(apps, schema_editor):
    connection = schema_editor.connection
    if LEGACY_TABLE not in connection.introspection.table_names():
        return
    ApiToken = apps.get_model("accounts", "ApiToken")
    quote = connection.ops.quote_name
    with connection.cursor() as cursor:
        cursor.execute(
            f"SELECT {quote('key')}, {quote('user_id')}, {quote('created')} FROM {quote(LEGACY_TABLE)}"
        )
        rows = cursor.fetchall()
    ApiToken.objects.bulk_create(
        ApiToken(digest=hashlib.sha256(key.encode("ascii")).hexdigest(), user_id=user_id, created=_aware(created))
        for key, user_id, created in rows
    )
    schema_editor.execute(f"DROP TABLE {quote(LEGACY_TABLE)}")
    MigrationRecorder(connection).migration_qs.filter(app="authtoken").delete()


def grant_admin_permissions(apps, schema_editor):
    actions = ("add", "change", "delete", "view")
    grant_to_admins(apps, "accounts", [f"{action}_apitoken" for action in actions])


class Migration(migrations.Migration):
    dependencies = [
        ("accounts", "0001_roles"),
        migrations.swappable_dependency(settings.AUTH_USER_MODEL),
    ]

    operations = [
        migrations.CreateModel(
            name="ApiToken",
            fields=[
                ("digest", models.CharField(editable=False, max_length=64, primary_key=True, serialize=False)),
                ("created", models.DateTimeField(default=django.utils.timezone.now, editable=False)),
                (
                    "user",
                    models.OneToOneField(
                        on_delete=django.db.models.deletion.CASCADE,
                        related_name="api_token",
                        to=settings.AUTH_USER_MODEL,
                        verbose_name="user",
                    ),
                ),
            ],
            options={"verbose_name": "API token", "verbose_name_plural": "API tokens"},
        ),
        # Irreversible in substance (a digest gives no key back): going back only drops the table.
        migrations.RunPython(digest_legacy_tokens, migrations.RunPython.noop),
        migrations.RunPython(grant_admin_permissions, migrations.RunPython.noop),
    ]
