"""The ground side of the fleet: the ROS 2 bridge, the drone records, the REST API and live push.

``domain`` holds the rules (framework-free: no Django, Redis or ROS import); ``bridge`` is the one
process that speaks ROS 2 to the drones and keeps their state in Redis; ``client`` is how the rest
of the ground (REST API, missions) reads that state and sends commands; ``api`` and ``live`` serve
it over HTTP and the websocket; ``models`` keeps the event log and telemetry history. What each
rule is: docs/reference.md; how the pieces talk: docs/ground-contract.md.
"""
