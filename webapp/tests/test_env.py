from __future__ import annotations

import pytest
from django.core.exceptions import ImproperlyConfigured

from webapp.env import env_bool, env_float, env_int, env_list, env_str


@pytest.mark.parametrize("raw", ["1", "true", "YES", " on "])
def test_env_bool_accepts_the_usual_spellings_of_true(raw: str) -> None:
    assert env_bool("DEBUG", False, {"DEBUG": raw}) is True


@pytest.mark.parametrize("raw", ["0", "False", "no", "off"])
def test_env_bool_accepts_the_usual_spellings_of_false(raw: str) -> None:
    assert env_bool("DEBUG", True, {"DEBUG": raw}) is False


def test_env_bool_refuses_a_typo_naming_the_variable_and_the_value() -> None:
    with pytest.raises(ImproperlyConfigured, match=r"DEBUG='ture'.*boolean"):
        env_bool("DEBUG", False, {"DEBUG": "ture"})


def test_unset_or_empty_variables_fall_back_to_the_default() -> None:
    assert env_bool("DEBUG", True, {}) is True
    assert env_int("WORKERS", 4, {"WORKERS": ""}) == 4
    assert env_float("RATIO", 0.5, {"RATIO": "  "}) == 0.5
    assert env_str("NAME", "fleetdeck", {}) == "fleetdeck"
    assert env_list("HOSTS", ["a"], {}) == ["a"]


def test_env_int_refuses_a_non_integer() -> None:
    with pytest.raises(ImproperlyConfigured, match=r"WORKERS='four' is not an integer"):
        env_int("WORKERS", 1, {"WORKERS": "four"})


def test_env_int_enforces_its_bounds() -> None:
    assert env_int("WORKERS", 1, {"WORKERS": "8"}, minimum=1, maximum=8) == 8
    with pytest.raises(ImproperlyConfigured, match=r"WORKERS='0' is not at least 1"):
        env_int("WORKERS", 1, {"WORKERS": "0"}, minimum=1)


def test_env_float_refuses_nan_and_garbage() -> None:
    with pytest.raises(ImproperlyConfigured, match="finite"):
        env_float("RATIO", 1.0, {"RATIO": "nan"})
    with pytest.raises(ImproperlyConfigured, match=r"RATIO='1,5' is not a number"):
        env_float("RATIO", 1.0, {"RATIO": "1,5"})


def test_env_list_splits_on_commas_and_drops_blanks() -> None:
    assert env_list("HOSTS", [], {"HOSTS": "a.example, b.example,,"}) == ["a.example", "b.example"]


def test_the_django_parsers_are_the_domain_parsers_raising_djangos_error() -> None:
    from fleet.domain.env import SettingsError
    from fleet.domain.env import env_int as domain_env_int

    with pytest.raises(SettingsError) as domain:
        domain_env_int("WORKERS", 1, {"WORKERS": "four"})
    with pytest.raises(ImproperlyConfigured) as django:
        env_int("WORKERS", 1, {"WORKERS": "four"})
    assert str(django.value) == str(domain.value) == "environment variable WORKERS='four' is not an integer"
