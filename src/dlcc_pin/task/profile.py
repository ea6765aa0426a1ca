"""A timing law given by its speed along the path: what a time-optimal parametrization returns.

The law is the path speed ds/dt at fractions s_0 = 0 < s_1 < ... < s_N = 1 of the path, with a
constant path acceleration between two of them (so the squared speed is linear in s there:
x_{i+1} = x_i + 2 (s_{i+1} - s_i) u_i with x = (ds/dt)^2 and u = d2s/dt2, the form in which a
reachability-based time-optimal parametrization (TOPP-RA) states it). Only the speeds' shape
counts: the law is scaled so that it covers the path in tau in [0, 1], and the task's duration
then sets the time, as for the quintic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import TaskError


@dataclass(frozen=True)
class SpeedProfile:
    """The timing law of the path speeds ``speeds`` (any unit) at the path fractions
    ``fractions`` (from 0 to 1, increasing); see the module docstring.

    Attributes (derived): ``times``, the normalized time at each fraction (0 to 1); ``rates``
    and ``accelerations``, ds/dtau at each fraction and d2s/dtau2 on each interval.
    """

    fractions: np.ndarray
    speeds: np.ndarray
    name = "profile"

    def __post_init__(self):
        s = np.asarray(self.fractions, float).ravel()
        y = np.asarray(self.speeds, float).ravel()
        if len(s) < 2 or s.shape != y.shape or not (np.isfinite(s).all() and np.isfinite(y).all()):
            raise TaskError("a speed profile needs two or more [fraction, speed] pairs of finite "
                            f"numbers, got {len(s)} fractions and {len(y)} speeds")
        if abs(s[0]) > 1e-12 or abs(s[-1] - 1) > 1e-12 or not (np.diff(s) > 0).all():
            raise TaskError("a speed profile's path fractions must rise from 0 to 1, got "
                            f"{s[0]:g} ... {s[-1]:g}" + ("" if (np.diff(s) > 0).all()
                                                         else " (not increasing)"))
        if (y < 0).any():
            raise TaskError(f"a speed profile's speeds must be >= 0, got {y.min():g} at path "
                            f"fraction {s[np.argmin(y)]:g}")
        stuck = (y[:-1] == 0) & (y[1:] == 0)
        if stuck.any():
            i = int(np.argmax(stuck))
            raise TaskError(f"a speed profile cannot stop between path fractions {s[i]:g} and "
                            f"{s[i + 1]:g} (both speeds 0): it would never get on")
        s[0], s[-1] = 0.0, 1.0
        dt = 2 * np.diff(s) / (y[:-1] + y[1:])
        total = dt.sum()
        object.__setattr__(self, "fractions", s)
        object.__setattr__(self, "speeds", y)
        object.__setattr__(self, "times", np.r_[0.0, np.cumsum(dt)] / total)
        object.__setattr__(self, "rates", y * total)
        object.__setattr__(self, "accelerations",
                           np.diff(y**2) / (2 * np.diff(s)) * total**2)

    @classmethod
    def of(cls, points) -> SpeedProfile:
        """From [[fraction, speed], ...] (a case file's ``task.profile``)."""
        p = np.asarray(points, float)
        if p.ndim != 2 or p.shape[1] != 2:
            raise TaskError(f"task.profile lists [path fraction, speed] pairs, got shape {p.shape}")
        return cls(p[:, 0], p[:, 1])

    @classmethod
    def uniform(cls) -> SpeedProfile:
        """Constant speed: s = tau."""
        return cls(np.array([0.0, 1.0]), np.array([1.0, 1.0]))

    def points(self) -> list[list[float]]:
        """[[fraction, speed], ...] with the speeds as ds/dtau (a case file's ``task.profile``)."""
        return np.column_stack([self.fractions, self.rates]).tolist()

    def __call__(self, tau) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """s, ds/dtau, d2s/dtau2 for tau in [0, 1]; at rest outside it (s clipped, no rates)."""
        tau = np.asarray(tau, float)
        t = np.clip(tau, 0.0, 1.0)
        k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2)
        h = t - self.times[k]
        y, u = self.rates[k], self.accelerations[k]
        s = np.minimum(self.fractions[k] + y * h + u * h**2 / 2, self.fractions[k + 1])
        inside = (tau >= 0) & (tau <= 1)
        return s, np.where(inside, y + u * h, 0.0), np.where(inside, u, 0.0)
