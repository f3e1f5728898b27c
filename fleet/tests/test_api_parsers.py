"""The API's default JSON parser refuses, on every endpoint, bodies some reader would misread."""

from __future__ import annotations

import io

import pytest
from rest_framework.exceptions import ParseError

from fleet.api.parsers import StrictJSONParser


def _parse(raw: bytes) -> object:
    return StrictJSONParser().parse(io.BytesIO(raw))


def test_it_parses_json() -> None:
    assert _parse(b'{"name": "patrol", "code": ["x"]}') == {"name": "patrol", "code": ["x"]}


@pytest.mark.parametrize(
    ("raw", "words"),
    [
        (b'{"name": "a", "name": "b"}', "name: this key is given more than once"),
        (rb'{"name": "\ud800"}', "name: holds the lone surrogate"),
        (b"[" * 2000 + b"]" * 2000, "levels deep"),
        (b'{"n": NaN}', "finite"),
    ],
)
def test_it_refuses_a_body_some_reader_would_misread_naming_the_key(raw: bytes, words: str) -> None:
    with pytest.raises(ParseError) as caught:
        _parse(raw)
    assert words in str(caught.value.detail)


def test_it_is_the_api_default(settings: object) -> None:
    from rest_framework.settings import api_settings

    assert api_settings.DEFAULT_PARSER_CLASSES[0] is StrictJSONParser
