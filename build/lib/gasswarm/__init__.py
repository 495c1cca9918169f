"""gasswarm: a hardware-in-the-loop bridge between gas-sensing drone swarms and MAVLink autopilots."""

__version__ = "0.1.0"
