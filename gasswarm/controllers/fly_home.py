"""FlyHome: back to the launch spot, as an ordinary controller (flight.on_source rtl).

The bridge flies it through the same guidance loop and safety envelope as a seek, so on its way
home the vehicle is a peer the others slide past: the autopilot's own RTL knows nothing of the
swarm (on the mock it flew the finder back through the queue behind it, 1.5 m from a vehicle
waiting at its stand-off). Its sensors are not needed: the frame may be None.
"""

from __future__ import annotations

import numpy as np

from gasswarm.controllers.base import Controller
from gasswarm.core.command import Command

ARRIVE_HOME_M = 0.5  # this close to the launch spot it is home (and lands)


class FlyHome(Controller):
    """Towards `home_ne_m` at `speed_mps`, slowing into the spot at `gain_per_s` x distance;
    done (outcome "home") within `arrive_m`."""

    def __init__(self, home_ne_m, speed_mps: float, gain_per_s: float, arrive_m: float = ARRIVE_HOME_M) -> None:
        self.home_ne_m = np.asarray(home_ne_m, dtype=float)[:2]
        if not (speed_mps > 0 and gain_per_s > 0 and arrive_m > 0 and np.all(np.isfinite(self.home_ne_m))):
            raise ValueError(f"need a finite home, speed_mps, gain_per_s and arrive_m > 0, got {self.home_ne_m}, "
                             f"{speed_mps}, {gain_per_s}, {arrive_m}")
        self.speed_mps, self.gain_per_s, self.arrive_m = speed_mps, gain_per_s, arrive_m

    def decide(self, frame, state) -> Command:
        to_home = self.home_ne_m - np.asarray(state.pos_ne_m, dtype=float)
        dist = float(np.hypot(*to_home))
        if dist <= self.arrive_m:
            return Command.stop("home", done=True, outcome="home")
        v = to_home / dist * min(self.speed_mps, self.gain_per_s * dist)
        return Command(vel_ne_mps=(float(v[0]), float(v[1])), reason=f"home in {dist:.1f} m")
