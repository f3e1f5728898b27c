"""The websocket Origin rule (fleet.live.origin): same scheme, host and port as the handshake, or
a trusted origin; pure logic on handshake scopes, the handshake itself is in test_websocket.py."""

from __future__ import annotations

from typing import Any

import pytest

from fleet.live.origin import BrowserOriginValidator, Origin, parse_origin

ALLOWED = ["localhost", "127.0.0.1", "[::1]", "fleet.example.org"]


def scope(host: str | None, scheme: str = "ws") -> dict[str, Any]:
    headers = [] if host is None else [(b"host", host.encode("latin1"))]
    return {"type": "websocket", "scheme": scheme, "headers": headers}


def validator(trusted: list[str] | None = None) -> BrowserOriginValidator:
    return BrowserOriginValidator(None, allowed_hosts=ALLOWED, trusted_origins=trusted or [])


@pytest.mark.parametrize(
    ("value", "parsed"),
    [
        ("http://127.0.0.1:8000", Origin("http", "127.0.0.1", 8000)),
        ("http://localhost", Origin("http", "localhost", 80)),
        ("https://Fleet.Example.org", Origin("https", "fleet.example.org", 443)),
        ("HTTP://[::1]:8000", Origin("http", "::1", 8000)),
        ("null", None),
        ("", None),
        ("file://", None),
        ("ftp://localhost", None),
        ("http://localhost:99999", None),
        ("http://localhost:80x", None),
        ("http://user@localhost", None),
        ("http://localhost/page", None),
        ("http://localhost?x=1", None),
        ("//localhost", None),
    ],
)
def test_an_origin_is_a_scheme_host_and_port_and_nothing_else(value: str, parsed: Origin | None) -> None:
    assert parse_origin(value) == parsed


@pytest.mark.parametrize(
    ("host", "origin", "allowed"),
    [
        ("127.0.0.1:8000", "http://127.0.0.1:8000", True),
        ("127.0.0.1:8000", "http://127.0.0.1:9999", False),  # another server of the same host
        ("127.0.0.1:8000", "http://127.0.0.1", False),
        ("127.0.0.1:8000", "https://127.0.0.1:8000", False),
        ("127.0.0.1:8000", "http://localhost:8000", False),  # another host name is another origin
        ("localhost", "http://localhost", True),
        ("localhost", "http://localhost:80", True),  # the default port, written or not
        ("localhost:80", "http://localhost", True),
        ("localhost", "http://localhost:8080", False),
        ("LOCALHOST:8000", "http://localhost:8000", True),
        ("[::1]:8000", "http://[::1]:8000", True),
        ("[::1]:8000", "http://[::1]:8001", False),
    ],
)
def test_a_page_connects_only_from_the_handshakes_own_origin(host: str, origin: str, allowed: bool) -> None:
    assert validator().allowed(scope(host), origin) is allowed


def test_wss_goes_with_https_and_its_default_port() -> None:
    secure = scope("fleet.example.org", "wss")
    assert validator().allowed(secure, "https://fleet.example.org")
    assert validator().allowed(secure, "https://fleet.example.org:443")
    assert not validator().allowed(secure, "http://fleet.example.org")
    assert not validator().allowed(secure, "http://fleet.example.org:443")


@pytest.mark.parametrize(
    ("host", "why"),
    [
        (None, "no Host header"),
        ("evil.example:8000", "a host not in ALLOWED_HOSTS: a DNS rebinding page"),
        ("localhost:8000/x", "not a host"),
        ("user@localhost:8000", "not a host"),
        ("localhost:port", "not a port"),
    ],
)
def test_without_an_allowed_host_of_its_own_nothing_is_the_same_origin(host: str | None, why: str) -> None:
    origin = f"http://{host}" if host else "http://localhost"
    assert not validator().allowed(scope(host), origin), why


def test_a_trusted_origin_is_accepted_whatever_the_handshake_says() -> None:
    behind_tls_proxy = scope("fleet.example.org")  # the proxy speaks plain ws to daphne
    trusted = validator(["https://fleet.example.org"])
    assert trusted.allowed(behind_tls_proxy, "https://fleet.example.org")
    assert trusted.allowed(behind_tls_proxy, "https://fleet.example.org:443")
    assert not trusted.allowed(behind_tls_proxy, "https://fleet.example.org:8443")
    assert not trusted.allowed(behind_tls_proxy, "https://other.example.org")
    assert not validator().allowed(behind_tls_proxy, "https://fleet.example.org")


def test_a_trusted_wildcard_covers_subdomains_with_the_same_scheme_and_port() -> None:
    trusted = validator(["https://*.example.org", "http://*.lab.internal:8080"])
    anywhere = scope("fleet.example.org")
    assert trusted.allowed(anywhere, "https://ops.example.org")
    assert trusted.allowed(anywhere, "https://example.org")
    assert trusted.allowed(anywhere, "http://a.b.lab.internal:8080")
    assert not trusted.allowed(anywhere, "https://badexample.org")
    assert not trusted.allowed(anywhere, "http://ops.example.org:443")
    assert not trusted.allowed(anywhere, "https://ops.example.org:8443")
    assert not trusted.allowed(anywhere, "http://a.lab.internal")


def test_a_trusted_entry_that_is_no_origin_is_refused_at_start() -> None:
    with pytest.raises(ValueError, match=r"'fleet\.example\.org' is not an origin"):
        validator(["fleet.example.org"])


def test_a_malformed_origin_header_is_refused() -> None:
    assert not validator(["https://*.example.org"]).allowed(scope("localhost"), "null")
