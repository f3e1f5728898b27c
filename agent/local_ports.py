"""Local ports: holding a UDP port alone, and telling whether a port is free.

pymavlink's ``udpin`` sets ``SO_REUSEADDR`` before it binds. On Linux two UDP sockets that both set it
share the port, and each datagram goes to one of them: a second agent started on a port the first
already listens on binds without an error and receives the other vehicle's messages. An agent
therefore binds its UDP port without the option (:func:`bind_udp_exclusive`), so that a second
bind fails -- its own, or anyone else's later. The launcher asks the same questions before it
starts a fleet (:func:`port_free`).
"""

from __future__ import annotations

import errno
import socket
from typing import Literal

Protocol = Literal["udp", "tcp"]


class PortInUse(OSError):
    """A local port is already bound by another socket; the message names protocol, host and port."""

    def __init__(self, protocol: Protocol, host: str, port: int) -> None:
        super().__init__(
            errno.EADDRINUSE, f"{protocol.upper()} {host}:{port} is already in use by another process"
        )
        self.protocol = protocol
        self.host = host
        self.port = port

    def __str__(self) -> str:
        return str(self.strerror)


def bind_udp_exclusive(host: str, port: int) -> socket.socket:
    """A UDP socket bound to ``host:port`` that no other socket shares; raises :class:`PortInUse`
    when the port is taken (other errors as the OSError the bind raised)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        if exc.errno == errno.EADDRINUSE:
            raise PortInUse("udp", host, port) from None
        raise
    return sock


def port_free(protocol: Protocol, host: str, port: int) -> bool:
    """Whether ``port`` can be bound now the way Fleetdeck's processes bind it: UDP alone (as an
    agent listens), TCP with ``SO_REUSEADDR`` (as a server listens, so a connection of a stopped
    server in TIME_WAIT does not count as taken)."""
    if protocol == "udp":
        try:
            bind_udp_exclusive(host, port).close()
        except OSError:
            return False
        return True
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host, port))
        except OSError:
            return False
    return True
