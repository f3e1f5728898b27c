"""Live push to browsers: the ``/ws/fleet`` websocket (docs/api.md).

``coalesce`` holds the per-client rules (framework-free), ``hub`` the one Redis reader per process
that fans out to the clients, ``auth`` who may connect, ``consumers`` the thin Channels consumer.
"""
