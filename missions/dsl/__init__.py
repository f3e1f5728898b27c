"""The mission DSL: units, geometry, the drone wrapper and the verbs mission code calls.

It runs inside the sandbox process (``missions.sandbox``) and imports no Django, no Redis, no ROS:
every call that needs the fleet goes through the sandbox's pipe to the supervisor.
"""
