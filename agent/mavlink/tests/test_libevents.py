"""EVENT messages (MAVLink 410) encoded, checked and decoded, and PX4's events worded."""

from __future__ import annotations

import struct

import pytest

from agent.mavlink import libevents, px4_events
from agent.mavlink.tests.mavbytes import autopilot_encoder, decode_bytes, mavlink, to_bytes

libevents.register(mavlink)

#: Ids (low 24 bits) of PX4 v1.15 events as a real vehicle sent them, with their names.
PX4_BENCH_IDS = {
    133277: "commander_arm_denied_resolve_failures",
    10011251: "check_modes_global_pos",
    377561: "check_modes_mission",
    79408: "check_modes_home_position",
    6801787: "check_rc_dl_no_dllink",
    3087815: "check_modes_offboard_signal",
}


def event(name: str, arguments: bytes = b"", level: int = libevents.LEVEL_ERROR) -> libevents.EventMessage:
    return libevents.event_message(
        mavlink, 0, 0, libevents.event_id(name), 12_345, 7, libevents.log_levels(level), arguments
    )


@pytest.mark.parametrize(("low_bits", "name"), PX4_BENCH_IDS.items())
def test_an_event_id_is_the_autopilot_component_over_the_fnv1a_hash_of_its_name(low_bits, name) -> None:
    assert libevents.event_id(name) == (1 << 24) | low_bits


def test_an_event_survives_the_wire_with_its_source_and_arguments() -> None:
    args = struct.pack("<IBB", 0xFFFFFFFF, 4, 2)
    (msg,) = decode_bytes(to_bytes(autopilot_encoder(system_id=3), event("check_gyro_no_data", args)))
    assert msg.get_type() == "EVENT" and msg.get_srcSystem() == 3
    assert (msg.id, msg.event_time_boot_ms, msg.sequence) == (
        libevents.event_id("check_gyro_no_data"),
        12_345,
        7,
    )
    assert msg.external_level == libevents.LEVEL_ERROR
    assert msg.arguments == args.ljust(40, b"\x00")  # MAVLink 2 strips trailing zeros on the wire


def test_a_corrupted_event_fails_its_crc_check() -> None:
    frame = bytearray(to_bytes(autopilot_encoder(), event("check_modes_global_pos")))
    frame[12] ^= 0xFF
    with pytest.raises(mavlink.MAVError, match="CRC"):
        decode_bytes(bytes(frame))


def test_px4_events_are_worded_with_their_arguments() -> None:
    args = struct.pack("<IBB", 0xFFFFFFFF, 4, 2)
    assert px4_events.describe(event("check_gyro_no_data", args)) == "No valid data from Gyro 2"
    assert px4_events.describe(event("commander_arm_denied_resolve_failures", level=2)) == (
        "Arming denied: Resolve system health failures first"
    )


def test_what_cannot_be_worded_without_the_metadata_is_named_or_numbered() -> None:
    assert "check_modes_offboard_signal" in px4_events.describe(event("check_modes_offboard_signal"))
    unknown = px4_events.describe(event("some_future_check"))
    assert f"{libevents.event_id('some_future_check') & 0xFFFFFF:#08x}" in unknown and "metadata" in unknown


def test_the_reports_frame_is_not_a_reason() -> None:
    summary = event("commander_arming_check_summary", level=libevents.LEVEL_PROTOCOL)
    assert not px4_events.is_reason(summary)
    assert px4_events.is_reason(event("check_modes_global_pos"))
