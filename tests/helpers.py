"""Small builders shared by the unit tests."""

import numpy as np

from gasswarm.core.vehicle_state import VehicleState


def state_at(north: float, east: float, yaw_rad: float = 0.0, alt_m: float = 5.0) -> VehicleState:
    return VehicleState(time_s=0.0, pos_ned_m=np.array([north, east, -alt_m]), vel_ned_mps=np.zeros(3),
                        alt_rel_m=alt_m, yaw_rad=yaw_rad, armed=True, mode="GUIDED")
