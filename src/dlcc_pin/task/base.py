"""Prescribed motion of a differential-drive base: point F on a path, heading from eq. 31.

The driving-wheel axle midpoint sits L0 behind F along the heading theta_0. Rolling without side
slip (paper eq. 31) is  xdot_f sin(theta_0) - ydot_f cos(theta_0) + L0 thetadot_0 = 0.
"""

from __future__ import annotations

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


def base_motion(path: PiecewisePath, t: np.ndarray, L0: float, theta0: float = 0.0) -> BaseMotion:
    """Follow ``path`` (2-D, point F) at times ``t`` (s) with the heading integrated from eq. 31.

    Args:
        path: the path of F in the floor plane (m).
        t: sample times (s), increasing, from 0.
        L0: distance from F back to the driving-wheel axle (m), > 0.
        theta0: heading at t = 0 (rad).
    """
    if not L0 > 0:
        raise TaskError(f"L0 must be positive for eq. 31, got {L0} m")
    if path.points.shape[1] != 2:
        raise TaskError(f"a base path is planar (x, y); got {path.points.shape[1]} coordinates")
    if t[-1] > path.duration + 1e-9:
        raise TaskError(f"the base path lasts {path.duration} s, the task {t[-1]} s")

    from scipy.integrate import solve_ivp  # 0.3 s to import: only the wheeled base pays it

    def rhs(time, theta):
        return heading_rate(theta, path(time)[1][0], L0)

    sol = solve_ivp(rhs, (t[0], t[-1]), [theta0], method="DOP853", t_eval=t, rtol=1e-12, atol=1e-12,
                    max_step=min(path.durations) / 50)
    theta = sol.y[0]
    xy, xy_dot, xy_ddot = path(t)
    theta_dot = heading_rate(theta, xy_dot, L0)
    theta_ddot = -(xy_ddot[:, 0] * np.sin(theta) - xy_ddot[:, 1] * np.cos(theta)
                   + theta_dot * (xy_dot[:, 0] * np.cos(theta) + xy_dot[:, 1] * np.sin(theta))) / L0
    return BaseMotion(t, np.column_stack([xy, theta]), np.column_stack([xy_dot, theta_dot]),
                      np.column_stack([xy_ddot, theta_ddot]))
