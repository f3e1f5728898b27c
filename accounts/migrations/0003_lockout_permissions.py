"""Admins see login attempts and lift a lockout (django-axes' models in the Django admin): view and
delete access attempts, view the access and failure logs."""

from __future__ import annotations

from django.db import migrations

PERMISSIONS = (
    ("accessattempt", ("view", "delete")),
    ("accesslog", ("view",)),
    ("accessfailurelog", ("view",)),
)


def grant(apps, schema_editor):
    from django.contrib.auth.management import create_permissions

    axes = apps.get_app_config("axes")
    axes.models_module = True
    create_permissions(axes, apps=apps, verbosity=0)
    axes.models_module = None
    Group = apps.get_model("auth", "Group")
    Permission = apps.get_model("auth", "Permission")
    admin = Group.objects.filter(name="admin").first()
    if admin is None:
        return
    for model, actions in PERMISSIONS:
        admin.permissions.add(
            *Permission.objects.filter(
                content_type__app_label="axes", codename__in=[f"{action}_{model}" for action in actions]
            )
        )


class Migration(migrations.Migration):
    dependencies = [
        ("accounts", "0002_apitoken"),
        ("axes", "0010_accessattemptexpiration"),
    ]

    operations = [migrations.RunPython(grant, migrations.RunPython.noop)]
