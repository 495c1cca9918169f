"""The live bridge: the runner and its mission phases, the one guidance loop, the safety envelope,
the vehicle links (MAVLink), the sensor arrays, the ground-station relay and the run outputs."""
