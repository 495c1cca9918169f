"""SimulatedSensorArray: samples a plume model at each sensor's position on the vehicle."""

from __future__ import annotations

import numpy as np

from gasswarm.sensors.sensor_array import SensorArray
from gasswarm.core.sensor_frame import SensorGeometry
from gasswarm.core.vehicle_state import VehicleState
from gasswarm.fields.mox_sensor import MoxSensorModel
from gasswarm.fields.plumes import PlumeModel


class SimulatedSensorArray(SensorArray):
    """Sensors at `geometry` on a vehicle whose pose comes from telemetry, reading `plume` at the
    vehicle's height above home, through optional sensor `dynamics` (e.g. a MOX lag), plus
    additive Gaussian noise N(0, noise_sigma) from a seeded RNG. An anemometer on the vehicle
    reads the plume's wind where the vehicle is (frame.wind_ne_mps), plus N(0,
    anemometer_sigma_mps) per component, for a plume that has a wind."""

    def __init__(self, geometry: SensorGeometry, plume: PlumeModel, noise_sigma: float = 0.0,
                 rng: np.random.Generator | None = None, dynamics: MoxSensorModel | None = None,
                 anemometer_sigma_mps: float = 0.0) -> None:
        super().__init__(geometry)
        if noise_sigma < 0:
            raise ValueError(f"noise_sigma must be >= 0, got {noise_sigma}")
        self.plume = plume
        self.noise_sigma = float(noise_sigma)
        self.rng = rng if rng is not None else np.random.default_rng()
        self.dynamics = dynamics
        self.anemometer_sigma_mps = float(anemometer_sigma_mps)
        self._last_time_s: float | None = None

    def _sample(self, state: VehicleState, time_s: float):
        values = self.plume.sample_on_vehicle(self.geometry.positions_body_m, state.pos_ne_m, state.yaw_rad,
                                              state.alt_rel_m, time_s)
        if self.dynamics is not None:
            dt = 0.0 if self._last_time_s is None else max(time_s - self._last_time_s, 0.0)
            values = self.dynamics.update(values, dt)
        self._last_time_s = time_s
        if self.noise_sigma > 0:
            values = values + self.rng.normal(0.0, self.noise_sigma, size=values.shape)
        valid = np.full(values.shape, state.has_position, dtype=bool)
        wind = self.plume.wind_at_point(state.pos_ne_m[:2]) if state.has_position else None
        if wind is None:
            return values, valid
        if self.anemometer_sigma_mps > 0:
            wind = wind + self.rng.normal(0.0, self.anemometer_sigma_mps, size=2)
        return values, valid, {"wind_ne_mps": wind}
