"""``manage.py fleet_bridge``: run the ground's ROS 2 bridge until SIGINT/SIGTERM."""

from __future__ import annotations

from typing import Any

from django.core.management.base import BaseCommand, CommandError

from agent.ros_env import apply_defaults


class Command(BaseCommand):
    help = "Run the fleet bridge: ROS 2 telemetry/status/sensors in, commands out, state in Redis."

    def handle(self, *args: Any, **options: Any) -> None:
        apply_defaults()  # before rclpy initialises: keep DDS discovery on this host by default
        from fleet.bridge.config import BridgeConfig
        from fleet.bridge.service import Bridge, BridgeFailed, BridgeStartError

        bridge = Bridge(BridgeConfig.load())
        try:
            bridge.run()
        except (BridgeStartError, BridgeFailed) as exc:
            raise CommandError(str(exc)) from None
