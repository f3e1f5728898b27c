"""Answers to a ground station's housekeeping: message requests and intervals, home, reboot,
motor test, time sync, each as its firmware gives them.

- SET_MESSAGE_INTERVAL: PX4 answers FAILED for a message it has no stream for (and for HEARTBEAT);
  ArduPilot DENIED, saying "No ap_message for mavlink id (N)" on SITL.
- REQUEST_MESSAGE: PX4 sends the message, then ACCEPTED, or DENIED when it knows no such message or
  has nothing to send (no home yet, no RC); ArduPilot ACCEPTED, then the message, or FAILED when it
  knows no such message (it has no PROTOCOL_VERSION; PX4 has no MISSION_CURRENT on request).
- GET_HOME_POSITION: ArduPilot sends HOME_POSITION and GPS_GLOBAL_ORIGIN, then ACCEPTED (FAILED
  without home); PX4 starts HOME_POSITION at 0.5 Hz.
- DO_SET_HOME: param1 1 (or, for ArduPilot, no latitude/longitude) sets home where the vehicle
  is; otherwise at params 5-7 (latitude, longitude, altitude AMSL).
- PREFLIGHT_REBOOT_SHUTDOWN: param1 1 reboots the vehicle (the link drops, it boots again);
  refused while armed (PX4 DENIED, ArduPilot FAILED). PX4 accepts param1 0 (do nothing).
- DO_MOTOR_TEST: ArduPilot spins one motor on the ground; PX4 only with throttle in percent, one
  motor and a 0.1-3 s timeout, disarmed. Nothing moves: SERVO_OUTPUT_RAW shows the motor.
- TIMESYNC: a request (tc1 0) is answered with the vehicle's time since boot in ns and the
  request's ts1; PX4 addresses the reply to the requester.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from agent.sim import telemetry, wire

M = mavlink
ACCEPTED = M.MAV_RESULT_ACCEPTED
DENIED = M.MAV_RESULT_DENIED
FAILED = M.MAV_RESULT_FAILED
UNSUPPORTED = M.MAV_RESULT_UNSUPPORTED
#: The ACK was sent already (the caller must not send another).
ANSWERED = -1
#: ArduPilot's longest motor test, seconds.
AP_MOTOR_TEST_MAX_S = 600.0
HOME_INTERVAL_US = 2_000_000


#: The housekeeping commands and the method answering each.
COMMANDS = {
    M.MAV_CMD_SET_MESSAGE_INTERVAL: "set_interval",
    M.MAV_CMD_GET_MESSAGE_INTERVAL: "get_interval",
    M.MAV_CMD_REQUEST_MESSAGE: "request_message",
    M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: "capabilities",
    M.MAV_CMD_GET_HOME_POSITION: "get_home",
    M.MAV_CMD_DO_SET_HOME: "do_set_home",
    M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: "preflight_reboot",
    M.MAV_CMD_DO_MOTOR_TEST: "motor_test",
    M.MAV_CMD_DO_SET_MISSION_CURRENT: "set_mission_current",
}


def ids(*names: str) -> frozenset[int]:
    """Message ids by name (PROTOCOL_VERSION is not in pymavlink's dialect)."""
    extra = {"PROTOCOL_VERSION": wire.MAVLINK_MSG_ID_PROTOCOL_VERSION}
    return frozenset(extra.get(n) or getattr(M, f"MAVLINK_MSG_ID_{n}") for n in names)


def _finite(x: float) -> bool:
    return isinstance(x, float | int) and math.isfinite(x)


class Answers:
    """Both firmwares; subclasses hold the differences. ``p`` is the vehicle's personality."""

    #: Message ids the firmware can stream or send on request (and the simulator encodes).
    KNOWN: frozenset[int] = frozenset()
    UNKNOWN_INTERVAL = FAILED
    UNKNOWN_REQUEST = DENIED

    def __init__(self, personality):
        self.p = personality
        self.v = personality.v
        #: Motor under test and until when (sim seconds); 0: none.
        self._motor_test = (0, 0.0)

    def command(self, cmd, src: tuple[int, int]) -> int | None:
        """The MAV_RESULT for ``cmd``, ANSWERED, or None when it is not a housekeeping command."""
        name = COMMANDS.get(cmd.command)
        return None if name is None else getattr(self, name)(cmd, src)

    # --- streams and requests -----------------------------------------------------------------
    def known(self, msg_id: int) -> bool:
        return msg_id in self.KNOWN

    def set_interval(self, cmd, src) -> int:
        p = cmd.p
        msg_id = int(p[0]) if _finite(p[0]) else -1
        if not self.known(msg_id) or not _finite(p[1]):
            self.unknown_interval(msg_id)
            return self.UNKNOWN_INTERVAL
        self.p.streams.set_interval_us(msg_id, p[1], self.v.now)
        return ACCEPTED

    def unknown_interval(self, msg_id: int) -> None: ...

    def get_interval(self, cmd, src) -> int:
        msg_id = int(cmd.p[0]) if _finite(cmd.p[0]) else 0
        self.v.mav.message_interval_send(msg_id, self.p.streams.interval_us(msg_id))
        return ACCEPTED

    def send_message(self, msg_id: int) -> bool:
        """Send ``msg_id`` once; False when the firmware has nothing to send now."""
        mav = self.v.mav
        before = mav.total_packets_sent
        if msg_id == wire.MAVLINK_MSG_ID_PROTOCOL_VERSION:
            mav.send(wire.protocol_version())
        elif msg_id == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self.p.send_autopilot_version()
        else:
            telemetry.SENDERS[msg_id](self.v)
        return mav.total_packets_sent > before

    def request_message(self, cmd, src) -> int:
        msg_id = int(cmd.p[0]) if _finite(cmd.p[0]) else -1
        if msg_id == M.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
            requested = int(cmd.p[1]) if _finite(cmd.p[1]) else 0
            self.v.mav.message_interval_send(requested, self.p.streams.interval_us(requested))
            return ACCEPTED
        if not self.known(msg_id):
            return self.UNKNOWN_REQUEST
        return self.answer_request(cmd, src, msg_id)

    def answer_request(self, cmd, src, msg_id: int) -> int:
        raise NotImplementedError

    def capabilities(self, cmd, src) -> int:
        self.p.ack(cmd.command, ACCEPTED, src)
        self.p.send_autopilot_version()
        return ANSWERED

    # --- home ---------------------------------------------------------------------------------
    def set_home(self, cmd, use_current: bool) -> int:
        v = self.v
        if use_current:
            if not self.p.has_position():
                return self.HOME_WITHOUT_POSITION
            v.home_n, v.home_e, v.home_alt = v.kin.n, v.kin.e, v.alt_amsl
        else:
            lat, lon, alt = cmd.p[4], cmd.p[5], cmd.p[6]
            if not (_finite(lat) and _finite(lon) and _finite(alt)) or abs(lat) > 90 or abs(lon) > 180:
                return DENIED
            v.home_n, v.home_e = v.frame.to_local(lat, lon)
            v.home_alt = alt
        telemetry.send_home_position(v)
        return ACCEPTED

    HOME_WITHOUT_POSITION = FAILED

    # --- reboot and motor test ----------------------------------------------------------------
    def reboot(self, cmd, src) -> None:
        """ACK first, then the link drops and the vehicle boots again."""
        self.p.ack(cmd.command, ACCEPTED, src)
        self.v.request_reboot()

    def start_motor_test(self, motor: int, seconds: float) -> None:
        self._motor_test = (motor, self.v.now + seconds)

    def motor_under_test(self) -> int:
        """The motor (1-based) a motor test spins now, 0 when none."""
        motor, until = self._motor_test
        if motor and self.v.now >= until:
            self._motor_test = (0, 0.0)
            self.motor_test_finished()
            return 0
        return motor

    def motor_test_finished(self) -> None: ...

    def tick(self) -> None:
        """Ends a motor test on time."""
        if self._motor_test[0]:
            self.motor_under_test()

    # --- time sync ----------------------------------------------------------------------------
    def timesync(self, msg) -> None:
        if msg.tc1 != 0:
            return  # a reply to someone else's request
        now_ns = int((self.v.now - self.v.boot_time) * 1e9)
        self.send_timesync(now_ns, msg)

    def send_timesync(self, now_ns: int, msg) -> None:
        raise NotImplementedError

    def get_home(self, cmd, src) -> int:
        raise NotImplementedError

    def do_set_home(self, cmd, src) -> int:
        raise NotImplementedError

    def preflight_reboot(self, cmd, src) -> int:
        raise NotImplementedError

    def motor_test(self, cmd, src) -> int:
        raise NotImplementedError

    def set_mission_current(self, cmd, src) -> int:
        raise NotImplementedError


class Px4Answers(Answers):
    KNOWN = ids(
        "HEARTBEAT",
        "SYS_STATUS",
        "BATTERY_STATUS",
        "SCALED_IMU2",
        "SCALED_IMU3",
        "SCALED_PRESSURE",
        "ATTITUDE",
        "VFR_HUD",
        "GPS_GLOBAL_ORIGIN",
        "GPS_RAW_INT",
        "SYSTEM_TIME",
        "GLOBAL_POSITION_INT",
        "LOCAL_POSITION_NED",
        "ESTIMATOR_STATUS",
        "VIBRATION",
        "HOME_POSITION",
        "SERVO_OUTPUT_RAW",
        "POSITION_TARGET_GLOBAL_INT",
        "RC_CHANNELS",
        "NAV_CONTROLLER_OUTPUT",
        "EXTENDED_SYS_STATE",
        "ALTITUDE",
        "AUTOPILOT_VERSION",
        "FLIGHT_INFORMATION",
        "PROTOCOL_VERSION",
    )
    UNKNOWN_INTERVAL = FAILED
    UNKNOWN_REQUEST = DENIED
    HOME_WITHOUT_POSITION = M.MAV_RESULT_TEMPORARILY_REJECTED

    def set_interval(self, cmd, src) -> int:
        if _finite(cmd.p[0]) and int(cmd.p[0]) == M.MAVLINK_MSG_ID_HEARTBEAT:
            return FAILED  # the heartbeat's rate is fixed
        return super().set_interval(cmd, src)

    def answer_request(self, cmd, src, msg_id: int) -> int:
        # The message goes first, then the ACK; DENIED when there is nothing to send.
        return ACCEPTED if self.send_message(msg_id) else DENIED

    def get_home(self, cmd, src) -> int:
        self.p.streams.set_interval_us(M.MAVLINK_MSG_ID_HOME_POSITION, HOME_INTERVAL_US, self.v.now)
        telemetry.send_home_position(self.v)
        return ACCEPTED

    def do_set_home(self, cmd, src) -> int:
        return self.set_home(cmd, _finite(cmd.p[0]) and cmd.p[0] >= 0.5)

    def preflight_reboot(self, cmd, src) -> int:
        action = round(cmd.p[0]) if _finite(cmd.p[0]) else -1
        if action == 0:
            return ACCEPTED
        if action != 1 or self.v.armed:
            return DENIED  # no power control or bootloader on SITL; never while armed
        self.reboot(cmd, src)
        return ANSWERED

    def motor_test(self, cmd, src) -> int:
        p = cmd.p
        if self.v.armed or self.p.params.get("COM_MOT_TEST_EN", 1) != 1:
            return DENIED
        if round(p[1]) != M.MOTOR_TEST_THROTTLE_PERCENT or (_finite(p[4]) and round(p[4]) > 1):
            return UNSUPPORTED
        if not (_finite(p[3]) and 0.1 <= p[3] <= 3.0) or not _finite(p[0]) or round(p[0]) < 1:
            return DENIED
        self.start_motor_test(round(p[0]), p[3])
        return ACCEPTED

    def set_mission_current(self, cmd, src) -> int:
        seq = int(cmd.p[0]) if _finite(cmd.p[0]) else -1
        return ACCEPTED if self.p.mission.set_current(seq) else DENIED

    def send_timesync(self, now_ns: int, msg) -> None:
        reply = M.MAVLink_timesync_message(now_ns, msg.ts1)
        self.v.mav.send(wire.with_extensions(reply, "BB", msg.get_srcSystem(), msg.get_srcComponent()))


class ArduPilotAnswers(Answers):
    KNOWN = ids(
        "HEARTBEAT",
        "ATTITUDE",
        "GLOBAL_POSITION_INT",
        "HOME_POSITION",
        "GPS_GLOBAL_ORIGIN",
        "SYS_STATUS",
        "POWER_STATUS",
        "MEMINFO",
        "NAV_CONTROLLER_OUTPUT",
        "MISSION_CURRENT",
        "VFR_HUD",
        "SERVO_OUTPUT_RAW",
        "RC_CHANNELS",
        "RAW_IMU",
        "SCALED_IMU2",
        "SCALED_IMU3",
        "SCALED_PRESSURE",
        "SCALED_PRESSURE2",
        "GPS_RAW_INT",
        "SYSTEM_TIME",
        "FENCE_STATUS",
        "SIMSTATE",
        "AHRS2",
        "AHRS",
        "LOCAL_POSITION_NED",
        "WIND",
        "TERRAIN_REPORT",
        "EKF_STATUS_REPORT",
        "VIBRATION",
        "POSITION_TARGET_GLOBAL_INT",
        "BATTERY_STATUS",
        "EXTENDED_SYS_STATE",
        "AUTOPILOT_VERSION",
        "FLIGHT_INFORMATION",
    )
    UNKNOWN_INTERVAL = DENIED
    UNKNOWN_REQUEST = FAILED
    HOME_WITHOUT_POSITION = FAILED

    def set_interval(self, cmd, src) -> int:
        if _finite(cmd.p[2]) and cmd.p[2] != 0:
            return DENIED  # param3 (response target) must be 0
        if _finite(cmd.p[1]) and cmd.p[1] < -1:
            return DENIED
        return super().set_interval(cmd, src)

    def unknown_interval(self, msg_id: int) -> None:
        self.p.text(M.MAV_SEVERITY_INFO, f"No ap_message for mavlink id ({msg_id})")

    def answer_request(self, cmd, src, msg_id: int) -> int:
        # The ACK goes first; the message follows from the send queue.
        self.p.ack(cmd.command, ACCEPTED, src)
        self.send_message(msg_id)
        return ANSWERED

    def get_home(self, cmd, src) -> int:
        if not self.p.origin_set:
            return FAILED
        telemetry.send_home_position(self.v)
        telemetry.send_gps_global_origin(self.v)
        return ACCEPTED

    def do_set_home(self, cmd, src) -> int:
        p = cmd.p
        no_position = (not _finite(p[4]) or p[4] == 0) and (not _finite(p[5]) or p[5] == 0)
        if (_finite(p[0]) and p[0] == 1) or no_position:
            return self.set_home(cmd, True)
        if not (_finite(p[0]) and p[0] == 0):
            return FAILED
        return self.set_home(cmd, False)

    def preflight_reboot(self, cmd, src) -> int:
        if self.v.armed:
            return FAILED
        if not (_finite(cmd.p[0]) and cmd.p[0] in (1.0, 3.0)):
            return UNSUPPORTED
        self.reboot(cmd, src)
        return ANSWERED

    def motor_test(self, cmd, src) -> int:
        p, v = cmd.p, self.v
        if v.now - v.boot_time < self.p.ready_s / 2:
            self.p.text(M.MAV_SEVERITY_CRITICAL, "Motor Test: Board initialising")
            return FAILED
        if not v.landed:
            self.p.text(M.MAV_SEVERITY_CRITICAL, "Motor Test: vehicle not landed")
            return FAILED
        if not self._motor_test[0]:
            self.p.text(M.MAV_SEVERITY_INFO, "starting motor test")
        seconds = min(p[3], AP_MOTOR_TEST_MAX_S) if _finite(p[3]) and p[3] > 0 else 0.0
        self.start_motor_test(max(1, round(p[0])) if _finite(p[0]) else 1, seconds)
        return ACCEPTED

    def motor_test_finished(self) -> None:
        self.p.text(M.MAV_SEVERITY_INFO, "finished motor test")

    def set_mission_current(self, cmd, src) -> int:
        seq = int(cmd.p[0]) if _finite(cmd.p[0]) else -1
        if not 0 <= seq < self.p.mission.protocol.count(0):
            return DENIED
        if _finite(cmd.p[1]) and cmd.p[1] == 1:
            self.p.mission.runner.reset()
        return ACCEPTED if self.p.mission.set_current(max(seq, 1)) else FAILED

    def send_timesync(self, now_ns: int, msg) -> None:
        self.v.mav.timesync_send(now_ns, msg.ts1)
