"""The drone agent's command core: typed commands, priority rules, completion tracking.

Pure Python over the :class:`~agent.mavlink.driver.FlightController` contract: no ROS, no MAVLink.
"""

from agent.control.commands import Command, parse_command
from agent.control.core import CommandCore
from agent.control.worker import CommandWorker

__all__ = ["Command", "CommandCore", "CommandWorker", "parse_command"]
