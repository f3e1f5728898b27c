"""The engine that runs one mission: its interface (``api``), the causes, the supervisor."""
