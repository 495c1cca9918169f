"""Simulation: plume models, vehicle dynamics and the mock autopilot."""
