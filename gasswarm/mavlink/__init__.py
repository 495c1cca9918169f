"""MAVLink facts shared by the bridge's link and the mock autopilot: the pymavlink dialect and
the ArduPilot / PX4 differences. Imports only gasswarm.core."""
