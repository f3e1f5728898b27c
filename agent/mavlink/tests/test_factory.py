"""open_flight_controller before any autopilot answers."""

from __future__ import annotations

import socket

import pytest

from agent.mavlink.driver import NotConnected
from agent.mavlink.factory import open_flight_controller


def test_it_refuses_a_bad_url_before_opening_anything() -> None:
    with pytest.raises(ValueError, match="unsupported scheme 'ftp'"):
        open_flight_controller("ftp://host:1")


def test_it_refuses_an_unknown_option_by_name() -> None:
    with pytest.raises(ValueError, match="ack_timeout"):
        open_flight_controller("udp://:14540", ack_timeout=2)


def test_commands_raise_not_connected_until_an_autopilot_answers() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    fc = open_flight_controller(f"udp://127.0.0.1:{port}")
    fc.start()
    try:
        assert fc.wait_connected(0.3) is False
        assert fc.state().connected is False
        with pytest.raises(NotConnected):
            fc.arm()
    finally:
        fc.close()
