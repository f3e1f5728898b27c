"""Choosing the fleet's ports, against real sockets on this host (never the SITL defaults themselves:
each test uses a convention of its own whose default is a free block)."""

from __future__ import annotations

import socket
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Literal

import pytest

from agent.launch.plan import LaunchError
from agent.launch.ports import TCP, UDP, _Convention, choose_ports
from tests.isolation import free_port_base

Transport = Literal["udp", "tcp"]


def _convention(protocol: Transport, step: int, count: int) -> _Convention:
    base = free_port_base(count * 3, step, protocol)  # room for the default block and two more
    return _Convention(protocol, f"--{protocol}-base", base, step)


@contextmanager
def _held(protocol: str, port: int) -> Iterator[None]:
    """``port`` taken the way another program takes it: a TCP server, or a pymavlink-style UDP
    listener (SO_REUSEADDR, which a second such listener would share)."""
    kind = socket.SOCK_DGRAM if protocol == "udp" else socket.SOCK_STREAM
    with socket.socket(socket.AF_INET, kind) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(("127.0.0.1", port))
        if protocol == "tcp":
            sock.listen(1)
        yield


@pytest.mark.parametrize(("protocol", "step"), [("udp", 1), ("tcp", 10)])
def test_the_default_block_is_used_when_every_port_of_it_is_free(
    protocol: Literal["udp", "tcp"], step: int
) -> None:
    convention = _convention(protocol, step, 3)
    assert convention.choose(None, 3) == (convention.default, "")


@pytest.mark.parametrize(("protocol", "step"), [("udp", 1), ("tcp", 10)])
def test_a_taken_default_moves_the_fleet_to_the_next_free_block_and_says_so(
    protocol: Literal["udp", "tcp"], step: int
) -> None:
    convention = _convention(protocol, step, 3)
    taken = convention.default + 2 * step  # the third vehicle's port
    with _held(protocol, taken):
        base, note = convention.choose(None, 3)
    assert base == convention.default + 3 * step
    name = protocol.upper()
    assert note == (
        f"{name} 127.0.0.1:{taken} is already in use (a SITL, a ground station or another launcher?): "
        f"the fleet uses {name} {base} and up instead (--{protocol}-base sets it)"
    )


@pytest.mark.parametrize(("protocol", "step"), [("udp", 1), ("tcp", 10)])
def test_a_given_base_with_a_taken_port_is_refused_naming_the_option(
    protocol: Literal["udp", "tcp"], step: int
) -> None:
    convention = _convention(protocol, step, 2)
    taken = convention.default + step
    with _held(protocol, taken), pytest.raises(LaunchError) as refusal:
        convention.choose(convention.default, 2)
    assert str(refusal.value) == (
        f"--{protocol}-base {convention.default}: {protocol.upper()} 127.0.0.1:{taken} is already in use; "
        f"choose another --{protocol}-base, or leave it out to pick free ports"
    )


def test_given_bases_that_are_free_are_used_as_they_are() -> None:
    udp, tcp = free_port_base(2, 1, "udp"), free_port_base(2, 10, "tcp")
    choice = choose_ports(2, udp, tcp)
    assert (choice.udp_base, choice.tcp_base, choice.notes) == (udp, tcp, ())


def test_the_conventions_are_the_sitl_ones() -> None:
    assert (UDP.protocol, UDP.default, UDP.step, UDP.option) == ("udp", 14540, 1, "--udp-base")
    assert (TCP.protocol, TCP.default, TCP.step, TCP.option) == ("tcp", 5760, 10, "--tcp-base")
