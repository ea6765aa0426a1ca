"""Default weights Q, R by Bryson's rule: each term of the cost is 1 at its largest acceptable value.

* joint error: the largest joint error that keeps the payload frame within its tolerances,
  e_q_i = delta / lever_i (rad), lever_i the largest |d p / d q_i| along the task (m per rad:
  the distance from joint i's axis to the frame, or 1 for a prismatic joint). When the task holds
  or prescribes the frame's orientation (``angle_tol`` given), the angular rows of the Jacobian
  count too: e_q_i = min(delta / lever_i, angle_tol / angular_lever_i), angular_lever_i the
  largest |d omega / d qdot_i| along the task (1 for a revolute joint, 0 for a prismatic one).
  Without it a joint that only turns the tool (lever ~0, floored at 1 mm) gets a weight near
  zero and its angle drifts;
* joint-rate error: not weighted by default (``settle_time=None``), which lets LQR pick a
  well-damped rate gain; with a ``settle_time`` (s), e_v = e_q / settle_time;
* torque: the motor's stall torque U_s (N m).

Q = diag(1/e_q^2, 1/e_v^2) and R = diag(1/U_s^2), each multiplied by the user's ``q_scale`` and
``r_scale``.
"""

from __future__ import annotations

import numpy as np

from ..model.robot import Robot
from ..task.ik import DesiredTrajectory

LEVER_FLOOR = 1e-3  # m: a joint whose axis passes through the frame still gets a finite e_q
ORIENTATION_TOLERANCE = 0.15  # rad: default angle_tol of a held orientation (models/urdf/README.md)


def holds_orientation(desired: DesiredTrajectory) -> bool:
    """The task fixes the frame's orientation (held or prescribed: all six task rows)."""
    return len(desired.info.get("task_rows", ())) == 6


def jacobian_levers(robot: Robot, desired: DesiredTrajectory,
                    samples: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """Largest norms along the task of each controlled joint's Jacobian column: linear rows
    (m per rad, floored at LEVER_FLOOR) and angular rows (rad per rad)."""
    ks = np.linspace(0, len(desired.t) - 1, samples).astype(int)
    data = robot.model.createData()
    columns = [robot.frame_jacobian(desired.q[k], data=data)[:, robot.ic] for k in ks]
    linear = np.max([np.linalg.norm(J[:3], axis=0) for J in columns], axis=0)
    angular = np.max([np.linalg.norm(J[3:], axis=0) for J in columns], axis=0)
    return np.maximum(linear, LEVER_FLOOR), angular


def levers(robot: Robot, desired: DesiredTrajectory, samples: int = 50) -> np.ndarray:
    """Largest |d p / d q_i| along the task, per controlled joint (m per rad, or 1 if prismatic)."""
    return jacobian_levers(robot, desired, samples)[0]


def joint_tolerances(robot: Robot, desired: DesiredTrajectory, delta: float,
                     angle_tol: float | None = None) -> np.ndarray:
    """e_q (rad, or m for a prismatic joint) per controlled joint (see the module docstring)."""
    linear, angular = jacobian_levers(robot, desired)
    e_q = delta / linear
    if angle_tol is not None:
        with np.errstate(divide="ignore"):
            e_q = np.minimum(e_q, np.where(angular > 0, angle_tol / angular, np.inf))
    return e_q


def bryson(robot: Robot, desired: DesiredTrajectory, delta: float, settle_time: float | None = None,
           q_scale: float = 1.0, r_scale: float = 1.0,
           angle_tol: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Q (2nc x 2nc) and R (nc x nc) by Bryson's rule (see the module docstring).

    ``angle_tol`` (rad): the orientation tolerance of a task that holds or prescribes the frame's
    orientation; None weighs the joint errors by the position tolerance ``delta`` (m) alone.
    """
    e_q = joint_tolerances(robot, desired, delta, angle_tol)
    rate_weight = np.zeros_like(e_q) if settle_time is None else (settle_time / e_q) ** 2
    Q = q_scale * np.diag(np.concatenate([1 / e_q**2, rate_weight]))
    R = r_scale * np.diag(1 / robot.motors.torque_scale**2)
    return Q, R
