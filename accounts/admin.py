"""API tokens in the Django admin: an admin issues one for a user (its key is shown once, on the
page that follows) and revokes it by deleting it; a token cannot be edited or shown again."""

from __future__ import annotations

from typing import Any

from django.contrib import admin, messages
from django.http import HttpRequest

from accounts.models import ApiToken
from accounts.tokens import digest_of, new_key


@admin.register(ApiToken)
class ApiTokenAdmin(admin.ModelAdmin):
    list_display = ("user", "created")
    search_fields = ("user__username",)
    ordering = ("user__username",)
    fields = ("user",)
    raw_id_fields = ("user",)

    def has_change_permission(self, request: HttpRequest, obj: Any = None) -> bool:
        return False  # read-only: a new key is a new token (delete, then add)

    def save_model(self, request: HttpRequest, obj: ApiToken, form: Any, change: bool) -> None:
        key = new_key()
        obj.digest = digest_of(key)
        super().save_model(request, obj, form, change)
        self.message_user(
            request,
            f"The API token of {obj.user} is {key} — copy it now: only its digest is kept, "
            "so it cannot be shown again.",
            messages.WARNING,
        )
