"""Controllers: turn a SensorFrame and a VehicleState into a Command."""
