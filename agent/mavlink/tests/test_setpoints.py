"""Offboard setpoints encoded as SET_POSITION_TARGET_LOCAL_NED / SET_ATTITUDE_TARGET fields."""

from __future__ import annotations

import math

import pytest

from agent.mavlink.driver import Setpoint
from agent.mavlink.setpoints import (
    AttitudeTarget,
    LocalTarget,
    encode_setpoint,
    hold_setpoint,
    is_hold,
    quaternion_from_euler,
    shift_position,
)


def encode(sp: Setpoint, here=(1.0, 2.0, -10.0), heading=90.0):
    return encode_setpoint(sp, local_ned_m=here, heading_deg=heading)


def test_a_velocity_without_yaw_holds_the_heading_with_a_zero_yaw_rate() -> None:
    target = encode(Setpoint("velocity_ned", north_mps=2.0, down_mps=-1.0))
    assert isinstance(target, LocalTarget)
    assert target.frame == 1
    assert target.type_mask == 0x007 | 0x1C0 | 0x400
    assert target.velocity_mps == (2.0, 0.0, -1.0)
    assert target.yaw_rate_radps == 0.0


def test_a_velocity_with_yaw_ignores_the_yaw_rate() -> None:
    target = encode(Setpoint("velocity_ned", east_mps=1.0, yaw_deg=180.0))
    assert target.type_mask == 0x007 | 0x1C0 | 0x800
    assert target.yaw_rad == pytest.approx(math.pi)


def test_a_body_velocity_uses_the_body_frame() -> None:
    target = encode(Setpoint("velocity_body", forward_mps=3.0, right_mps=-1.0, yaw_rate_dps=30.0))
    assert target.frame == 8
    assert target.velocity_mps == (3.0, -1.0, 0.0)
    assert target.yaw_rate_radps == pytest.approx(math.radians(30.0))


def test_omitted_position_axes_and_yaw_hold_where_the_vehicle_is() -> None:
    target = encode(Setpoint("position_ned", north_m=5.0))
    assert target.type_mask == 0x038 | 0x1C0 | 0x800
    assert target.position_m == (5.0, 2.0, -10.0)
    assert target.yaw_rad == pytest.approx(math.pi / 2)


def test_holding_a_position_needs_a_local_position() -> None:
    with pytest.raises(ValueError, match="no local position"):
        encode_setpoint(Setpoint("position_ned"), local_ned_m=None, heading_deg=0.0)


def test_an_attitude_becomes_a_quaternion_with_rates_ignored() -> None:
    target = encode(Setpoint("attitude", roll_deg=10.0, thrust=0.6))
    assert isinstance(target, AttitudeTarget)
    assert target.type_mask == 0x07
    assert target.quaternion == pytest.approx(quaternion_from_euler(math.radians(10), 0.0, math.pi / 2))
    assert target.thrust == 0.6


def test_attitude_rates_ignore_the_attitude() -> None:
    target = encode(Setpoint("attitude_rate", yaw_rate_dps=90.0))
    assert target.type_mask == 0x80
    assert target.body_rates_radps == pytest.approx((0.0, 0.0, math.pi / 2))
    assert target.thrust == 0.5


def test_an_unknown_kind_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match="'spin'"):
        encode(Setpoint("spin"))


def test_the_identity_quaternion_is_level_and_north() -> None:
    assert quaternion_from_euler(0, 0, 0) == (1.0, 0.0, 0.0, 0.0)


def test_a_position_setpoint_moves_by_an_offset_on_its_given_axes_only() -> None:
    sp = Setpoint("position_ned", north_m=5.0, down_m=-3.0, yaw_deg=10.0)
    moved = shift_position(sp, (20.0, -4.0, 0.5))
    assert (moved.north_m, moved.east_m, moved.down_m, moved.yaw_deg) == (25.0, None, -2.5, 10.0)
    assert is_hold(hold_setpoint()) and not is_hold(sp)
