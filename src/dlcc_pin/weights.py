"""Default weights Q, R by Bryson's rule: each term of the cost is 1 at its largest acceptable value.

* joint error: the tracking tolerance delta seen from the payload frame, delta / lever_i (rad),
  lever_i the largest distance along the task from joint i's axis to the payload frame (m);
* joint-rate error: not weighted by default (``settle_time=None``), which lets LQR pick a
  well-damped rate gain; with a ``settle_time`` (s), e_v = e_q / settle_time;
* torque: the motor's stall torque U_s (N m).

Q = diag(1/e_q^2, 1/e_v^2) and R = diag(1/U_s^2), each multiplied by the user's ``q_scale`` and
``r_scale``.
"""

from __future__ import annotations

import numpy as np

from .ik import DesiredTrajectory
from .robot import Robot


def levers(robot: Robot, desired: DesiredTrajectory, samples: int = 50) -> np.ndarray:
    """Largest |d p / d q_i| along the task, per controlled joint (m per rad, or 1 if prismatic)."""
    ks = np.linspace(0, len(desired.t) - 1, samples).astype(int)
    data = robot.model.createData()
    norms = [np.linalg.norm(robot.frame_jacobian(desired.q[k], data=data)[:3][:, robot.ic], axis=0)
             for k in ks]
    return np.maximum(np.max(norms, axis=0), 1e-3)


def bryson(robot: Robot, desired: DesiredTrajectory, delta: float, settle_time: float | None = None,
           q_scale: float = 1.0, r_scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Q (2nc x 2nc) and R (nc x nc) by Bryson's rule (see the module docstring)."""
    e_q = delta / levers(robot, desired)
    rate_weight = np.zeros_like(e_q) if settle_time is None else (settle_time / e_q) ** 2
    Q = q_scale * np.diag(np.concatenate([1 / e_q**2, rate_weight]))
    R = r_scale * np.diag(1 / robot.motors.stall_torque**2)
    return Q, R
