"""Fleet launcher (docs/agent.md): one simulator for every vehicle, one agent per drone, optional
sensors; ``python -m agent.launch``."""
