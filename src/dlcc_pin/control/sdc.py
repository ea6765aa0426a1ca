"""State-dependent coefficient (SDC) form of the tracking-error dynamics, from Pinocchio.

Controlled joints c, prescribed joints b (a wheeled base, following its motion exactly). The plant
is  M(q) qdd + h(q, v) = tau  and the torque is  tau_c = tau_ff(t) + u. With the error
e = [q_c - q_dc; v_c - v_dc] and ID(x, a) = rnea(q, v, a) on the controller's model,

    M_cc(q) e_ddot = u + w(t) - [ID_c(x, a_d) - ID_c(x_d, a_d)],   w = tau_ff - ID_c(x_d, a_d).

The bracket vanishes at e = 0; the mean-value theorem writes it exactly as K(x) e with
K = int_0^1 d ID_c / d(q_c, v_c) (x_d + s e) ds  (Gauss-Legendre nodes, Pinocchio's RNEA
derivatives), so that  xdot = A(x) e + B(x) (u + w)  with

    A(x) = [[0, I], [-M_cc^-1 K_q, -M_cc^-1 K_v]],   B(x) = [[0], [M_cc^-1]].

w is what the feedforward leaves out: zero for ``inverse_dynamics`` on a model that knows the
payload; the acceleration terms for ``gravity``; everything for ``none``.
"""

from __future__ import annotations

from typing import Literal, get_args

import numpy as np
import pinocchio as pin

from ..errors import ControllerError
from ..linalg import index, joint_block, spd_solve
from ..model.robot import Robot

Feedforward = Literal["gravity", "inverse_dynamics", "none"]


class SDCModel:
    """SDC matrices A(x), B(x) and the feedforward of one controller model.

    Args:
        robot: the controller's model (with the payload when the load is known).
        feedforward: ``inverse_dynamics``, ``gravity`` or ``none``, evaluated at the desired state.
        nodes: Gauss-Legendre nodes of the mean-value integral (1 is the midpoint rule).
        friction: the friction's smoothing speeds (rad/s) to add the joint friction at the
            desired speed to the feedforward, or None to leave it to the feedback.
    """

    def __init__(self, robot: Robot, feedforward: Feedforward = "gravity", nodes: int = 2,
                 friction: np.ndarray | None = None):
        if feedforward not in get_args(Feedforward):
            raise ControllerError(f"unknown feedforward '{feedforward}'; choose one of "
                                  f"{', '.join(get_args(Feedforward))}")
        if nodes < 1:
            raise ControllerError(f"the mean-value integral needs >= 1 node, got {nodes}")
        self.robot, self.feedforward_kind, self.friction = robot, feedforward, friction
        self.model, self.data = robot.model, robot.model.createData()
        self.ic = index(robot.ic)
        self.nc = len(robot.ic)
        self.block = joint_block(robot.ic)
        self.others = np.setdiff1d(np.arange(self.model.nv), robot.ic)
        self.n = 2 * self.nc
        self.K_identity = np.hstack([np.zeros((self.nc, self.n)), np.eye(self.nc)])
        self.A_kinematic = np.zeros((self.n, self.n))
        self.A_kinematic[: self.nc, self.nc:] = np.eye(self.nc)
        self.B_zero = np.zeros((self.n, self.nc))
        s, w = np.polynomial.legendre.leggauss(nodes)
        self.nodes, self.weights = (s + 1) / 2, w / 2

    def error(self, q, v, q_d, v_d) -> np.ndarray:
        """Tracking error [dq_c; dv_c] in the tangent space (rad, rad/s or m, m/s)."""
        dq = pin.difference(self.model, q_d, q)
        return np.concatenate((dq[self.ic], v[self.ic] - v_d[self.ic]))

    def feedforward(self, q_d, v_d, a_d) -> np.ndarray:
        """tau_ff on the controlled joints (N m), with the friction at v_d when compensated."""
        if self.feedforward_kind == "none":
            tau = np.zeros(self.nc)
        elif self.feedforward_kind == "gravity":
            tau = pin.computeGeneralizedGravity(self.model, self.data, q_d)[self.ic].copy()
        else:
            tau = pin.rnea(self.model, self.data, q_d, v_d, a_d)[self.ic].copy()
        if self.friction is not None:
            tau += self.robot.motors.friction(v_d[self.ic], self.friction)
        return tau

    def perturbed(self, q_d, v_d, e) -> tuple[np.ndarray, np.ndarray]:
        """The state (q, v) whose tracking error from (q_d, v_d) is e; the base stays on its path."""
        dq, dv = np.zeros(self.model.nv), np.zeros(self.model.nv)
        dq[self.ic], dv[self.ic] = e[: self.nc], e[self.nc:]
        return pin.integrate(self.model, q_d, dq), v_d + dv

    def matrices(self, q, v, q_d, v_d, a_d) -> tuple[np.ndarray, np.ndarray]:
        """A(x) (n x n) and B(x) (n x nc) at the actual state (q, v) on the desired (q_d, v_d, a_d)."""
        nc, model, data, block = self.nc, self.model, self.data, self.block
        dq = pin.difference(model, q_d, q)
        dq[self.others] = 0.0  # the base follows its path exactly
        dv = v - v_d
        K = self.K_identity.copy()  # [K_q, K_v, I]: one solve with M gives A's rows and B's
        K_q, K_v = K[:, :nc], K[:, nc: 2 * nc]
        for s, w in zip(self.nodes, self.weights):
            dtau_dq, dtau_dv, _ = pin.computeRNEADerivatives(
                model, data, pin.integrate(model, q_d, s * dq), v_d + s * dv, a_d)
            K_q += w * dtau_dq[block]
            K_v += w * dtau_dv[block]
        solved = spd_solve(pin.crba(model, data, q)[block], K)
        A = self.A_kinematic.copy()
        np.negative(solved[:, : 2 * nc], out=A[nc:])
        B = self.B_zero.copy()
        B[nc:] = solved[:, 2 * nc:]
        return A, B


def stacked_terms(model: SDCModel, q, v, q_d, v_d, a_d) -> tuple[np.ndarray, np.ndarray]:
    """What Pinocchio gives :meth:`SDCModel.matrices` at N states (q, v (N, nq | nv) about the
    desired q_d, v_d, a_d, also (N, ...)): the RNEA derivatives at each mean-value node (nodes,
    2, N, nv, nv: d tau / dq, d tau / dv) and M (N, nv, nv, its upper triangle). Both are linear
    in the links' inertias, so affine in a payload's mass (:func:`matrices_from` makes A, B)."""
    count, nv, pm = len(q), model.model.nv, model.model
    dq = np.array([pin.difference(pm, d, x) for d, x in zip(q_d, q)])
    dq[:, model.others] = 0.0  # the base follows its path exactly
    dv = v - v_d
    derivatives = np.empty((len(model.nodes), 2, count, nv, nv))
    for j, s in enumerate(model.nodes):
        q_s, v_s = s * dq, v_d + s * dv
        for i in range(count):
            derivatives[j, 0, i], derivatives[j, 1, i], _ = pin.computeRNEADerivatives(
                pm, model.data, pin.integrate(pm, q_d[i], q_s[i]), v_s[i], a_d[i])
    M = np.empty((count, nv, nv))
    for i in range(count):
        M[i] = pin.crba(pm, model.data, q[i])
    return derivatives, M


def matrices_from(model: SDCModel, terms: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray,
                                                                                  np.ndarray]:
    """A (N, n, n) and B (N, n, nc) of :meth:`SDCModel.matrices` from :func:`stacked_terms`
    (the mean-value sum and the solve with M_cc on the stack: numpy's LU of the symmetric M_cc,
    where :meth:`SDCModel.matrices` uses Cholesky; the two agree to rounding)."""
    derivatives, M = terms
    count, nc = len(M), model.nc
    mean = model.weights[0] * derivatives[0]
    for w, d in zip(model.weights[1:], derivatives[1:]):
        mean += w * d
    K = mean[(slice(None), slice(None), *model.block)]
    M = M[(slice(None), *model.block)]
    M = np.triu(M) + np.triu(M, 1).transpose(0, 2, 1)
    rhs = np.concatenate([K[0], K[1], np.broadcast_to(np.eye(nc), M.shape)], axis=2)
    try:
        solved = np.linalg.solve(M, rhs)
    except np.linalg.LinAlgError:  # name the state (spd_solve's error)
        solved = np.array([spd_solve(m, r) for m, r in zip(M, rhs)])
    A = np.zeros((count, model.n, model.n))
    A[:, :nc, nc:] = np.eye(nc)
    A[:, nc:] = -solved[:, :, : 2 * nc]
    B = np.zeros((count, model.n, nc))
    B[:, nc:] = solved[:, :, 2 * nc:]
    return A, B


def drift(model: SDCModel, q, v, q_d, v_d, a_d) -> np.ndarray:
    """The true error dynamics with u = w = 0: [e_v; -M_cc^-1 (ID_c(x, a_d) - ID_c(x_d, a_d))].

    A second implementation of A(x) e, for checks.
    """
    ic, data = model.ic, model.data
    diff = (pin.rnea(model.model, data, q, v, a_d) - pin.rnea(model.model, data, q_d, v_d, a_d))[ic]
    M = pin.crba(model.model, data, q)[model.block]
    e = model.error(q, v, q_d, v_d)
    return np.concatenate([e[model.nc:], -spd_solve(M, diff)])
