"""The environment parsers of ``fleet.domain.env`` for the Django settings: the same strict rules,
with a bad value raising Django's :class:`ImproperlyConfigured` (which names the variable and the
value) so that ``manage.py``, daphne and gunicorn stop at start-up with that message."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import ParamSpec, TypeVar

from django.core.exceptions import ImproperlyConfigured

from fleet.domain import env as _env

P = ParamSpec("P")
R = TypeVar("R")


def _for_django(parse: Callable[P, R]) -> Callable[P, R]:
    @functools.wraps(parse)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return parse(*args, **kwargs)
        except _env.SettingsError as exc:
            raise ImproperlyConfigured(str(exc)) from None

    return wrapper


def env_parsed(parse: Callable[..., R], *args: object) -> R:
    """Another strict parser (one raising ``SettingsError``) under the same rule."""
    return _for_django(parse)(*args)


env_str = _for_django(_env.env_str)
env_bool = _for_django(_env.env_bool)
env_int = _for_django(_env.env_int)
env_float = _for_django(_env.env_float)
env_list = _for_django(_env.env_list)
