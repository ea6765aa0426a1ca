"""Prescribed motion of a differential-drive base: point F on a path, heading from eq. 31.

The driving-wheel axle midpoint sits L0 behind F along the heading theta_0. Rolling without side
slip (paper eq. 31) is  xdot_f sin(theta_0) - ydot_f cos(theta_0) + L0 thetadot_0 = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import TaskError
from .trajectory import PiecewisePath


@dataclass(frozen=True)
class BaseMotion:
    """Base coordinates [x_f, y_f, theta_0] with their first and second time derivatives.

    Attributes:
        t: (N,) s.  q, v, a: (N, 3) in m, rad and their rates.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray

    def constraint_residual(self, L0: float) -> np.ndarray:
        """Left-hand side of eq. 31 at every sample (m/s); zero for rolling without slip."""
        th = self.q[:, 2]
        return self.v[:, 0] * np.sin(th) - self.v[:, 1] * np.cos(th) + L0 * self.v[:, 2]


def heading_rate(theta, xy_dot, L0: float):
    """thetadot_0 from eq. 31."""
    return -(xy_dot[..., 0] * np.sin(theta) - xy_dot[..., 1] * np.cos(theta)) / L0


HEADING_STEP = 5e-4  # s: the largest RK4 step of the heading's integration


def base_motion(path: PiecewisePath, t: np.ndarray, L0: float, theta0: float = 0.0,
                hold: float = 0.0) -> BaseMotion:
    """Follow ``path`` (2-D, point F) at times ``t`` (s) with the heading integrated from eq. 31.

    Args:
        path: the path of F in the floor plane (m).
        t: sample times (s), increasing, from 0.
        L0: distance from F back to the driving-wheel axle (m), > 0.
        theta0: heading at t = 0 (rad).
        hold: time (s) the base rests at the path's end after it (the task's hold).
    """
    if not L0 > 0:
        raise TaskError(f"L0 must be positive for eq. 31, got {L0} m")
    if path.points.shape[1] != 2:
        raise TaskError(f"a base path is planar (x, y); got {path.points.shape[1]} coordinates")
    if t[-1] > path.duration + hold + 1e-9:
        raise TaskError(f"the base path lasts {path.duration} s, the task {t[-1] - hold} s")

    theta = _heading(path, t, L0, theta0, min(HEADING_STEP, min(path.durations) / 50))
    xy, xy_dot, xy_ddot = path(t)
    theta_dot = heading_rate(theta, xy_dot, L0)
    theta_ddot = -(xy_ddot[:, 0] * np.sin(theta) - xy_ddot[:, 1] * np.cos(theta)
                   + theta_dot * (xy_dot[:, 0] * np.cos(theta) + xy_dot[:, 1] * np.sin(theta))) / L0
    return BaseMotion(t, np.column_stack([xy, theta]), np.column_stack([xy_dot, theta_dot]),
                      np.column_stack([xy_ddot, theta_ddot]))


def _heading(path: PiecewisePath, t: np.ndarray, L0: float, theta0: float,
             largest_step: float) -> np.ndarray:
    """theta_0 at ``t``: eq. 31 integrated by RK4, each sample interval cut into equal steps of
    at most ``largest_step`` s; the path's rates at every step's ends and middle are evaluated
    at once (RK4's error at 0.5 ms on a smooth path: ~1e-13 rad)."""
    m = max(1, math.ceil(np.diff(t).max() / largest_step))
    grid = np.append((t[:-1, None] + np.diff(t)[:, None] * np.arange(2 * m) / (2 * m)).ravel(),
                     t[-1])  # ends and middles of every step
    rates = path(grid)[1]
    xs, ys, hs = rates[:, 0].tolist(), rates[:, 1].tolist(), np.diff(grid[::2]).tolist()

    def rate(theta: float, n: int) -> float:  # heading_rate at grid point n, on Python floats
        return (ys[n] * math.cos(theta) - xs[n] * math.sin(theta)) / L0

    theta, out = theta0, [theta0]
    for n, h in enumerate(hs):  # step n: its start, middle and end are grid points 2n .. 2n + 2
        k1 = rate(theta, 2 * n)
        k2 = rate(theta + 0.5 * h * k1, 2 * n + 1)
        k3 = rate(theta + 0.5 * h * k2, 2 * n + 1)
        k4 = rate(theta + h * k3, 2 * n + 2)
        theta += h * (k1 + 2 * k2 + 2 * k3 + k4) / 6
        out.append(theta)
    return np.array(out[::m])
