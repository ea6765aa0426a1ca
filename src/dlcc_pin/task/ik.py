"""Desired joint trajectory from a task: Newton pose solves and resolved rates (paper eq. 37).

At knots every KNOT_STRIDE samples the pose is solved by Newton's method from the previous knot
(so nothing drifts), then the joint rates follow from V = J qdot (eq. 37) and the accelerations
from Vdot = J qddot + Jdot qdot, all exact: no finite differences. Between the knots each joint
follows the quintic Hermite interpolant of the knots' q, v, a, checked against the task and the
singularity guard at each interval's middle sample; an interval that fails is solved at every
sample. A prescribed base enters through its own columns of J: J_c qdot_c = V - J_b qdot_b.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pinocchio as pin
from scipy.linalg import blas, lapack

from ..errors import TaskError
from ..model.robot import Robot
from ..rk4 import rk4_step
from .base import BaseMotion
from .trajectory import PiecewisePath

WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
# How a task with fewer coordinates than controlled joints chooses the self-motion:
# ``posture``: minimum-norm resolved acceleration plus a null-space pull back to the first pose
# (POSTURE_GAINS); ``least_acceleration``: minimum-norm resolved acceleration with the
# null-space motion only damped, so the posture drifts.
Redundancy = Literal["posture", "least_acceleration"]
REDUNDANCY_RULES = {
    "posture": "minimum-norm joint acceleration for the task, plus a null-space PD pull back to "
               "the first pose",
    "least_acceleration": "minimum-norm joint acceleration for the task; the null-space motion "
                          "is only damped (the posture may drift)"}


@dataclass(frozen=True)
class Task:
    """What the payload frame must do.

    Attributes:
        path: Cartesian path of the frame origin (2-D: x, y; 3-D: x, y, z), or a joint path when
            ``joint_space`` is set (one column per controlled joint).
        hold_orientation: keep the frame's initial orientation (3-D paths); the initial orientation
            comes from a position-only Newton solve from ``seed``.
        orientation: (R_start, R_end) world rotations; the frame turns from one to the other about
            a fixed axis with the path's timing law (overrides ``hold_orientation``).
        seed: controlled-joint angles (one per joint) guessing the first pose (picks the branch).
        base: prescribed base motion (a wheeled base), or None.
        joint_space: the path is in joint space.
        min_singular_value: smallest allowed singular value of the task Jacobian.
        hold: time (s) the path's end pose is held, at rest, after the path: the motion lasts
            ``path.duration + hold`` and every constraint applies to the hold too.
        redundancy: the rule that chooses the self-motion of an arm with more controlled joints
            than task coordinates (REDUNDANCY_RULES).
    """

    path: PiecewisePath
    hold_orientation: bool = True
    orientation: tuple[np.ndarray, np.ndarray] | None = None
    seed: np.ndarray | None = None
    base: BaseMotion | None = None
    joint_space: bool = False
    min_singular_value: float = 1e-3
    hold: float = 0.0
    redundancy: Redundancy = "posture"

    def __post_init__(self):
        if not (np.isfinite(self.min_singular_value) and self.min_singular_value >= 0):
            raise TaskError(f"min_singular_value must be a number >= 0 (0 turns the singularity "
                            f"guard off), got {self.min_singular_value}")
        if not (np.isfinite(self.hold) and self.hold >= 0):
            raise TaskError(f"hold must be a time >= 0 s (the end pose held after the path), got "
                            f"{self.hold}")
        if self.redundancy not in REDUNDANCY_RULES:
            raise TaskError(f"redundancy = {self.redundancy!r} is not a rule; choose one of "
                            f"{', '.join(REDUNDANCY_RULES)}")

    @property
    def duration(self) -> float:
        """The whole motion (s): the path, then the hold."""
        return self.path.duration + self.hold


@dataclass(frozen=True)
class DesiredTrajectory:
    """Desired motion sampled at ``t``: full-model q (N, nq), v and a (N, nv).

    ``x_task`` is the desired position of the payload frame (N, 3) (for a planar task, z is the
    height the frame keeps); ``rotation`` its orientation (N, 3, 3).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    x_task: np.ndarray
    rotation: np.ndarray
    min_singular_value: float
    info: dict = field(default_factory=dict)


def _rows(task: Task) -> np.ndarray:
    dim = task.path.points.shape[1]
    if dim == 2:
        return np.array([0, 1])
    if dim == 3:
        return np.arange(6) if task.hold_orientation or task.orientation else np.arange(3)
    raise TaskError(f"a Cartesian path has 2 or 3 coordinates, got {dim}")


def orientation_profile(task: Task, t: np.ndarray, R_hold: np.ndarray):
    """World rotation, angular velocity and angular acceleration of the frame at ``t``."""
    if task.orientation is None:
        return np.repeat(R_hold[None], len(t), 0), np.zeros((len(t), 3)), np.zeros((len(t), 3))
    R0, Rf = (np.asarray(R, float) for R in task.orientation)
    axis = pin.log3(R0.T @ Rf)  # body axis times angle (rad)
    starts, T = task.path.starts[0], task.path.duration
    s, ds, dds = task.path.law((t - starts) / T)
    return R0 @ _turns(axis, s), (ds / T)[:, None] * (R0 @ axis), (dds / T**2)[:, None] * (
        R0 @ axis)


def _turns(axis: np.ndarray, s: np.ndarray) -> np.ndarray:
    """exp3(s_k axis) for every s_k (K, 3, 3), by Rodrigues' formula."""
    angle = np.linalg.norm(axis)
    if angle < 1e-12:
        return np.repeat(np.eye(3)[None], len(s), 0)
    K = pin.skew(axis / angle)
    theta = (s * angle)[:, None, None]
    return np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * (K @ K)


def _pad(p: np.ndarray) -> np.ndarray:
    """Points (K, 2 or 3) as (K, 3): 2-D points get z = 0 (compared only in x, y)."""
    return np.pad(p, ((0, 0), (0, 3 - p.shape[1])))


class _Solver:
    """Newton pose solver and rate resolver on the controlled joints of one robot.

    :meth:`state` runs one kinematic pass (placements and joint Jacobians together); the Newton
    steps and the rates read it, so a converged sample costs three passes: the warm-started
    guess, the check after one step (whose Jacobian the rates reuse), the velocity pass for
    J_dot q_dot. Small solves go straight to LAPACK.
    """

    def __init__(self, robot: Robot, rows: np.ndarray, frame_id: int):
        self.robot, self.model, self.data = robot, robot.model, robot.model.createData()
        self.rows, self.fid = rows, frame_id
        self.ic, self.ip = robot.ic, robot.ip
        self.at = None  # the q of the last state

    def state(self, q) -> None:
        """Frame placement and Jacobian (world-aligned, 6 x nv) at q."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacement(self.model, self.data, self.fid)
        self.pose = self.data.oMf[self.fid]
        self.J = np.reshape(pin.getFrameJacobian(self.model, self.data, self.fid, WORLD),
                            (6, self.model.nv))
        self.at = q

    def error(self, q, p_des, R_des, rows=None) -> np.ndarray:
        """Task error at q against the position ``p_des`` (3,) and rotation ``R_des`` (or None)."""
        self.state(q)
        err = np.zeros(6)
        err[:3] = p_des - self.pose.translation
        if R_des is not None:
            err[3:] = pin.log3(R_des @ self.pose.rotation.T)
        return err[self.rows if rows is None else rows]

    def jacobian(self, q, rows=None) -> np.ndarray:
        if self.at is not q:
            self.state(q)
        return self.J[self.rows if rows is None else rows]

    def newton(self, q, p_des, R_des, rows=None, iters=200, tol=1e-12):
        """Damped Newton on the controlled joints; (q, converged). ``rows``: task rows to solve."""
        rows = self.rows if rows is None else rows
        for _ in range(iters):
            err = self.error(q, p_des, R_des, rows)
            size = blas.dnrm2(err)
            if size < tol:
                return q, True
            J = self.J[rows][:, self.ic]
            damping = 1e-6 + 1e-2 * min(1.0, size)
            step = J.T @ _spd(J @ J.T + damping**2 * np.eye(len(rows)), err)
            step *= min(1.0, 0.3 / np.abs(step).max())  # at most 0.3 rad (or m) per step
            dq = np.zeros(self.model.nv)
            dq[self.ic] = step
            q = pin.integrate(self.model, q, dq)
        return q, np.linalg.norm(self.error(q, p_des, R_des, rows)) < 1e-9

    def rates(self, q, v_base, a_base, xd, xdd):
        """Controlled-joint velocity and acceleration for task rates xd, xdd (rows of 6)."""
        nv = self.model.nv
        J = self.jacobian(q)
        Jc = np.ascontiguousarray(J[:, self.ic])
        sigma = float(lapack.dgesdd(Jc, compute_uv=0)[1].min())
        if not sigma > 1e-12:  # exactly singular: no rates to solve for (the caller explains)
            return np.full(nv, np.nan), np.full(nv, np.nan), 0.0
        lu, piv, _ = lapack.dgetrf(Jc)
        v = np.zeros(nv)
        v[self.ip] = v_base
        v[self.ic] = lapack.dgetrs(lu, piv, xd - J[:, self.ip] @ v_base)[0]
        a0 = np.zeros(nv)
        a0[self.ip] = a_base
        pin.forwardKinematics(self.model, self.data, q, v, a0)
        drift = pin.getFrameClassicalAcceleration(self.model, self.data, self.fid, WORLD).vector
        a = a0.copy()
        a[self.ic] = lapack.dgetrs(lu, piv, xdd - drift[self.rows])[0]
        return v, a, sigma


def _spd(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with M x = b for a small symmetric positive definite M (LAPACK dposv)."""
    return lapack.dposv(M, b)[1]


def desired_trajectory(robot: Robot, task: Task, t: np.ndarray) -> DesiredTrajectory:
    """Sample the joint motion that makes the payload frame follow ``task`` at times ``t`` (s)."""
    t = np.asarray(t, float)
    if t.ndim != 1 or len(t) < 2 or not np.isfinite(t).all() or not (np.diff(t) > 0).all():
        raise TaskError("sample times must be at least two finite, increasing times (s); use "
                        "trajectory.time_grid(duration, step)")
    if (task.base is None) != (len(robot.ip) == 0):
        raise TaskError(f"{robot.name} has prescribed joints ({', '.join(robot.prescribed)}): give "
                        "their motion ([task.base])" if len(robot.ip) else
                        f"{robot.name} has no prescribed joints: a base motion ([task.base]) "
                        "does not apply; name them in robot.prescribed")
    if task.joint_space:
        return _joint_space(robot, task, t)
    rows = _rows(task)
    redundant = len(rows) < len(robot.ic)
    if len(rows) > len(robot.ic) or (redundant and len(robot.ip)):
        raise TaskError(
            f"the task fixes {len(rows)} coordinates but {robot.name} has {len(robot.ic)} controlled "
            "joints; make them equal (free or hold the orientation, lock joints, or give a "
            "joint-space path)" + (" — a redundant arm on a prescribed base is not supported"
                                   if redundant else ""))
    solver = _Solver(robot, rows, robot.frame_id)
    p, pd, pdd = (_pad(x) for x in task.path(t))
    q = robot.neutral()
    base_q = task.base.q if task.base is not None else np.zeros((len(t), 0))
    q[robot.ip] = base_q[0] if len(robot.ip) else q[robot.ip]
    if task.seed is not None:
        q = robot.configuration(task.seed, q)
    R_des, w_des, dw_des = None, np.zeros((len(t), 3)), np.zeros((len(t), 3))
    if len(rows) == 6:  # the first pose from a position-only solve fixes a held orientation
        q, ok = solver.newton(q, p[0], None, rows=np.arange(3))
        _check_reached(ok, 0.0, p[0])
        R_des, w_des, dw_des = orientation_profile(task, t, robot.frame_pose(q).rotation.copy())
    if redundant:
        q, ok = solver.newton(q, p[0], None if R_des is None else R_des[0])
        _check_reached(ok, 0.0, p[0])
        Q, V, A, sigma = _resolved_redundancy(solver, task, t, q,
                                              None if R_des is None else R_des[0])
        out = _finish(robot, t, Q, V, A, R_des, sigma, rows, task)
        out.info["redundancy"] = self_motion(robot, solver, task, out)
        return out
    xd, xdd = np.hstack([pd, w_des])[:, rows], np.hstack([pdd, dw_des])[:, rows]
    poses = _Poses(solver, task, t, p, R_des, xd, xdd, q)
    poses.solve_knots()
    return _finish(robot, t, poses.Q, poses.V, poses.A, R_des, poses.singular_values.min(), rows,
                   task, poses.frame_poses(), int(poses.solved.sum()))


KNOT_STRIDE = 20  # samples from one pose solve to the next; those between are interpolated
KNOT_TOL = 1e-9  # m, rad: the task error allowed at an interval's middle sample, else solve all


class _Poses:
    """The desired joint motion of a task that fixes as many coordinates as there are
    controlled joints (one solution per sample).

    The pose is solved (warm-started Newton, then the rates V = J qdot and Vdot = J qddot +
    Jdot qdot) at knots every KNOT_STRIDE samples and at the path's piece boundaries; in
    between, each controlled joint follows the quintic Hermite interpolant of the knots' q, v,
    a (error O(h^6)). Each interval is checked at its middle sample against the task (KNOT_TOL),
    and its smallest singular value there and at its knots against twice the singularity guard;
    an interval that fails either (a kink of a trapezoid law, a stretch near a singularity) is
    solved at every sample, so every error a sample would raise is raised there.
    """

    def __init__(self, solver: _Solver, task: Task, t, p, R_des, xd, xdd, q0):
        robot = solver.robot
        self.solver, self.task, self.t, self.p, self.R_des = solver, task, t, p, R_des
        self.xd, self.xdd, self.q0 = xd, xdd, q0
        N, nq, nv = len(t), robot.model.nq, robot.model.nv
        self.Q, self.V, self.A = np.zeros((N, nq)), np.zeros((N, nv)), np.zeros((N, nv))
        self.X, self.Rot = np.zeros((N, 3)), np.zeros((N, 3, 3))
        self.solved, self.singular_values = np.zeros(N, bool), np.full(N, np.inf)
        base = task.base
        self.base = (base.q, base.v, base.a) if base is not None else (np.zeros((N, 0)),) * 3

    def solve_knots(self) -> None:
        N = len(self.t)
        pieces = np.searchsorted(self.t, np.r_[self.task.path.starts, self.task.path.duration])
        knots = np.unique(np.r_[np.arange(0, N, KNOT_STRIDE), pieces[pieces < N], N - 1])
        self._solve(knots)
        self._interpolate(knots)
        for i, j in zip(knots[:-1], knots[1:]):
            if j - i > 1 and not self._meets_task(i, j):
                self._solve(range(i + 1, j), start=i)

    def _solve(self, samples, start: int | None = None) -> None:
        """Solve the pose at ``samples`` in order, each warm-started from the one before
        (``start``: the solved sample before the first)."""
        robot, solver, t = self.solver.robot, self.solver, self.t
        prev, q = start, self.q0
        for k in samples:
            if prev is not None:  # the previous pose moved on by its velocity and acceleration
                h, step = t[k] - t[prev], np.zeros(robot.model.nv)
                step[robot.ic] = h * (self.V[prev, robot.ic] + 0.5 * h * self.A[prev, robot.ic])
                q = pin.integrate(robot.model, self.Q[prev], step)
            q[robot.ip] = self.base[0][k]
            q, ok = solver.newton(q, self.p[k], None if self.R_des is None else self.R_des[k])
            _check_reached(ok, t[k], self.p[k])
            self.X[k], self.Rot[k] = solver.pose.translation, solver.pose.rotation
            v, a, s = solver.rates(q, self.base[1][k], self.base[2][k], self.xd[k], self.xdd[k])
            _check_singular(s, self.task, t[k], self.p[k])
            self.singular_values[k], self.solved[k] = s, True
            self.Q[k], self.V[k], self.A[k] = q, v, a
            prev = k

    def _interpolate(self, knots: np.ndarray) -> None:
        """Fill the samples between the knots: each controlled joint on the quintic Hermite
        interpolant of its knots' q, v, a; the prescribed joints on their own motion."""
        robot, ic, t = self.solver.robot, self.solver.robot.ic, self.t
        i, j = knots[:-1], knots[1:]
        T = (t[j] - t[i])[:, None]
        if robot.model.nq == robot.model.nv:
            y1 = self.Q[j][:, ic] - self.Q[i][:, ic]
        else:
            y1 = np.array([pin.difference(robot.model, self.Q[a], self.Q[b])[ic]
                           for a, b in zip(i, j)])
        c = _quintic(y1, T * self.V[i][:, ic], T * self.V[j][:, ic], T**2 * self.A[i][:, ic],
                     T**2 * self.A[j][:, ic])  # (6, intervals, joints)
        inner = np.setdiff1d(np.arange(knots[0], knots[-1] + 1), knots)
        n = np.searchsorted(knots, inner) - 1  # the interval of each inner sample
        tau = (t[inner] - t[i[n]])[:, None] / T[n]
        y = sum(c[p, n] * tau ** p for p in range(6))
        dy = sum(p * c[p, n] * tau ** (p - 1) for p in range(1, 6)) / T[n]
        ddy = sum(p * (p - 1) * c[p, n] * tau ** (p - 2) for p in range(2, 6)) / T[n] ** 2
        if robot.model.nq == robot.model.nv:  # q is a vector space: integrate is a sum
            self.Q[inner] = self.Q[i[n]]
            self.Q[inner[:, None], ic] += y
        else:
            step = np.zeros(robot.model.nv)
            for row, k in enumerate(inner):
                step[ic] = y[row]
                self.Q[k] = pin.integrate(robot.model, self.Q[i[n[row]]], step)
        self.V[inner[:, None], ic], self.A[inner[:, None], ic] = dy, ddy
        for X, base in zip((self.Q, self.V, self.A), self.base):
            X[inner[:, None], robot.ip] = base[inner]

    def _meets_task(self, i: int, j: int) -> bool:
        """Whether the middle sample between knots i and j is on the task (KNOT_TOL), and the
        task Jacobian's smallest singular value there and at both knots is at least twice the
        guard (closer, every sample is solved and guarded)."""
        k = (i + j) // 2
        R = None if self.R_des is None else self.R_des[k]
        err = self.solver.error(self.Q[k], self.p[k], R)
        Jc = np.ascontiguousarray(self.solver.J[self.solver.rows][:, self.solver.robot.ic])
        s = float(lapack.dgesdd(Jc, compute_uv=0)[1].min())
        least = min(s, self.singular_values[i], self.singular_values[j])
        return bool(np.abs(err).max() <= KNOT_TOL and least >= 2 * self.task.min_singular_value)

    def frame_poses(self):
        """(positions, rotations) of the payload frame at every sample: the solve's where it
        solved, the path's and the task's rotation where that is exact, else forward kinematics."""
        robot, rest = self.solver.robot, ~self.solved
        if self.R_des is not None and self.solver.rows.size == 6:
            self.X[rest], self.Rot[rest] = self.p[rest], self.R_des[rest]
            return self.X, self.Rot
        data = robot.model.createData()
        for k in np.flatnonzero(rest):
            pose = robot.frame_pose(self.Q[k], data=data)
            self.X[k], self.Rot[k] = pose.translation, pose.rotation
        return self.X, self.Rot


def _quintic(y1, v0, v1, a0, a1) -> np.ndarray:
    """Coefficients (6, n) in tau in [0, 1] of the quintic from 0 to ``y1`` with the end rates
    ``v0``, ``v1`` (d/dtau) and second derivatives ``a0``, ``a1`` (d2/dtau2)."""
    c2 = a0 / 2
    D, E, F = y1 - v0 - c2, v1 - v0 - 2 * c2, a1 - 2 * c2
    return np.array([np.zeros_like(y1), v0, c2, 10 * D - 4 * E + F / 2, -15 * D + 7 * E - F,
                     6 * D - 3 * E + F / 2])


def _check_singular(s: float, task: Task, time: float, point) -> None:
    if s < task.min_singular_value or not s > 1e-12:
        raise TaskError(f"at t = {time:.3f} s (point {np.round(point, 4).tolist()}) the task "
                        f"Jacobian's smallest singular value is {s:.2e} < "
                        f"{max(task.min_singular_value, 1e-12):.0e}: the path passes through a "
                        "singularity; move the path, or give task.seed on another branch")


def _finish(robot, t, Q, V, A, R_des, sigma, rows, task, poses=None,
            solves: int | None = None) -> DesiredTrajectory:
    """The desired trajectory, with the frame's positions (equal to the path to the solve
    tolerance) and rotations (``poses``: those the solve ended at, else computed); ``solves``:
    the samples whose pose was solved (the rest interpolated)."""
    _check_limits(robot, t, Q)
    if poses is None:
        data = robot.model.createData()
        placed = [robot.frame_pose(q, data=data) for q in Q]
        poses = (np.array([p.translation for p in placed]), np.array([p.rotation for p in placed]))
    x, rotations = poses
    R = R_des if R_des is not None else rotations
    info = {"task_rows": rows.tolist(), "pose_solves": len(t) if solves is None else solves,
            **_timing(task)}
    return DesiredTrajectory(t, Q, V, A, x, R, sigma, info)


def _timing(task: Task) -> dict:
    return {"motion_s": task.path.duration, "hold_s": task.hold}


TASK_GAINS = (100.0, 20.0)  # 1/s^2, 1/s: task-error feedback of the redundant resolution
POSTURE_GAINS = (10.0, 6.3)  # 1/s^2, 1/s: null-space pull back to the first pose (``posture``)
DAMPING_GAIN = 6.3  # 1/s: null-space velocity damping of ``least_acceleration``
REDUNDANT_STEP = 0.01  # s: the largest RK4 step of the resolved accelerations (poles ~10 rad/s)


def _resolved_redundancy(solver: _Solver, task: Task, t: np.ndarray, q0: np.ndarray, R_hold):
    """A redundant arm: second-order resolved acceleration, minimum norm, integrated by RK4.

    qdd_c = J+ (xdd_d - Jdot qd + kd (xd_d - J qd) + kp e) + (I - J+ J)(-kd' qd_c - kp' (q_c - q0))
    With ``task.redundancy = "posture"`` the null-space term holds the arm near its first pose
    (kp', kd' = POSTURE_GAINS); with ``least_acceleration`` only its velocity is damped (kp' = 0,
    kd' = DAMPING_GAIN). q, qd, qdd come from one integration, so they are consistent by
    construction.
    """
    model, ic, rows = solver.model, solver.ic, solver.rows
    kp, kd = TASK_GAINS
    kp0, kd0 = POSTURE_GAINS if task.redundancy == "posture" else (0.0, DAMPING_GAIN)
    rest, eye = q0.copy(), np.eye(len(ic))
    # RK4 steps of at most REDUNDANT_STEP from knot to knot (the path's pieces included), the
    # samples between on the knots' quintic Hermite interpolant (as _Poses fills them)
    stride = max(1, int(round(REDUNDANT_STEP / (t[1] - t[0]))))
    pieces = np.searchsorted(t, np.r_[task.path.starts, task.path.duration])
    knots = np.unique(np.r_[np.arange(0, len(t), stride), pieces[pieces < len(t)], len(t) - 1])
    tk = t[knots]
    # the targets at every knot (even grid index) and every RK4 midpoint (odd), at once
    grid = np.append(np.column_stack([tk[:-1], (tk[:-1] + tk[1:]) / 2]).ravel(), tk[-1])
    p, pd, pdd = (_pad(x) for x in task.path(grid))
    R, w, dw = orientation_profile(task, grid, R_hold if R_hold is not None else np.eye(3))
    xd, xdd = np.hstack([pd, w])[:, rows], np.hstack([pdd, dw])[:, rows]
    least = {"sigma": np.inf, "t": t[0]}  # the smallest singular value met so far, and when

    def accel(q, v, i: int):
        """(joint accelerations, the task Jacobian's smallest singular value) at grid point i;
        every evaluation (RK4's substeps too) is held to the singularity guard."""
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            raise TaskError(f"at t = {grid[i]:.3f} s the redundant arm's motion diverged: the task "
                            f"Jacobian's smallest singular value fell to {least['sigma']:.2e} at "
                            f"t = {least['t']:.3f} s, so the arm is near a singularity (stretched "
                            "out at the edge of its reach, or folded), where the resolved "
                            "accelerations grow without bound; move the path closer to the robot "
                            "or away from that pose (task.min_singular_value, now "
                            f"{task.min_singular_value:g}, stops it sooner)")
        e = solver.error(q, p[i], R[i] if R_hold is not None else None)
        J = solver.jacobian(q)
        Jc = J[:, ic]
        U, S, Vt = np.linalg.svd(Jc, full_matrices=False)
        sigma = S.min()
        if sigma < least["sigma"]:
            least.update(sigma=sigma, t=grid[i])
        _check_singular(sigma, task, grid[i], p[i])
        pin.forwardKinematics(model, solver.data, q, v, np.zeros(model.nv))
        drift = pin.getFrameClassicalAcceleration(model, solver.data, solver.fid, WORLD).vector
        pinv = (Vt.T / S) @ U.T
        posture = -kd0 * v[ic] - kp0 * pin.difference(model, rest, q)[ic]
        a = np.zeros(model.nv)
        a[ic] = pinv @ (xdd[i] - drift[rows] + kd * (xd[i] - J @ v) + kp * e) + (
            eye - pinv @ Jc) @ posture
        return a, sigma

    def acceleration(q, v, i):
        return accel(q, v, i)[0]

    Q, V, A = (np.zeros((len(knots), n)) for n in (model.nq, model.nv, model.nv))
    q, v, sigma = q0.copy(), np.zeros(model.nv), np.inf
    v[ic] = np.linalg.pinv(solver.jacobian(q)[:, ic]) @ xd[0]
    for k in range(len(knots)):
        a, s = accel(q, v, 2 * k)
        sigma = min(sigma, s)
        Q[k], V[k], A[k] = q, v, a
        if k == len(knots) - 1:
            break
        q, v = rk4_step(model, q, v, tk[k + 1] - tk[k], a, acceleration, (2 * k + 1,),
                        (2 * k + 2,))
    return (*_hermite(model, ic, t, knots, Q, V, A), sigma)


def _hermite(model, ic, t, knots, Qk, Vk, Ak):
    """Every sample's q, v, a from the knots': each controlled joint on the quintic Hermite
    interpolant of its knots' q, v, a (the others at their knot values)."""
    N = len(t)
    Q, V, A = np.zeros((N, model.nq)), np.zeros((N, model.nv)), np.zeros((N, model.nv))
    Q[knots], V[knots], A[knots] = Qk, Vk, Ak
    i, j = np.arange(len(knots) - 1), np.arange(1, len(knots))
    T = (t[knots[j]] - t[knots[i]])[:, None]
    y1 = np.array([pin.difference(model, Qk[a], Qk[b])[ic] for a, b in zip(i, j)])
    c = _quintic(y1, T * Vk[i][:, ic], T * Vk[j][:, ic], T**2 * Ak[i][:, ic], T**2 * Ak[j][:, ic])
    inner = np.setdiff1d(np.arange(N), knots)
    n = np.searchsorted(knots, inner) - 1
    tau = (t[inner] - t[knots[n]])[:, None] / T[n]
    y = sum(c[p, n] * tau ** p for p in range(6))
    V[inner[:, None], ic] = sum(p * c[p, n] * tau ** (p - 1) for p in range(1, 6)) / T[n]
    A[inner[:, None], ic] = sum(p * (p - 1) * c[p, n] * tau ** (p - 2) for p in range(2, 6)) / (
        T[n] ** 2)
    step = np.zeros(model.nv)
    for row, k in enumerate(inner):
        step[ic] = y[row]
        Q[k] = pin.integrate(model, Qk[n[row]], step)
    return Q, V, A


def self_motion(robot: Robot, solver: _Solver, task: Task, desired: DesiredTrajectory) -> dict:
    """The redundancy rule, its gains, and how far the self-motion took the arm: the largest
    null-space component of q - q0 (rad or m) over the motion, its joint and time, and each
    joint's largest departure from the first pose q0."""
    ic, q0 = robot.ic, desired.q[0]
    worst, where = 0.0, (robot.controlled[0], 0.0)
    step = max(1, len(desired.t) // 200)  # 200 samples are enough to find the largest
    for k in range(0, len(desired.t), step):
        J = solver.jacobian(desired.q[k])[:, ic]
        away = pin.difference(robot.model, q0, desired.q[k])[ic]
        null = away - np.linalg.pinv(J) @ (J @ away)
        i = int(np.argmax(np.abs(null)))
        if abs(null[i]) > worst:
            worst, where = float(abs(null[i])), (robot.controlled[i], float(desired.t[k]))
    departure = np.abs(np.array([pin.difference(robot.model, q0, q)[ic] for q in desired.q])).max(0)
    gains = POSTURE_GAINS if task.redundancy == "posture" else (0.0, DAMPING_GAIN)
    return {"rule": task.redundancy, "description": REDUNDANCY_RULES[task.redundancy],
            "null_space_gains": {"kp_per_s2": gains[0], "kd_per_s": gains[1]},
            "task_gains": {"kp_per_s2": TASK_GAINS[0], "kd_per_s": TASK_GAINS[1]},
            "largest_null_space_drift": worst, "drift_joint": where[0], "drift_time_s": where[1],
            "largest_departure": dict(zip(robot.controlled, departure.tolist()))}


def solve_position(robot: Robot, point, seed: np.ndarray, free: list[str]) -> np.ndarray:
    """Controlled joints that put the payload frame at ``point`` moving only the ``free`` joints.

    The others keep their ``seed`` values; among the free ones the Newton steps are minimum-norm
    from the seed. Raises TaskError when the point is out of reach.
    """
    q = robot.configuration(seed)
    pinned = [n for n in robot.controlled if n not in free]
    reduced = Robot(robot.model, robot.name, robot.urdf, robot.payload_frame, tuple(free),
                    robot.prescribed + tuple(pinned), robot.motors, robot.source)
    q, ok = _Solver(reduced, np.arange(3), robot.frame_id).newton(
        q, _pad(np.asarray(point, float)[None])[0], None)
    _check_reached(ok, 0.0, point)
    return _angles(robot, q)


def _angles(robot: Robot, q: np.ndarray) -> np.ndarray:
    """One value per controlled joint (the inverse of Robot.configuration)."""
    return pin.difference(robot.model, robot.neutral(), q)[robot.ic]


def _check_reached(ok: bool, time: float, point) -> None:
    if not ok:
        raise TaskError(f"at t = {time:.3f} s the point {np.round(point, 4).tolist()} is out of "
                        "reach (the pose solve did not converge); move the path closer to the "
                        "robot, or give (or change) task.seed: joint angles near the first pose")


def _check_limits(robot: Robot, t: np.ndarray, Q: np.ndarray) -> None:
    for name, i, lower, upper in robot.position_limits():
        outside = (Q[:, i] < lower) | (Q[:, i] > upper)
        if outside.any():
            k = int(np.argmax(outside))
            raise TaskError(f"joint '{name}' leaves its limits [{lower:.4f}, {upper:.4f}] rad at "
                            f"t = {t[k]:.3f} s (q = {Q[k, i]:.4f}); change the path, task.seed "
                            "or the limits")


def _joint_space(robot: Robot, task: Task, t: np.ndarray) -> DesiredTrajectory:
    if task.path.points.shape[1] != len(robot.ic):
        raise TaskError(f"a joint path needs {len(robot.ic)} columns, one per controlled joint "
                        f"({', '.join(robot.controlled)}); got {task.path.points.shape[1]}")
    qc, vc, ac = task.path(t)
    N, nv = len(t), robot.model.nv
    Q, V, A = np.zeros((N, nv)), np.zeros((N, nv)), np.zeros((N, nv))
    Q[:, robot.ic], V[:, robot.ic], A[:, robot.ic] = qc, vc, ac
    if task.base is not None:
        Q[:, robot.ip], V[:, robot.ip], A[:, robot.ip] = task.base.q, task.base.v, task.base.a
    if robot.model.nq != nv:  # continuous joints' angles as (cos, sin): the inverse of _angles
        neutral = robot.neutral()
        Q = np.array([pin.integrate(robot.model, neutral, q) for q in Q])
    _check_limits(robot, t, Q)
    data = robot.model.createData()
    poses = [robot.frame_pose(q, data=data) for q in Q]
    x = np.array([pose.translation for pose in poses])
    R = np.array([pose.rotation for pose in poses])
    return DesiredTrajectory(t, Q, V, A, x, R, np.nan, _timing(task))
