"""The agent's ``port`` setting, parsed and opened as a pymavlink connection.

The URL forms are MAVSDK's: ``udp://[host][:port]`` listens on a local UDP port the way
PX4 SITL's companion link expects, ``tcp://host:port`` connects to a TCP server (ArduPilot SITL's
convention) and ``serial:///dev/ttyACM0[:baud]`` opens a serial device. Parsing is separate from
opening so a bad URL is refused before anything touches the network.
"""

from __future__ import annotations

import errno
import ipaddress
import os
import re
import socket
from dataclasses import dataclass
from typing import Literal

# pymavlink picks the wire version when mavutil is first imported; both autopilots speak MAVLink 2.
os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil

from agent.local_ports import bind_udp_exclusive

#: Our own MAVLink identity: a companion computer, distinct from a GCS (255) and the autopilot (1).
OUR_SYSTEM_ID = 245
OUR_COMPONENT_ID = mavutil.mavlink.MAV_COMP_ID_ONBOARD_COMPUTER  # 191

DEFAULT_UDP_HOST = "0.0.0.0"
DEFAULT_UDP_PORT = 14540
DEFAULT_BAUD = 57600

_HOSTNAME = re.compile(r"^(?=.{1,253}$)[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?(\.[A-Za-z0-9-]{1,63})*$")


class LinkClosed(ConnectionError):
    """The peer closed a stream link (TCP EOF or reset); the reader reopens it."""


@dataclass(frozen=True)
class LinkAddress:
    """Where the flight controller is, as parsed from the ``port`` setting."""

    kind: Literal["udp", "tcp", "serial"]
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    def __str__(self) -> str:
        if self.kind == "serial":
            return f"serial://{self.device}:{self.baud}"
        return f"{self.kind}://{self.host}:{self.port}"


def _parse_port(text: str, url: str) -> int:
    if not text.isdigit():
        raise ValueError(f"port {text!r} in {url!r} is not a number")
    port = int(text)
    if not 1 <= port <= 65535:
        raise ValueError(f"port {port} in {url!r} is outside 1..65535")
    return port


def _check_host(host: str, url: str) -> str:
    try:
        ipaddress.ip_address(host)
    except ValueError:
        if not _HOSTNAME.match(host):
            raise ValueError(f"host {host!r} in {url!r} is not an IP address or host name") from None
    return host


def _split_host_port(rest: str, url: str) -> tuple[str, str | None]:
    if "/" in rest:
        raise ValueError(f"unexpected path in {url!r}: expected host[:port]")
    if rest.count(":") > 1:
        raise ValueError(f"too many ':' in {url!r}: expected host[:port]")
    host, sep, port = rest.partition(":")
    return host, (port if sep else None)


def parse_url(url: str) -> LinkAddress:
    """Parse a MAVSDK-style connection URL; a bad one raises ValueError naming what is wrong."""
    if not isinstance(url, str) or not url.strip():
        raise ValueError("connection URL is empty: expected udp://, tcp:// or serial://")
    url = url.strip()
    scheme, sep, rest = url.partition("://")
    if not sep:
        raise ValueError(f"connection URL {url!r} has no scheme: expected udp://, tcp:// or serial://")
    scheme = scheme.lower()
    if scheme == "udp":
        host, port = _split_host_port(rest, url)
        return LinkAddress(
            "udp",
            host=_check_host(host, url) if host else DEFAULT_UDP_HOST,
            port=_parse_port(port, url) if port is not None else DEFAULT_UDP_PORT,
        )
    if scheme == "tcp":
        host, port = _split_host_port(rest, url)
        if not host:
            raise ValueError(f"TCP URL {url!r} needs a host: tcp://host:port")
        if port is None:
            raise ValueError(f"TCP URL {url!r} needs a port: tcp://host:port")
        return LinkAddress("tcp", host=_check_host(host, url), port=_parse_port(port, url))
    if scheme == "serial":
        if not rest.startswith("/"):
            raise ValueError(f"serial URL {url!r} needs an absolute device path: serial:///dev/ttyACM0")
        device, sep, baud = rest.rpartition(":")
        if not sep:
            device, baud = rest, ""
        elif not baud.isdigit() or int(baud) <= 0:
            raise ValueError(f"baud rate {baud!r} in {url!r} is not a positive number")
        if not device or device.endswith("/"):
            raise ValueError(f"serial URL {url!r} names no device")
        return LinkAddress("serial", device=device, baud=int(baud) if baud else DEFAULT_BAUD)
    raise ValueError(f"unsupported scheme {scheme!r} in {url!r}: expected udp, tcp or serial")


def check_local_port(url: str) -> None:
    """Raise :class:`~agent.local_ports.PortInUse` when ``url`` listens on a local port (``udp://``)
    that another process already holds, so that the agent refuses to start rather than share it;
    another OSError when the port cannot be bound at all (an address that is not this host's)."""
    address = parse_url(url)
    if address.kind == "udp":
        bind_udp_exclusive(address.host, address.port).close()


class _TcpLink(mavutil.mavtcp):
    """pymavlink's TCP client, except that EOF raises instead of printing and spinning, so the
    reader can back off and reconnect on its own schedule."""

    def handle_eof(self) -> None:
        raise LinkClosed(f"TCP peer {self.destination_addr[0]}:{self.destination_addr[1]} closed the link")

    def handle_disconnect(self) -> None:
        raise LinkClosed(f"TCP peer {self.destination_addr[0]}:{self.destination_addr[1]} reset the link")

    def write(self, buf: bytes) -> None:
        try:
            self.port.send(buf)
        except OSError as exc:
            if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK):
                return  # a full send buffer drops this message; MAVLink tolerates loss
            raise LinkClosed(f"TCP send failed: {exc}") from exc


class _UdpListener(mavutil.mavudp):
    """pymavlink's UDP server (``udpin``), except that its port is bound without SO_REUSEADDR: with
    it a second listener on the same port binds too and takes some of the datagrams (see
    :mod:`agent.local_ports`), so two agents would silently share one vehicle. A port already taken
    raises :class:`~agent.local_ports.PortInUse`. The attributes are the ones ``mavudp.__init__``
    sets for a server."""

    def __init__(self, host: str, port: int, source_system: int, source_component: int) -> None:
        self.port = bind_udp_exclusive(host, port)
        self.port.setblocking(False)
        self.udp_server = True
        self.broadcast = False
        self.last_address = None
        self.timeout = 0
        self.clients: set[tuple[str, int]] = set()
        self.clients_last_alive: dict[tuple[str, int], float] = {}
        self.resolved_destination_addr = None
        mavutil.set_close_on_exec(self.port.fileno())
        mavutil.mavfile.__init__(
            self,
            self.port.fileno(),
            f"{host}:{port}",
            source_system=source_system,
            source_component=source_component,
            input=True,
        )


def open_link(
    address: LinkAddress,
    source_system: int = OUR_SYSTEM_ID,
    source_component: int = OUR_COMPONENT_ID,
) -> mavutil.mavfile:
    """Open ``address``; raises OSError when it cannot (nobody listening, device missing), and its
    subclass :class:`~agent.local_ports.PortInUse` when a UDP port is already bound."""
    if address.kind == "udp":
        return _UdpListener(address.host, address.port, source_system, source_component)
    if address.kind == "tcp":
        host = socket.gethostbyname(address.host)
        return _TcpLink(
            f"{host}:{address.port}",
            source_system=source_system,
            source_component=source_component,
            retries=0,
        )
    return mavutil.mavlink_connection(
        address.device,
        baud=address.baud,
        source_system=source_system,
        source_component=source_component,
        autoreconnect=True,
    )
