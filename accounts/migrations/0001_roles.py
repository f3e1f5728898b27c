"""Create the role groups (accounts.roles.Role) and give the admin group the account permissions."""

from __future__ import annotations

from django.contrib.auth.management import create_permissions
from django.db import migrations

ROLES = ("viewer", "operator", "admin")
# The permissions on API tokens are given by 0002_apitoken, with the model.
ADMIN_MODEL_PERMISSIONS = (
    ("auth", "user"),
    ("auth", "group"),
)


def create_roles(apps, schema_editor):
    # Permissions are normally created after all migrations ran (post_migrate); create them now so
    # that the admin group can be given them in this migration.
    for app_config in apps.get_app_configs():
        app_config.models_module = True
        create_permissions(app_config, apps=apps, verbosity=0)
        app_config.models_module = None
    Group = apps.get_model("auth", "Group")
    Permission = apps.get_model("auth", "Permission")
    for name in ROLES:
        Group.objects.get_or_create(name=name)
    admin = Group.objects.get(name="admin")
    for app_label, model in ADMIN_MODEL_PERMISSIONS:
        admin.permissions.add(
            *Permission.objects.filter(content_type__app_label=app_label, content_type__model=model)
        )


def remove_roles(apps, schema_editor):
    apps.get_model("auth", "Group").objects.filter(name__in=ROLES).delete()


class Migration(migrations.Migration):
    dependencies = [
        ("auth", "0012_alter_user_first_name_max_length"),
        ("contenttypes", "0002_remove_content_type_name"),
    ]

    operations = [migrations.RunPython(create_roles, remove_roles)]
