"""The gas-sensor hardware boundary: the SensorArray interface, and its simulated and CAN backends."""
