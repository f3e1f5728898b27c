"""Fleet launcher (seed §4.3.4): one simulator for every vehicle, one agent per drone, optional
sensors; ``python -m agent.launch``."""
