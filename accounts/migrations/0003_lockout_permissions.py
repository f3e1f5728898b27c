"""Admins see login attempts and lift a lockout (django-axes' models in the Django admin): view and
delete access attempts, view the access and failure logs."""

from __future__ import annotations

from django.db import migrations

from accounts.migrations._grants import grant_to_admins

PERMISSIONS = (
    ("accessattempt", ("view", "delete")),
    ("accesslog", ("view",)),
    ("accessfailurelog", ("view",)),
)


def grant(apps, schema_editor):
    grant_to_admins(apps, "axes", [f"{action}_{model}" for model, actions in PERMISSIONS for action in actions])


class Migration(migrations.Migration):
    dependencies = [
        ("accounts", "0002_apitoken"),
        ("axes", "0010_accessattemptexpiration"),
    ]

    operations = [migrations.RunPython(grant, migrations.RunPython.noop)]
