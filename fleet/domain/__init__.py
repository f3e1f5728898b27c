"""The ground's drone domain, framework-free: settings, drone records, the status updater, command
admission and the human text of everything. No Django, Redis or ROS here (see README.md)."""
