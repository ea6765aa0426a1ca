"""The paper's two cases: robot, task and constraints (values and reasons in models/urdf/README.md)."""

from __future__ import annotations

import numpy as np

from .base import base_motion
from .ik import DesiredTrajectory, Task, desired_trajectory, solve_position
from .robot import Robot, load_robot
from .trajectory import line, square, time_grid, waypoints

SIXR_P0, SIXR_PF, SIXR_DURATION, SIXR_DELTA = (0.55, -0.1, 0.5), (0.1, -0.3, 0.22), 10.0, 0.022
# Elbow-up seed with the wrist in the arm's plane (theta_5 = -90 deg, theta_6 = 0).
SIXR_SEED = np.array([-0.2, -0.5, 1.0, 0.0, -np.pi / 2, 0.0])
MOBILE_DURATION, MOBILE_DELTA, MOBILE_SIDE = 12.0, 0.02, 1.0
# Upper-left corner of the square (m): puts the arm's relative path 0.5 m from F (see README).
MOBILE_UPPER_LEFT = (0.5 - 0.5 / np.sqrt(2), 0.5 + 0.5 / np.sqrt(2))
MOBILE_BASE_POINTS = ((0, 0), (1, 0), (2, 0), (1, 0), (0, 0))  # F at the square's corner times
MOBILE_SEED = np.array([0.5, 1.0])  # elbow on the positive side
MOBILE_L0 = 0.4


def sixr_robot(**options) -> Robot:
    return load_robot("sixr", **options)


def mobile_robot(**options) -> Robot:
    return load_robot("mobile_2link", prescribed=("x_f", "y_f", "theta_0"), **options)


def sixr_task(robot: Robot) -> Task:
    """Line P0 -> Pf in 10 s (quintic); the tool turns from its natural pose at P0 to that at Pf.

    The natural pose: elbow up, wrist in the arm's vertical plane (theta_5 = -90 deg,
    theta_6 = 0), found by a position solve of joints 1-4 from the seed.
    """
    arm = list(robot.controlled[:4])
    q0 = solve_position(robot, SIXR_P0, SIXR_SEED, arm)
    qf = solve_position(robot, SIXR_PF, q0, arm)
    R0, Rf = robot.frame_pose(q0).rotation, robot.frame_pose(qf).rotation
    return Task(line(SIXR_P0, SIXR_PF, SIXR_DURATION), orientation=(R0, Rf), seed=q0)


def mobile_task(t: np.ndarray) -> Task:
    """The 1 m square in 12 s, clockwise from its upper-left corner; F to (2, 0) and back."""
    base_path = waypoints(MOBILE_BASE_POINTS, [MOBILE_DURATION / 4] * 4)
    return Task(square(MOBILE_UPPER_LEFT, MOBILE_SIDE, MOBILE_DURATION),
                base=base_motion(base_path, t, MOBILE_L0), seed=MOBILE_SEED)


def sixr_desired(robot: Robot, dt: float) -> DesiredTrajectory:
    return desired_trajectory(robot, sixr_task(robot), time_grid(SIXR_DURATION, dt))


def mobile_desired(robot: Robot, dt: float) -> DesiredTrajectory:
    t = time_grid(MOBILE_DURATION, dt)
    return desired_trajectory(robot, mobile_task(t), t)
