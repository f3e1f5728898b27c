"""The drones' REST API (issue 3 §2, seed Tables 4.9-4.12): thin DRF views over the fleet client."""
