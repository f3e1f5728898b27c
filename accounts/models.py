"""The API token of a user, kept as a digest: the database never holds a key that could be used."""

from __future__ import annotations

from django.conf import settings
from django.db import models
from django.utils import timezone


class ApiToken(models.Model):
    """A user's API token (one per user), stored as the SHA-256 digest of its key.

    The key is shown once, when it is issued (``manage.py create_operator NAME --token`` or the
    Django admin), and kept nowhere: whoever reads the database or a backup of it learns no key.
    A key is 160 random bits, so a fast digest is as safe here as a slow password hash, and it
    keeps the lookup of every API request one indexed read (``accounts/tokens.py``).
    """

    digest = models.CharField(max_length=64, primary_key=True, editable=False)
    user = models.OneToOneField(
        settings.AUTH_USER_MODEL, on_delete=models.CASCADE, related_name="api_token", verbose_name="user"
    )
    created = models.DateTimeField(default=timezone.now, editable=False)

    class Meta:
        verbose_name = "API token"
        verbose_name_plural = "API tokens"

    def __str__(self) -> str:
        return f"API token of {self.user}"
