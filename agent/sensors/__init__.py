"""Simulated sensors that run beside a drone's agent and publish readings on the sensor topic."""
