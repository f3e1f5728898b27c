"""The drones' REST API (docs/api.md): thin DRF views over the fleet client."""
