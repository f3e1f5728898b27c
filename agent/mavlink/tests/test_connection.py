"""The ``port`` URL parser and link opening."""

from __future__ import annotations

import re
import socket

import pytest

from agent.mavlink.connection import LinkAddress, open_link, parse_url


@pytest.mark.parametrize(
    ("url", "expected"),
    [
        ("udp://", LinkAddress("udp", host="0.0.0.0", port=14540)),
        ("udp://:14540", LinkAddress("udp", host="0.0.0.0", port=14540)),
        ("udp://127.0.0.1:14541", LinkAddress("udp", host="127.0.0.1", port=14541)),
        ("udp://localhost", LinkAddress("udp", host="localhost", port=14540)),
        ("UDP://:14550", LinkAddress("udp", host="0.0.0.0", port=14550)),
        ("tcp://127.0.0.1:5760", LinkAddress("tcp", host="127.0.0.1", port=5760)),
        ("tcp://sitl.local:5770", LinkAddress("tcp", host="sitl.local", port=5770)),
        ("serial:///dev/ttyACM0", LinkAddress("serial", device="/dev/ttyACM0", baud=57600)),
        ("serial:///dev/ttyUSB0:921600", LinkAddress("serial", device="/dev/ttyUSB0", baud=921600)),
        ("  udp://:14560  ", LinkAddress("udp", host="0.0.0.0", port=14560)),
    ],
)
def test_it_parses_mavsdk_style_urls(url: str, expected: LinkAddress) -> None:
    assert parse_url(url) == expected


@pytest.mark.parametrize(
    ("url", "complaint"),
    [
        ("", "empty"),
        ("14540", "no scheme"),
        ("http://host:80", "unsupported scheme 'http'"),
        ("tcp://127.0.0.1", "needs a port"),
        ("tcp://:5760", "needs a host"),
        ("udp://:99999", "outside 1..65535"),
        ("udp://:0", "outside 1..65535"),
        ("udp://:abc", "'abc'"),
        ("udp://a:1:2", "too many ':'"),
        ("udp://host/path", "unexpected path"),
        ("udp://bad_host!:14540", "'bad_host!'"),
        ("serial://ttyACM0", "absolute device path"),
        ("serial:///dev/ttyACM0:fast", "baud rate 'fast'"),
        ("serial:///dev/ttyACM0:0", "baud rate '0'"),
    ],
)
def test_it_rejects_a_bad_url_naming_what_is_wrong(url: str, complaint: str) -> None:
    with pytest.raises(ValueError, match=re.escape(complaint)):
        parse_url(url)


def test_it_describes_an_address_as_a_url() -> None:
    assert str(parse_url("udp://:14541")) == "udp://0.0.0.0:14541"
    assert str(parse_url("serial:///dev/ttyS1")) == "serial:///dev/ttyS1:57600"


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_it_listens_on_the_udp_port_of_the_url() -> None:
    port = _free_port(socket.SOCK_DGRAM)
    conn = open_link(parse_url(f"udp://127.0.0.1:{port}"))
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe, pytest.raises(OSError):
            probe.bind(("127.0.0.1", port))
        assert conn.mav.srcSystem == 245
        assert conn.mav.srcComponent == 191
    finally:
        conn.close()


def test_it_raises_oserror_when_no_tcp_server_listens() -> None:
    port = _free_port(socket.SOCK_STREAM)
    with pytest.raises(OSError):
        open_link(parse_url(f"tcp://127.0.0.1:{port}"))
