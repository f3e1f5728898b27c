"""User roles of Fleetdeck (viewer, operator, admin) as Django groups, and the operator bootstrap."""
