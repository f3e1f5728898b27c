"""The close codes of ``/ws/fleet`` (docs/api.md), sent after the handshake so that the browser sees
them (a refused handshake reaches it as a bare HTTP 403)."""

CLOSE_UNAUTHENTICATED = 4401
CLOSE_FORBIDDEN = 4403
#: Events piled up for a client that reads too slowly, or one frame waited ``FLEETDECK_WS_SEND_STALL_S``
#: for the server to take it.
CLOSE_TOO_SLOW = 4008
#: Redis unavailable, or a frame the server could not send. Not the protocol's own 1011 (internal
#: error): autobahn, under daphne, lets an application close only with 1000 or 3000-4999, and a
#: close with 1011 raised instead and left the socket open and silent.
CLOSE_UNAVAILABLE = 4011
