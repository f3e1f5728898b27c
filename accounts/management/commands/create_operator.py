"""``manage.py create_operator NAME``: the account the run script creates on a fresh install.

Idempotent, so the run script calls it on every start: an existing user is left as it is (its
password is never reset behind the owner's back) unless ``--reset-password`` is given. Without a
password (``--password`` or ``FLEETDECK_OPERATOR_PASSWORD``) one is generated and printed once.
``--token`` issues the user a new API token and prints its key: tokens are stored as digests, so an
existing one cannot be printed again, and the new one replaces it.
"""

from __future__ import annotations

import os
import secrets
from typing import Any

from django.contrib.auth import get_user_model
from django.core.management.base import BaseCommand, CommandError, CommandParser
from django.db import transaction

from accounts.roles import Role, grant_role
from accounts.tokens import issue_token

PASSWORD_ENV = "FLEETDECK_OPERATOR_PASSWORD"


class Command(BaseCommand):
    help = "Create a user with a Fleetdeck role (operator by default), unless it exists."

    def add_arguments(self, parser: CommandParser) -> None:
        parser.add_argument("username")
        parser.add_argument("--role", choices=[r.value for r in Role], default=Role.OPERATOR.value)
        parser.add_argument("--password", help=f"the password (default: ${PASSWORD_ENV}, else generated)")
        parser.add_argument("--email", default="")
        parser.add_argument(
            "--reset-password", action="store_true", help="set the password of an existing user"
        )
        parser.add_argument(
            "--token",
            action="store_true",
            help="also issue the user a new API token (replacing an earlier one) and print it",
        )

    def handle(self, *args: Any, **options: Any) -> None:
        username: str = options["username"].strip()
        if not username:
            raise CommandError("the username must not be empty")
        role = Role(options["role"])
        password = options["password"] or os.environ.get(PASSWORD_ENV, "").strip() or None
        User = get_user_model()
        with transaction.atomic():
            user = User.objects.filter(username=username).first()
            if user is None:
                generated = password is None
                password = password or secrets.token_urlsafe(12)
                user = User.objects.create_user(username, email=options["email"], password=password)
                grant_role(user, role)
                shown = f" with password {password}" if generated else ""
                self.stdout.write(f"Created {role} {username!r}{shown}")
            elif options["reset_password"]:
                if password is None:
                    raise CommandError(f"--reset-password needs --password or ${PASSWORD_ENV}")
                user.set_password(password)
                user.save(update_fields=["password"])
                self.stdout.write(f"Reset the password of {username!r}")
            else:
                self.stdout.write(f"User {username!r} exists; left unchanged")
            if options["token"]:
                self.stdout.write(f"API token of {username!r}: {issue_token(user)}")
