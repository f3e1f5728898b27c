from __future__ import annotations

from agent.ros_env import apply_defaults


def test_it_keeps_discovery_on_localhost_and_names_the_rmw_by_default() -> None:
    env: dict[str, str] = {}
    applied = apply_defaults(env)
    assert env == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp"}
    assert applied == env


def test_it_leaves_values_the_operator_set() -> None:
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
    assert apply_defaults(env) == {}
    assert env == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}


def test_it_treats_an_empty_value_as_unset() -> None:
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": ""}
    apply_defaults(env)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
