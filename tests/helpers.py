"""Small builders shared by the unit tests."""

from pathlib import Path

import numpy as np
import yaml

from gasswarm.core.vehicle_state import VehicleState

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def demo_dict() -> dict:
    """configs/demo.yaml as the dict a user's YAML file would load to."""
    return yaml.safe_load((CONFIGS / "demo.yaml").read_text())


def state_at(north: float, east: float, yaw_rad: float = 0.0, alt_m: float = 5.0) -> VehicleState:
    return VehicleState(time_s=0.0, pos_ned_m=np.array([north, east, -alt_m]), vel_ned_mps=np.zeros(3),
                        alt_rel_m=alt_m, yaw_rad=yaw_rad, armed=True, mode="GUIDED")


def vector_sum_batches(monkeypatch) -> list[int]:
    """The size of every batch vector-sum decides from now on (VectorSumController.decide_rows)."""
    from gasswarm.controllers.vector_sum import VectorSumController

    batches: list[int] = []
    real = VectorSumController.decide_rows.__func__

    def counted(cls, controllers, obs, dt_s):
        batches.append(len(controllers))
        return real(cls, controllers, obs, dt_s)

    monkeypatch.setattr(VectorSumController, "decide_rows", classmethod(counted))
    return batches
