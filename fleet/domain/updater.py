"""The status updater and the monitors (docs/reference.md), as a pure state machine.

Feed it schema-valid messages (the bridge decodes them with ``agent.protocol.decode`` first) and
clock ticks; it updates the :class:`~fleet.domain.drone.Drone` records it holds and returns the
events the bridge must dispatch. No I/O, no threads: the clock is injected (``now_ms``), so tests
drive time, and the bridge calls it from one thread (its ROS 2 executor or a queue consumer).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from agent.protocol import codec, schemas
from fleet.domain import descriptions as text
from fleet.domain.admission import check_assignable, check_forgettable, check_release
from fleet.domain.descriptions import LogLevel
from fleet.domain.drone import (
    BatteryLevel,
    CommandRecord,
    Drone,
    DroneState,
    ErrorCode,
    SensorReading,
    WarningCode,
    derive_state,
    is_airborne,
)
from fleet.domain.errors import DroneNotFound, FleetFull, TimestampSkew
from fleet.domain.events import (
    CommandSent,
    CommandSource,
    CommandUpdate,
    CriticalBatteryReturn,
    DroneForgotten,
    Event,
    LogLine,
    MissionChanged,
    MissionEndCause,
    MissionEndRequested,
    Reconnected,
    Registered,
    SensorAttached,
    SensorLost,
    StateChanged,
)
from fleet.domain.settings import FleetSettings

#: Command states after which the command reports nothing more (a waiter on its cmdId can stop).
TERMINAL_COMMAND_STATES = frozenset({"stop", "cancel", "finish", "success", "failure"})
#: A battery level only improves once the reading exceeds the threshold by this much: a reading
#: wobbling around 15% must not log "low battery" five times a second.
BATTERY_HYSTERESIS = 0.02
#: Sent commands remembered per drone to describe their statuses ("Finish go to <target>").
SENT_MEMORY = 64
_RANK = {BatteryLevel.OK: 0, BatteryLevel.LOW: 1, BatteryLevel.CRITICAL: 2}
_ENVELOPE_KEYS = frozenset({"droneId", "timestamp", "mode", "cmd", "cmdId"})


class StatusUpdater:
    """Holds every drone (the one repository of drone records) and applies messages to them."""

    def __init__(self, settings: FleetSettings, now_ms: Callable[[], int] = codec.now_ms):
        self.settings = settings
        self._now = now_ms
        self.drones: dict[str, Drone] = {}
        self._sent: dict[str, OrderedDict[str, dict[str, Any]]] = {}

    def restore(self, records: Iterable[Mapping[str, Any]]) -> None:
        """Reload drones saved with :meth:`Drone.to_record` (a restarted bridge): nothing a user
        relies on (missions, sensors, alerts) is lost; a drone silent since then times out at the
        next :meth:`tick` and is reconnected by its next message."""
        for record in records:
            drone = Drone.from_record(record)
            self.drones[drone.drone_id] = drone

    # -- messages from the drones ----------------------------------------------------------

    def apply_telemetry(self, msg: Mapping[str, Any]) -> list[Event]:
        """Latest telemetry: registers or reconnects the drone, updates health and battery
        alerts, then the state."""
        now = self._now()
        self._check_clock(msg, now)
        drone, events = self._seen(msg["droneId"], now, from_agent=True)
        drone.telemetry = dict(msg)
        self._update_health(drone, msg["healthFail"], now, events)
        self._update_battery(drone, msg, now, events)
        self._refresh_state(drone, now, events)
        return events

    def apply_status(self, msg: Mapping[str, Any]) -> list[Event]:
        """A command status or a system status (docs/messages.md)."""
        now = self._now()
        self._check_clock(msg, now)
        drone, events = self._seen(msg["droneId"], now, from_agent=True)
        if "command" in msg:
            self._apply_command_status(drone, msg, now, events)
        else:
            self._apply_system_status(drone, msg, now, events)
        self._refresh_state(drone, now, events)
        return events

    def apply_sensor(self, msg: Mapping[str, Any]) -> list[Event]:
        """A sensor reading: the drone has this sensor type from its first message.
        It does not count as a sign of life of the drone's agent (another process sends it)."""
        now = self._now()
        self._check_clock(msg, now)
        drone, events = self._seen(msg["droneId"], now, from_agent=False)
        sensor_type = msg["type"]
        reading = drone.sensors.get(sensor_type)
        if reading is None:
            drone.sensors[sensor_type] = SensorReading(sensor_type, msg["value"], msg["timestamp"], now)
            drone.revision += 1
            events.append(SensorAttached(drone.drone_id, now, sensor_type))
            self._log(events, drone, now, LogLevel.INFO, text.describe_sensor_detected(sensor_type))
        else:
            reading.value, reading.timestamp, reading.last_seen_ms = msg["value"], msg["timestamp"], now
        return events

    # -- the ground's own actions ----------------------------------------------------------

    def record_command(self, msg: Mapping[str, Any], source: CommandSource) -> list[Event]:
        """The bridge published ``msg`` (a full, validated command) on behalf of ``source``:
        remember it to describe its statuses, and log who sent it (the audit trail)."""
        now = self._now()
        drone = self.drones.get(msg["droneId"])
        if drone is None:
            raise DroneNotFound(f"no drone {msg['droneId']!r} has been seen", drone_id=msg["droneId"])
        cmd, cmd_id = msg["cmd"], msg.get("cmdId")
        params = {k: v for k, v in msg.items() if k not in _ENVELOPE_KEYS}
        if cmd_id is not None:
            sent = self._sent.setdefault(drone.drone_id, OrderedDict())
            sent[cmd_id] = params
            while len(sent) > SENT_MEMORY:
                sent.popitem(last=False)
        phrase = text.command_phrase(cmd, params, with_start_detail=True)
        events: list[Event] = [
            CommandSent(drone.drone_id, now, cmd, cmd_id, text.describe_command(cmd, params), source)
        ]
        self._log(events, drone, now, LogLevel.INFO, f"Sent {phrase} (by {source})", source=source)
        return events

    def refuse_command(
        self, msg: Mapping[str, Any], source: CommandSource, reason: str, detail: str
    ) -> list[Event]:
        """The bridge did not publish ``msg`` (``reason``: ``expired``, ``clock_skew``): the audit
        trail says so, with who sent it."""
        params = {k: v for k, v in msg.items() if k not in _ENVELOPE_KEYS}
        phrase = text.command_phrase(msg["cmd"], params, with_start_detail=True)
        line = f"Not sent {phrase} (by {source}): {reason}, {detail}"
        return [LogLine(msg["droneId"], self._now(), LogLevel.WARN, line, source)]

    def assign_mission(self, drone_id: str, mission_id: str) -> list[Event]:
        """Give the drone to a mission (raises the conflicts of ``check_assignable``)."""
        now = self._now()
        drone = check_assignable(
            drone_id,
            self.drones.get(drone_id),
            mission_id,
            now_ms=now,
            drone_timeout_ms=self.settings.drone_timeout_ms,
        )
        if drone.mission_id == mission_id:
            return []
        drone.mission_id, drone.mission_end_requested = mission_id, False
        drone.revision += 1
        events: list[Event] = [MissionChanged(drone_id, now, None, mission_id)]
        self._log(events, drone, now, LogLevel.INFO, f"Assigned to mission {mission_id}")
        return events

    def release_mission(self, drone_id: str, mission_id: str) -> list[Event]:
        """The mission revoked the drone or ended; it is free again."""
        now = self._now()
        drone = check_release(drone_id, self.drones.get(drone_id), mission_id)
        drone.mission_id, drone.mission_end_requested = None, False
        drone.revision += 1
        events: list[Event] = [MissionChanged(drone_id, now, mission_id, None)]
        self._log(events, drone, now, LogLevel.INFO, f"Revoked from mission {mission_id}")
        return events

    def forget(self, drone_id: str, source: CommandSource) -> list[Event]:
        """Remove a silent drone no mission holds (raises the conflicts of ``check_forgettable``):
        decommissioned and test drones leave the fleet list and free their place under
        ``max_drones``. The event log keeps its lines, the last of them naming who forgot it."""
        now = self._now()
        drone = check_forgettable(drone_id, self.drones.get(drone_id))
        events: list[Event] = []
        self._log(events, drone, now, LogLevel.INFO, f"Forgotten (by {source})", source=source)
        events.append(DroneForgotten(drone_id, now, source))
        del self.drones[drone_id]
        self._sent.pop(drone_id, None)
        return events

    def tick(self, now: int | None = None) -> list[Event]:
        """The scheduled monitors: drones silent for longer than the drone timeout
        become ``unknown``; sensors silent for longer than their type's timeout are removed."""
        now = self._now() if now is None else now
        events: list[Event] = []
        timeout = self.settings.drone_timeout_ms
        for drone in self.drones.values():
            last = drone.last_message_ms
            if not drone.timed_out and last is not None and now - last > timeout:
                drone.timed_out = True
                drone.revision += 1
                self._log(events, drone, now, LogLevel.WARN, text.TIMED_OUT)
                self._refresh_state(drone, now, events)
                self._request_mission_end(
                    drone, now, MissionEndCause.TIMEOUT, f"no message for {(now - last) / 1000:.1f}s", events
                )
            for sensor_type, reading in list(drone.sensors.items()):
                limit = self.settings.sensor_timeout_ms(sensor_type)
                silent = now - reading.last_seen_ms
                if limit and silent > limit:
                    del drone.sensors[sensor_type]
                    drone.revision += 1
                    events.append(SensorLost(drone.drone_id, now, sensor_type, drone.mission_id))
                    self._log(
                        events, drone, now, LogLevel.WARN, text.describe_sensor_lost(sensor_type, silent)
                    )
        return events

    # -- internals -------------------------------------------------------------------------

    def _check_clock(self, msg: Mapping[str, Any], now: int) -> None:
        limit = self.settings.max_clock_skew_ms
        delta = msg["timestamp"] - now
        if limit and abs(delta) > limit:
            where = "ahead of" if delta > 0 else "behind"
            raise TimestampSkew(
                f"{msg['droneId']}: timestamp {msg['timestamp']} is {abs(delta) / 1000:.1f}s {where} "
                f"the ground clock (limit {limit / 1000:.1f}s)",
                drone_id=msg["droneId"],
                timestamp=msg["timestamp"],
                groundTime=now,
            )

    def _seen(self, drone_id: str, now: int, *, from_agent: bool) -> tuple[Drone, list[Event]]:
        """Find or register the drone; a message from the agent of a timed-out drone reconnects it."""
        events: list[Event] = []
        drone = self.drones.get(drone_id)
        if drone is None:
            if len(self.drones) >= self.settings.max_drones:
                raise FleetFull(
                    f"{drone_id}: not registered, the ground station already keeps "
                    f"{self.settings.max_drones} drones (FLEETDECK_MAX_DRONES)",
                    drone_id=drone_id,
                )
            drone = self.drones[drone_id] = Drone(drone_id, registered_ms=now)
            drone.revision += 1
            events.append(Registered(drone_id, now))
            self._log(events, drone, now, LogLevel.INFO, text.REGISTERED)
        elif from_agent and drone.timed_out:
            silent = now - (drone.last_message_ms if drone.last_message_ms is not None else now)
            drone.timed_out = False
            # What the drone did while silent is unknown: its statuses may be lost. The telemetry
            # rules of derive_state still show a drone busy with a takeoff, landing or return.
            drone.current_command = drone.queued_command = None
            drone.revision += 1
            events.append(Reconnected(drone_id, now, silent))
            self._log(events, drone, now, LogLevel.INFO, text.describe_reconnection(silent))
        if from_agent:
            drone.last_message_ms = now
        return drone, events

    def _update_health(self, drone: Drone, failures: list[str], now: int, events: list[Event]) -> None:
        if failures:
            if drone.add_error(ErrorCode.HEALTH_CHECK_FAILED):
                drone.revision += 1
                self._log(events, drone, now, LogLevel.ERROR, text.describe_health_failure(failures))
        elif drone.remove_error(ErrorCode.HEALTH_CHECK_FAILED):
            drone.revision += 1
            self._log(events, drone, now, LogLevel.INFO, text.HEALTH_CHECK_PASSED)

    def _battery_level(self, current: BatteryLevel, fraction: float) -> BatteryLevel:
        """Worse levels apply at once; better ones only past the threshold plus the hysteresis."""
        critical, low = self.settings.battery_critical, self.settings.battery_low
        if fraction <= critical:
            return BatteryLevel.CRITICAL
        candidate = BatteryLevel.LOW if fraction <= low else BatteryLevel.OK
        if _RANK[candidate] >= _RANK[current]:
            return candidate
        if fraction > low + BATTERY_HYSTERESIS:
            return BatteryLevel.OK
        if fraction > critical + BATTERY_HYSTERESIS:
            return BatteryLevel.LOW
        return current

    def _update_battery(self, drone: Drone, msg: Mapping[str, Any], now: int, events: list[Event]) -> None:
        fraction = msg["battery"]["remaining_percent"]
        if fraction is None:  # the flight controller does not estimate it: keep what we knew
            return
        level = self._battery_level(drone.battery_level, fraction)
        if level is drone.battery_level:
            return
        drone.battery_level = level
        drone.revision += 1
        if level is BatteryLevel.CRITICAL:
            drone.add_error(ErrorCode.CRITICAL_BATTERY)
            drone.remove_warning(WarningCode.LOW_BATTERY)
            self._log(events, drone, now, LogLevel.ERROR, text.describe_battery("critical_battery", fraction))
            if self._should_return(drone, msg):
                assert drone.mission_id is not None
                events.append(CriticalBatteryReturn(drone.drone_id, now, drone.mission_id, fraction))
        elif level is BatteryLevel.LOW:
            drone.remove_error(ErrorCode.CRITICAL_BATTERY)
            drone.add_warning(WarningCode.LOW_BATTERY)
            self._log(events, drone, now, LogLevel.WARN, text.describe_battery("low_battery", fraction))
        else:
            drone.remove_error(ErrorCode.CRITICAL_BATTERY)
            drone.remove_warning(WarningCode.LOW_BATTERY)
            self._log(
                events, drone, now, LogLevel.INFO, f"Battery level recovered ({round(fraction * 100)}%)"
            )

    def _should_return(self, drone: Drone, msg: Mapping[str, Any]) -> bool:
        """Send home a mission drone reaching critical battery in flight, unless it is already
        landing or returning (a return would only lengthen the flight)."""
        return (
            drone.mission_id is not None
            and self.settings.return_on_critical_battery
            and is_airborne(msg)
            and msg.get("landed_state") != "landing"
            and msg.get("flight_mode") not in ("return_to_launch", "land")
        )

    def _apply_command_status(
        self, drone: Drone, msg: Mapping[str, Any], now: int, events: list[Event]
    ) -> None:
        cmd, state, cmd_id, reason = msg["command"], msg["state"], msg.get("cmdId"), msg.get("reason")
        # failure ("failed to start") and success (arm, cancel...) never concern the running
        # command unless the agent says so by cmdId: a failed second takeoff must not end the first.
        match = self._match(drone, cmd, cmd_id, by_name=state not in ("failure", "success"))
        sent = self._sent.get(drone.drone_id, {}).get(cmd_id, {}) if cmd_id is not None else {}
        params = {**sent, **(match.params if match else {}), **text.status_params(msg)}
        if state in ("start", "queued"):
            record = CommandRecord(cmd, cmd_id, state, text.describe_command(cmd, params), params, now)
            if state == "start":
                if match is not None and match is drone.queued_command:
                    drone.queued_command = None
                drone.current_command = record
            else:
                drone.queued_command = record
            drone.revision += 1
        elif match is not None:
            if match is drone.current_command:
                drone.current_command = None
            else:
                drone.queued_command = None
            drone.revision += 1
        terminal = state in TERMINAL_COMMAND_STATES
        if terminal and cmd_id is not None:
            self._sent.get(drone.drone_id, {}).pop(cmd_id, None)
        level, line = text.describe_command_status(state, cmd, params, reason)
        events.append(
            CommandUpdate(
                drone.drone_id,
                now,
                cmd,
                cmd_id,
                state,
                text.describe_command(cmd, params),
                reason,
                terminal,
                dict(params),
            )
        )
        self._log(events, drone, now, level, line)
        if state == "failure":
            self._request_mission_end(drone, now, MissionEndCause.CMD_EXEC, line, events)

    @staticmethod
    def _match(drone: Drone, cmd: str, cmd_id: str | None, *, by_name: bool) -> CommandRecord | None:
        """The started or queued command a status is about: by cmdId when both sides have one,
        else (agents that do not echo cmdId) by command name."""
        records = [r for r in (drone.current_command, drone.queued_command) if r is not None]
        if cmd_id is not None:
            for record in records:
                if record.cmd_id == cmd_id:
                    return record
        if by_name:
            for record in records:
                if record.cmd == cmd and (cmd_id is None or record.cmd_id is None):
                    return record
        return None

    def _apply_system_status(
        self, drone: Drone, msg: Mapping[str, Any], now: int, events: list[Event]
    ) -> None:
        component, state = msg["component"], msg["state"]
        level, line = text.describe_system_status(component, state, msg.get("action"))
        self._log(events, drone, now, level, line)
        if component != "system":
            return
        changed = False
        if state == "connect":
            changed = drone.remove_warning(WarningCode.FLIGHT_CONTROLLER_DISCONNECTED)
        elif state == "disconnect":
            changed = drone.add_warning(WarningCode.FLIGHT_CONTROLLER_DISCONNECTED)
        elif state in ("start_manual", "stop_manual"):
            drone.manual = state == "start_manual"
            if drone.manual:  # the pilot took over: whatever the drone was doing is over
                drone.current_command = drone.queued_command = None
            changed = True
        elif state == "stop_offboard":
            current = drone.current_command
            if current is not None and current.cmd in schemas.OFFBOARD_COMMANDS:
                drone.current_command, changed = None, True
        elif state == "return":
            self._request_mission_end(drone, now, MissionEndCause.RETURN, line, events)
        elif state == "link_loss" and msg.get("action") in ("return", "land"):
            self._request_mission_end(drone, now, MissionEndCause.LINK_LOSS, line, events)
        if changed:
            drone.revision += 1

    def _refresh_state(self, drone: Drone, now: int, events: list[Event]) -> None:
        new = derive_state(drone)
        if new is drone.state:
            return
        old, drone.state = drone.state, new
        drone.revision += 1
        events.append(StateChanged(drone.drone_id, now, old, new))
        if new is DroneState.ERROR:
            errors = ", ".join(text.ALERT_TEXT[e].lower() for e in drone.errors)
            self._request_mission_end(drone, now, MissionEndCause.DRONE_ERROR, errors, events)
        elif new is DroneState.MANUAL:
            self._request_mission_end(drone, now, MissionEndCause.MANUAL, "manual mode activated", events)

    @staticmethod
    def _request_mission_end(
        drone: Drone, now: int, cause: MissionEndCause, detail: str, events: list[Event]
    ) -> None:
        """Ask once per assignment: later causes add nothing the mission side can act on."""
        if drone.mission_id is None or drone.mission_end_requested:
            return
        drone.mission_end_requested = True
        drone.revision += 1
        events.append(MissionEndRequested(drone.drone_id, now, drone.mission_id, cause, detail))

    @staticmethod
    def _log(
        events: list[Event],
        drone: Drone,
        now: int,
        level: LogLevel,
        line: str,
        *,
        source: CommandSource | None = None,
    ) -> None:
        events.append(LogLine(drone.drone_id, now, level, line, source))
