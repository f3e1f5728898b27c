"""MAVLink links of one vehicle: a UDP endpoint (PX4 SITL convention) and a TCP server (ArduPilot).

Non-blocking sockets registered in the server's selector; each callback gets the selector event
mask. Every link has its own pymavlink parser; all links of a vehicle share its encoder, so one
encoded message is written to every connected link.
"""

from __future__ import annotations

import contextlib
import selectors
import socket
from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

#: A TCP client that cannot keep up is dropped rather than buffering without bound.
MAX_TCP_BACKLOG = 1 << 20

Handler = Callable[[object], None]


def _parser() -> mavlink.MAVLink:
    p = mavlink.MAVLink(None)
    p.robust_parsing = True
    return p


def _parse(parser: mavlink.MAVLink, data: bytes, on_msg: Handler) -> None:
    msgs = parser.parse_buffer(data)
    if msgs:
        for m in msgs:
            if m.get_type() != "BAD_DATA":
                on_msg(m)


class UdpLink:
    """Sends to ``remote`` (the companion computer) and follows the address replies come from."""

    def __init__(self, sel: selectors.BaseSelector, bind: str, remote: tuple[str, int], on_msg: Handler):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.sock.bind((bind, 0))
        self.local_port = self.sock.getsockname()[1]
        self.remote = remote
        self.parser = _parser()
        self.on_msg = on_msg
        self.accept_input = True
        self.sel = sel
        sel.register(self.sock, selectors.EVENT_READ, self._readable)

    def send(self, buf: bytes) -> None:
        # Nobody listening yet: a flight controller keeps sending regardless.
        with contextlib.suppress(OSError):
            self.sock.sendto(buf, self.remote)

    def _readable(self, _mask: int) -> None:
        for _ in range(64):
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            if not self.accept_input:
                continue
            self.remote = addr
            _parse(self.parser, data, self.on_msg)

    def close(self) -> None:
        self.sel.unregister(self.sock)
        self.sock.close()


class TcpClient:
    def __init__(self, server: TcpServer, sock: socket.socket):
        self.server = server
        self.sock = sock
        self.out = bytearray()
        self.parser = _parser()
        self.writing = False
        server.sel.register(sock, selectors.EVENT_READ, self._event)

    def send(self, buf: bytes) -> None:
        if self.out:
            self.out += buf
            if len(self.out) > MAX_TCP_BACKLOG:
                self.close()
            return
        try:
            n = self.sock.send(buf)
        except (BlockingIOError, InterruptedError):
            n = 0
        except OSError:
            self.close()
            return
        if n < len(buf):
            self.out += buf[n:]
            self._want_write(True)

    def _want_write(self, on: bool) -> None:
        if on != self.writing:
            self.writing = on
            mask = selectors.EVENT_READ | (selectors.EVENT_WRITE if on else 0)
            self.server.sel.modify(self.sock, mask, self._event)

    def _event(self, mask: int) -> None:
        if mask & selectors.EVENT_WRITE and self.out:
            try:
                n = self.sock.send(self.out)
                del self.out[:n]
            except (BlockingIOError, InterruptedError):
                pass
            except OSError:
                self.close()
                return
            if not self.out:
                self._want_write(False)
        if mask & selectors.EVENT_READ:
            try:
                data = self.sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                data = b""
            if not data:
                self.close()
                return
            if self.server.accept_input:
                _parse(self.parser, data, self.server.on_msg)

    def close(self) -> None:
        if self in self.server.clients:
            self.server.clients.remove(self)
            self.server.sel.unregister(self.sock)
            self.sock.close()


def listen_tcp(bind: str, port: int, what: str) -> socket.socket:
    """A non-blocking listening socket; a port already taken raises OSError naming ``what``."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((bind, port))
    except OSError as exc:
        sock.close()
        raise OSError(exc.errno, f"cannot listen on {what} {bind}:{port}: {exc.strerror}") from None
    sock.listen(8)
    sock.setblocking(False)
    return sock


class TcpServer:
    """Accepts any number of clients; each is a link of the vehicle (SITL serves several GCSs)."""

    def __init__(self, sel: selectors.BaseSelector, bind: str, port: int, on_msg: Handler):
        self.sel = sel
        self.sock = listen_tcp(bind, port, "TCP")
        self.port = self.sock.getsockname()[1]
        self.clients: list[TcpClient] = []
        self.on_msg = on_msg
        self.accept_input = True
        sel.register(self.sock, selectors.EVENT_READ, self._accept)

    def _accept(self, _mask: int) -> None:
        try:
            sock, _addr = self.sock.accept()
        except OSError:
            return
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.clients.append(TcpClient(self, sock))

    def send(self, buf: bytes) -> None:
        for c in list(self.clients):
            c.send(buf)

    def drop_clients(self) -> None:
        for c in list(self.clients):
            c.close()

    def close(self) -> None:
        self.drop_clients()
        self.sel.unregister(self.sock)
        self.sock.close()
