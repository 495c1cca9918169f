"""VelocityBias: how far an autopilot's velocity estimate is off the ground track its own
positions draw, horizontally.

A velocity setpoint is flown against the autopilot's velocity estimate. PX4 SIH's estimate
disagrees with the derivative of its own positions (GLOBAL_POSITION_INT and LOCAL_POSITION_NED
alike, no time offset between them) by 0.29 m/s rms, wandering over seconds: told to hold
still it crept 0.22 m/s, and a vehicle pushed away from a landed one at 0.5 m/s still closed
on it. ArduCopter's agree to 0.03 m/s. The bias is the position track's velocity over
`window_s` less the mean reported velocity over the same reports, low-passed with `tau_s`; the
link subtracts it from each setpoint so that the vehicle flies the ground velocity asked of it.
Offline on one PX4 SIH flight, the next second's error fell from 0.29 to 0.21 m/s rms (tau 1 s;
0.25 at 3 s).
"""

from __future__ import annotations

from collections import deque

import numpy as np


class VelocityBias:
    def __init__(self, window_s: float = 1.0, tau_s: float = 1.0, max_mps: float = 1.0) -> None:
        self.window_s, self.tau_s, self.max_mps = window_s, tau_s, max_mps
        self._reports: deque = deque()  # (boot_s, pos_ne_m, vel_ne_mps)
        self._last_s: float | None = None
        self.bias_ne_mps = np.zeros(2)
        self.rejected = 0  # windows taken for a jump of the position, not a bias

    def update(self, boot_s: float, pos_ne_m: np.ndarray, vel_ne_mps: np.ndarray) -> None:
        """One position report: its boot time (s), position and reported velocity (NE)."""
        r = self._reports
        if r and not 0.0 < boot_s - r[-1][0] < self.window_s:  # a reboot, a gap, a repeat: start over
            if boot_s == r[-1][0]:
                return
            r.clear()
            self._last_s = None
        r.append((boot_s, np.asarray(pos_ne_m, dtype=float)[:2].copy(), np.asarray(vel_ne_mps, dtype=float)[:2].copy()))
        while boot_s - r[0][0] > self.window_s:
            r.popleft()
        span = boot_s - r[0][0]
        if span < 0.5 * self.window_s:
            return
        track = (r[-1][1] - r[0][1]) / span
        reported = np.mean([v for _, _, v in r], axis=0)
        raw = track - reported
        if float(np.hypot(*raw)) > self.max_mps:  # an estimator reset moved the position: not a bias
            self.rejected += 1
            return
        dt = boot_s - (self._last_s if self._last_s is not None else boot_s)
        self._last_s = boot_s
        self.bias_ne_mps = self.bias_ne_mps + (raw - self.bias_ne_mps) * min(dt / self.tau_s, 1.0)
