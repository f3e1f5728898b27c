"""The ``port`` URL parser and link opening."""

from __future__ import annotations

import re
import socket

import pytest

from agent.local_ports import PortInUse
from agent.mavlink.connection import LinkAddress, check_local_port, mavutil, open_link, parse_url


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


def _reuse_socket() -> socket.socket:
    """A UDP socket as pymavlink's ``udpin`` makes it: with SO_REUSEADDR."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    return sock


def test_a_second_listener_cannot_share_the_udp_port_of_a_link() -> None:
    port = _free_port(socket.SOCK_DGRAM)
    conn = open_link(parse_url(f"udp://127.0.0.1:{port}"))
    try:
        with _reuse_socket() as other, pytest.raises(OSError):
            other.bind(("127.0.0.1", port))  # would share the port (and the vehicle) with SO_REUSEADDR
        with pytest.raises(PortInUse, match=f"UDP 127.0.0.1:{port} is already in use by another process"):
            open_link(parse_url(f"udp://127.0.0.1:{port}"))
    finally:
        conn.close()


def test_a_link_refuses_a_udp_port_another_listener_holds() -> None:
    with _reuse_socket() as other:
        other.bind(("127.0.0.1", 0))
        port = other.getsockname()[1]
        with pytest.raises(PortInUse):
            open_link(parse_url(f"udp://127.0.0.1:{port}"))
        with pytest.raises(PortInUse):
            check_local_port(f"udp://127.0.0.1:{port}")


def test_a_udp_link_still_receives_and_sends_mavlink() -> None:
    port = _free_port(socket.SOCK_DGRAM)
    conn = open_link(parse_url(f"udp://127.0.0.1:{port}"))
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as vehicle:
            vehicle.bind(("127.0.0.1", 0))
            vehicle.settimeout(5)
            sender = mavutil.mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
            heartbeat = sender.heartbeat_encode(2, 12, 0, 0, 4).pack(sender)
            vehicle.sendto(heartbeat, ("127.0.0.1", port))
            msg = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
            assert msg is not None and msg.get_srcSystem() == 1
            conn.mav.ping_send(0, 0, 0, 0)  # answers the peer it heard from
            data, _ = vehicle.recvfrom(1024)
            assert data[0] == 0xFD  # a MAVLink 2 frame
    finally:
        conn.close()
