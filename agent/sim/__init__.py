"""A MAVLink 2 multicopter simulator standing in for PX4 SITL and ArduPilot SITL.

``python -m agent.sim`` runs many vehicles in one process, each reachable over UDP (PX4 convention)
and TCP (ArduPilot convention), with runtime faults through a JSON-lines control socket. No Django,
no ROS: it talks to the agent exactly as a flight controller does.
"""
