"""Giving the admin role group permissions from a data migration (a helper module: its name starts
with ``_``, so Django does not take it for a migration)."""

from __future__ import annotations

from django.contrib.auth.management import create_permissions


def grant_to_admins(apps, app_label, codenames):
    """Give the ``admin`` group the permissions ``codenames`` of ``app_label``, creating them first
    (Django creates permissions only after all migrations ran)."""
    config = apps.get_app_config(app_label)
    config.models_module = True
    create_permissions(config, apps=apps, verbosity=0)
    config.models_module = None
    admin = apps.get_model("auth", "Group").objects.filter(name="admin").first()
    if admin is not None:
        Permission = apps.get_model("auth", "Permission")
        admin.permissions.add(*Permission.objects.filter(content_type__app_label=app_label, codename__in=codenames))
