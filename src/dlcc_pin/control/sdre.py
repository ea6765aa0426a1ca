"""Controllers on the SDC model, behind one interface: u = -R^-1 B(x)^T X(x) e.

* ``lqr``: X frozen at the ARE solution of (A0, G0), the baseline.
* ``exact``: X(x) from the CARE at every control step (eqs. 4-5), warm-started Newton-Kleinman
  (``solver="newton"``) or scipy's solver from scratch (``solver="scipy"``).
* ``exact`` with ``design="discrete"``: the gain of the DARE of the SDC model held over the control
  period, its Q, R integrated over the period (:mod:`discrete`), every control step, warm-started
  by Hewer's iteration; its sampled loop is stable at the design state by construction.
  (``lqr`` with ``design="discrete"``: that gain frozen at (A0, B0).)
* ``series`` with ``expansion="trajectory"`` (the default): the series in the tracking error e
  about the desired state x_d(t), K(x) = K0(t) + K1(t) e + O(|e|^2) (eq. 16 with f_i = e_i, L0 from
  the CARE at x_d, the L1 terms from Lyapunov equations), computed before the run at anchors
  ``spacing`` s apart and interpolated in time; online it is two products, no SDC matrices.
* ``series`` with ``expansion="split"``: the power series of :mod:`series` (eqs. 16-20, any
  order) in the coefficients of a numeric split of A(x), about the nearest of ``anchors`` centres
  (1 anchor is the paper's method), falling back to the exact solve, counted, when the relative
  Riccati residual of the series' X exceeds ``max_residual``.

Two classical laws beside them, for comparisons (:mod:`analyses.compare`), both on the
controller's model (the payload it believes in, its friction) and with gains from one rule:

* ``computed_torque``: u = M^(q) (a_d - Kp e_q - Kd e_v) + h^(q, v), the textbook form (not
  "inverse dynamics at the desired state plus PD": that is ``lqr`` with ``feedforward =
  "inverse_dynamics"``, a constant state feedback being a multivariable PD). With an exact model
  the error obeys e_ddot = -Kp e_q - Kd e_v exactly, so it isolates what the model's knowledge buys.
* ``pd_gravity``: u = g^(q) - Kp' e_q - Kd' e_v with constant torque gains (gravity compensated at
  the measured pose, as in Takegaki and Arimoto).

The gain rule (:func:`matched_gains`): the closed loop of the SDRE at the start of the task,
A0 - B0 K0 with K0 = R^-1 B0^T X0 the LQR at x_d(0) with the case's Q and R, is
[[0, I], [-Kp, -Kd]] in joint-acceleration terms; computed torque takes exactly these Kp, Kd and
PD + gravity the torque gains Kp' = M^(q_d(0)) Kp, Kd' = M^(q_d(0)) Kd. So at t = 0 (at rest,
exact model) both laws have the SDRE's closed-loop matrix: the same poles, the same bandwidth and
damping per mode, the same weights. One knob scales every law's gains alike: ``r_scale``
(R = r_scale x Bryson's R), through the LQR they are matched to.

The simulation calls :meth:`Controller.feedback` with the control index k, the error and a
function giving the SDC matrices, which only the controllers that need them evaluate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pinocchio as pin
import scipy.linalg as sla

from ..errors import ControllerError
from ..options import IN_FILES, check_types
from ..task.ik import DesiredTrajectory
from .discrete import WarmDare, dare, sampled_problem
from .riccati import WarmCare, care, care_g, check_weights, residual
from .sdc import Feedforward, SDCModel, matrices_from, stacked_terms
from .series import SeriesSolution, first_order_gains
from .split import Split, compact_split, exact_split, recentred

Kind = Literal["exact", "series", "lqr", "computed_torque", "pd_gravity"]
# The model terms each classical law carries itself: its feedforward is fixed by the law.
LAW_FEEDFORWARD = {"computed_torque": "inverse_dynamics", "pd_gravity": "gravity"}
Expansion = Literal["trajectory", "split"]
SplitKind = Literal["exact", "compact"]
CareSolver = Literal["newton", "scipy"]
Soften = Literal["rate", "none"]
Design = Literal["continuous", "discrete"]
DISCRETE_KINDS = ("exact", "lqr")  # the kinds with a discrete-time design


@dataclass(frozen=True)
class ControllerSpec:
    """How to build the controller for each payload (every option and its default).

    Attributes:
        kind: ``exact`` (a Riccati solve every step), ``series`` (power series), ``lqr``
            (frozen gains), ``computed_torque`` or ``pd_gravity`` (the classical laws, gains
            matched to the SDRE's closed loop at t = 0: see the module docstring).
        feedforward: ``gravity``, ``inverse_dynamics`` or ``none`` (eq. 20 as written), at the
            desired state, on the controller's model. The classical laws carry their own
            (LAW_FEEDFORWARD: computed torque ``inverse_dynamics``, PD + gravity ``gravity``):
            the default is replaced by it, another value is refused.
        knows_payload: the controller's model includes the payload.
        payload_error: the controller's model has the payload's mass times (1 + this): 0.2 is
            +20 % (only with ``knows_payload``).
        compensate_friction: the feedforward adds the joint friction at the desired speed.
        Q, R: weights; None gives Bryson's rule (:mod:`weights`) times ``q_scale``/``r_scale``.
        q_scale, r_scale: factors on Bryson's Q (joint errors at delta) and R (torques at the
            stall torque).
        soften: ``rate`` softens Bryson's R on the joints whose modes the zero-order hold at the
            control period cannot follow, the least that makes the sampled loop hold
            (:func:`weights.design`); ``none`` keeps Bryson's R and refuses such a loop, saying
            which r_scale or control period would hold. Given weights (Q, R) are never softened.
        order: series order.
        expansion: series about the desired trajectory (in the tracking error) or on the
            paper's split of A(x).
        spacing: trajectory series: time between anchors (s).
        split: split series: ``exact`` (entry-wise) or ``compact`` (principal components).
        split_tol: compact split: discarded singular values below this times the largest.
        anchors: split series: expansion centres along the task.
        max_residual: split series: relative Riccati residual above which it falls back to the
            exact solve.
        solver: exact SDRE: ``newton`` (warm-started Newton-Kleinman) or ``scipy``.
        nodes: Gauss-Legendre nodes of the SDC mean-value integral.
        design: ``continuous`` (the CARE of the SDC model, the paper's) or ``discrete`` (kind
            ``exact`` or ``lqr``: the DARE of the SDC model held over the control period, its
            Q, R integrated over the period, :mod:`discrete`), whose sampled loop is stable at
            the design state by construction; Bryson's R is then never softened.
    """

    kind: Kind = "exact"
    feedforward: Feedforward = "gravity"
    knows_payload: bool = True
    payload_error: float = 0.0
    compensate_friction: bool = False
    Q: np.ndarray | None = field(default=None, metadata={IN_FILES: False})
    R: np.ndarray | None = field(default=None, metadata={IN_FILES: False})
    q_scale: float = 1.0
    r_scale: float = 1.0
    soften: Soften = "rate"
    order: int = 1
    expansion: Expansion = "trajectory"
    spacing: float = 0.02
    split: SplitKind = "exact"
    split_tol: float = 1e-3
    anchors: int = 16
    max_residual: float | None = 0.25
    solver: CareSolver = "newton"
    nodes: int = 2
    design: Design = "continuous"

    def __post_init__(self):
        check_types(self, ControllerError, skip=("Q", "R"))
        if self.design == "discrete" and self.kind not in DISCRETE_KINDS:
            raise ControllerError(f"design = discrete is for kind = {' or '.join(DISCRETE_KINDS)}"
                                  f" (a DARE at the control period), got kind = {self.kind}; "
                                  "use design = continuous with it")
        law = LAW_FEEDFORWARD.get(self.kind)
        if law is not None and self.feedforward != law:
            if self.feedforward != ControllerSpec.feedforward:
                raise ControllerError(f"kind = {self.kind} carries its own model terms "
                                      f"(feedforward = {law}); leave feedforward out or set it "
                                      f"to {law}, got {self.feedforward}")
            object.__setattr__(self, "feedforward", law)
        for name in ("q_scale", "r_scale"):
            value = getattr(self, name)
            if not 1e-12 <= value <= 1e12:
                raise ControllerError(f"{name} must be between 1e-12 and 1e12 (a factor on "
                                      f"Bryson's weights), got {value}")
        if not self.split_tol < 1:
            raise ControllerError(f"split_tol must be below 1 (a fraction of the largest "
                                  f"singular value), got {self.split_tol}")
        for name, most in (("order", 8), ("anchors", 1000), ("nodes", 10)):
            if getattr(self, name) > most:
                raise ControllerError(f"{name} must be at most {most}, got {getattr(self, name)}")
        for name in ("q_scale", "r_scale", "spacing", "split_tol"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ControllerError(f"{name} must be a positive number, got {value}")
        if not (math.isfinite(self.payload_error) and -1 < self.payload_error <= 100):
            raise ControllerError(f"payload_error must be a fraction in (-1, 100] (0.2 for "
                                  f"+20 %), got {self.payload_error}")
        if self.max_residual is not None and not self.max_residual > 0:
            raise ControllerError(f"max_residual must be > 0 (or None: never fall back), got "
                                  f"{self.max_residual}")
        for name, least in (("order", 0), ("anchors", 1), ("nodes", 1)):
            if getattr(self, name) < least:
                raise ControllerError(f"{name} must be >= {least}, got {getattr(self, name)}")

    def as_dict(self) -> dict:
        out = {k: getattr(self, k) for k in self.__dataclass_fields__}
        for k in ("Q", "R"):
            out[k] = None if out[k] is None else np.asarray(out[k]).tolist()
        return out


@dataclass
class Diagnostics:
    """Per-step records, filled when a controller is built with ``diagnose=True``."""

    residual: list = field(default_factory=list)  # relative CARE residual of the X used
    max_real_eig: list = field(default_factory=list)  # of A - G X
    ratio: list = field(default_factory=list)  # series convergence ratio
    split_error: list = field(default_factory=list)


class Controller:
    """Base: stores Q, R and the diagnostics; subclasses give :meth:`riccati`."""

    name = "controller"
    discrete = False  # its gains are designed for the sampled loop (control/sampled.py)

    def __init__(self, Q: np.ndarray, R: np.ndarray, diagnose: bool = False):
        Q, R = np.asarray(Q, float), np.asarray(R, float)
        check_weights(Q, R, Q.shape[0], R.shape[0])
        self.Q, self.R, self.Rinv = Q, R, np.linalg.inv(R)
        self.diagnose, self.diagnostics = diagnose, Diagnostics()
        self.fallbacks = 0

    def riccati(self, A: np.ndarray, B: np.ndarray, G: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def reset(self) -> None:
        """Forget what the last run left (warm starts, fallback counts): a run starts afresh."""
        self.fallbacks = 0
        self.diagnostics = Diagnostics()

    def feedback(self, k: int, e: np.ndarray, matrices) -> np.ndarray:
        """u (N m) at control step k for the error e; ``matrices()`` gives the SDC (A, B)."""
        return self.control(e, *matrices())

    def check_grid(self, t: np.ndarray) -> None:
        """Raise ControllerError unless the controller can run on the control instants t."""

    def control(self, e: np.ndarray, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """u (N m) for the error e at the state whose SDC matrices are A, B."""
        RinvBt = self.Rinv @ B.T
        G = B @ RinvBt
        X = self.riccati(A, B, G)
        if self.diagnose:
            self.diagnostics.residual.append(residual(X, A, G, self.Q))
            self.diagnostics.max_real_eig.append(float(np.linalg.eigvals(A - G @ X).real.max()))
        u = -RinvBt @ (X @ e)
        if not np.all(np.isfinite(u)):
            raise ControllerError(f"{self.name}: the control is not finite (e = {e})")
        return u

    def settings(self) -> dict:
        return {"kind": self.name, "Q_diag": np.diag(self.Q).tolist(),
                "R_diag": np.diag(self.R).tolist()}

    def gain_at(self, k: int, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """The feedback gain K (u = -K e at e = 0) at control step k, where the SDC matrices
        are A, B: what the sampled-data check holds over a control period."""
        return self.Rinv @ B.T @ self.riccati(A, B, B @ self.Rinv @ B.T)


class FrozenLQR(Controller):
    """u = -K0 e with K0 = R^-1 B0^T X0 designed once at (A0, B0)."""

    name = "lqr"

    def __init__(self, A0, B0, Q, R, diagnose=False):
        super().__init__(Q, R, diagnose)
        self.X0 = care(A0, B0, self.Q, self.R)
        self.K0 = self.Rinv @ B0.T @ self.X0

    def riccati(self, A, B, G):
        return self.X0

    def gain_at(self, k, A, B):
        return self.K0

    def control(self, e, A, B):
        if self.diagnose:
            self.diagnostics.max_real_eig.append(float(np.linalg.eigvals(A - B @ self.K0).real.max()))
        return -self.K0 @ e

    def feedback(self, k, e, matrices):
        return self.control(e, *matrices()) if self.diagnose else -self.K0 @ e


class ExactSDRE(Controller):
    name = "exact"

    def __init__(self, Q, R, solver: CareSolver = "newton", diagnose=False):
        super().__init__(Q, R, diagnose)
        self.solver = solver
        self.warm = WarmCare(self.Q)

    def riccati(self, A, B, G):
        if self.solver == "scipy":
            return sla.solve_continuous_are(A, B, self.Q, self.R)
        X = self.warm(A, G)
        self.fallbacks = self.warm.fallbacks
        return X

    def reset(self):
        super().reset()
        self.warm = WarmCare(self.Q)

    def settings(self):
        return super().settings() | {"solver": self.solver}


class DiscreteSDRE(Controller):
    """u = -K(x) e with K the DARE gain of the SDC model at x sampled over the control period
    (:mod:`discrete`), solved warm from the last step's gain (Hewer's iteration)."""

    name = "discrete exact"
    discrete = True

    def __init__(self, Q, R, period: float, diagnose=False):
        super().__init__(Q, R, diagnose)
        self.period = period
        self.warm = WarmDare()

    def gain_at(self, k, A, B):
        P, K = self.warm(sampled_problem(A, B, self.Q, self.R, self.period))
        self.fallbacks = self.warm.fallbacks
        return K

    def control(self, e, A, B):
        K = self.gain_at(0, A, B)
        if self.diagnose:  # the DARE residual; the sampled loop's slowest rate ln(rho) / T
            self.diagnostics.residual.append(self.warm.last_residual)
            p = sampled_problem(A, B, self.Q, self.R, self.period)
            rho = np.abs(np.linalg.eigvals(p.Ad - p.Bd @ K)).max()
            self.diagnostics.max_real_eig.append(float(np.log(rho) / self.period))
        u = -K @ e
        if not np.all(np.isfinite(u)):
            raise ControllerError(f"{self.name}: the control is not finite (e = {e})")
        return u

    def riccati(self, A, B, G):
        return self.warm(sampled_problem(A, B, self.Q, self.R, self.period))[0]

    def reset(self):
        super().reset()
        self.warm = WarmDare()

    def settings(self):
        return super().settings() | {"design": "discrete", "control_period_s": self.period}


class DiscreteLQR(FrozenLQR):
    """u = -K0 e with K0 the DARE gain of (A0, B0) sampled over the control period."""

    name = "discrete lqr"
    discrete = True

    def __init__(self, A0, B0, Q, R, period: float, diagnose=False):
        Controller.__init__(self, Q, R, diagnose)
        self.period = period
        self.X0, self.K0 = dare(sampled_problem(A0, B0, self.Q, self.R, period))

    def settings(self):
        return super().settings() | {"design": "discrete", "control_period_s": self.period}


class SeriesSDRE(Controller):
    """Power series about the nearest of several anchors; all anchors share one basis V.

    Online: one scaled coordinate z(A, G) about the first anchor, the nearest anchor by
    ||z - c_a||, f = V^T z - V^T c_a, then one contraction per degree.
    """

    name = "split series"

    def __init__(self, splits: list[Split], Q, R, order: int = 1, max_residual: float = 0.25,
                 diagnose=False):
        super().__init__(Q, R, diagnose)
        self.splits, self.order, self.max_residual = splits, order, max_residual
        self.solutions = [SeriesSolution(s, self.Q, order) for s in splits]
        first = splits[0]
        self.centres = np.array([first.z(s.A0, s.G0) for s in splits])  # (anchors, 2 n^2)
        self.centre_sq = np.einsum("ij,ij->i", self.centres, self.centres)
        self.Vt = np.ascontiguousarray(first.V.T)
        self.Vt_centres = self.centres @ first.V  # (anchors, terms)
        self.exact = WarmCare(self.Q)

    def reset(self):
        super().reset()
        self.exact = WarmCare(self.Q)

    def riccati(self, A, B, G):
        z = self.splits[0].z(A, G)
        i = int(np.argmin(self.centre_sq - 2 * (self.centres @ z))) if len(self.splits) > 1 else 0
        f = self.Vt @ z - self.Vt_centres[i]
        X, ratio = self.solutions[i].evaluate(f)
        if self.diagnose:
            self.diagnostics.ratio.append(ratio)
            self.diagnostics.split_error.append(self.splits[i].error(A, G))
        if self.max_residual is not None and not residual(X, A, G, self.Q) <= self.max_residual:
            self.fallbacks += 1
            return self.exact(A, G)
        return X

    def settings(self):
        return super().settings() | {"order": self.order, "split": self.splits[0].kind,
                                     "terms": self.splits[0].terms, "anchors": len(self.splits),
                                     "max_residual": self.max_residual}


class TrajectorySeries(Controller):
    """K(x) = K0(t_k) + K1(t_k) e to first order in the tracking error (order 0: K0 alone).

    K0 is interpolated linearly in time between anchors, K1 is held from the anchor before.
    """

    name = "trajectory series"

    def __init__(self, model: SDCModel, desired: DesiredTrajectory, Q, R, order: int = 1,
                 spacing: float = 0.02, step: float = 1e-5, diagnose=False):
        super().__init__(Q, R, diagnose)
        if order not in (0, 1):
            raise ControllerError(f"the trajectory series has orders 0 and 1 (got {order}): it "
                                  "expands in the tracking error, whose square the split of A "
                                  "already drops; use expansion = 'split' for higher orders")
        period = float(desired.t[1] - desired.t[0])
        if not spacing >= period:
            raise ControllerError(f"anchor spacing {spacing} s must be >= the control period "
                                  f"{period} s")
        self.order, self.t = order, desired.t.copy()
        self.stride = max(1, int(round(spacing / period)))
        last = len(desired.t) - 1
        anchors = np.append(np.arange(0, last, self.stride), last)
        K0, K1 = _anchor_gains(model, desired, self.Q, self.Rinv, anchors, step)
        self.K0 = _interpolate(K0, anchors, len(desired.t))
        self.K1 = K1 if order == 1 else None

    def gain(self, k: int, e: np.ndarray) -> np.ndarray:
        """K at control step k and error e (m x n)."""
        K0 = self.K0[k]
        return K0 if self.K1 is None else K0 + self.K1[k // self.stride] @ e

    def feedback(self, k, e, matrices):
        K = self.gain(k, e)
        if self.diagnose:
            A, B = matrices()
            self.diagnostics.max_real_eig.append(float(np.linalg.eigvals(A - B @ K).real.max()))
        return -(K @ e)

    def control(self, e, A, B):
        raise ControllerError("the trajectory series needs the control step: call feedback()")

    def gain_at(self, k, A, B):
        return self.K0[k]

    def check_grid(self, t):
        if len(t) != len(self.t) or not np.allclose(t, self.t, rtol=0, atol=1e-9):
            raise ControllerError("this trajectory series was built on another desired motion or "
                                  "control period: build it on the one you simulate")

    def settings(self):
        return super().settings() | {"expansion": "trajectory", "order": self.order,
                                     "anchor_spacing_s": self.stride * float(self.t[1] - self.t[0])}


def matched_gains(model: SDCModel, desired: DesiredTrajectory, Q, R) -> dict:
    """The classical laws' gains from the SDRE's closed loop at the start of the task.

    K0 = R^-1 B0^T X0 is the LQR at x_d(0) (the exact SDRE's first gain); its closed loop
    A0 - B0 K0 is [[0, I], [-Kp, -Kd]] in joint-acceleration terms (B0 = [0; M^-1]). Returns Kp,
    Kd (1/s^2, 1/s per joint: full matrices, so the poles are exactly the LQR's), the torque
    gains Kp' = M0 Kp, Kd' = M0 Kd (N m per rad, N m s per rad) at M0 = M^(q_d(0)), and the
    closed-loop poles (rad/s).
    """
    qd, vd, ad = desired.q[0], desired.v[0], desired.a[0]
    A0, B0 = model.matrices(qd, vd, qd, vd, ad)
    X0 = care(A0, B0, Q, R)
    Acl = A0 - B0 @ (np.linalg.solve(R, B0.T) @ X0)
    nc = model.nc
    Kp, Kd = -Acl[nc:, :nc], -Acl[nc:, nc:]
    M0 = pin.crba(model.model, model.data, qd)[model.block]
    M0 = np.triu(M0) + np.triu(M0, 1).T
    return {"Kp": Kp, "Kd": Kd, "Kp_torque": M0 @ Kp, "Kd_torque": M0 @ Kd,
            "poles": np.linalg.eigvals(Acl)}


class _ClassicalLaw(Controller):
    """A law that reads the measured state: u = law(x) - law(x_d), added to the feedforward
    law(x_d) on the controller's model (the simulation records that as tau_ff), so the torque is
    law(x) whatever the split."""

    rule = ("gains matched to the SDRE's closed loop at t = 0: A0 - B0 K0 = [[0, I], [-Kp, -Kd]] "
            "(K0 the LQR at x_d(0) with the case's Q, R)")

    def __init__(self, model: SDCModel, desired: DesiredTrajectory, Q, R, diagnose=False):
        super().__init__(Q, R, diagnose)
        self.model, self.desired = model, desired
        self.ic, self.nc = model.ic, model.nc
        self.gains = matched_gains(model, desired, self.Q, self.R)
        self.reference = np.array([self.law_at_desired(k) for k in range(len(desired.t))])

    def law_at_desired(self, k: int) -> np.ndarray:
        raise NotImplementedError

    def law(self, k: int, q, v, e) -> np.ndarray:
        raise NotImplementedError

    def feedback(self, k, e, matrices):
        d = self.desired
        q, v = self.model.perturbed(d.q[k], d.v[k], e)
        u = self.law(k, q, v, e) - self.reference[k]
        if not np.all(np.isfinite(u)):
            raise ControllerError(f"{self.name}: the control is not finite (e = {e})")
        return u

    def control(self, e, A, B):
        raise ControllerError(f"{self.name} needs the control step: call feedback()")

    def riccati(self, A, B, G):
        raise ControllerError(f"{self.name} solves no Riccati equation")

    def check_grid(self, t):
        if len(t) != len(self.desired.t) or not np.allclose(t, self.desired.t, rtol=0, atol=1e-9):
            raise ControllerError(f"this {self.name} law was built on another desired motion or "
                                  "control period: build it on the one you simulate")

    def settings(self):
        poles = self.gains["poles"]
        return super().settings() | {
            "gain_rule": self.rule, "Kp_diag": np.diag(self.gains["Kp"]).tolist(),
            "Kd_diag": np.diag(self.gains["Kd"]).tolist(),
            "pole_frequencies_rad_s": np.sort(np.abs(poles)).tolist(),
            "pole_damping": (-poles.real / np.abs(poles))[np.argsort(np.abs(poles))].tolist()}


class ComputedTorque(_ClassicalLaw):
    """u = M^(q) (a_d - Kp e_q - Kd e_v) + h^(q, v): one RNEA at the measured state with the
    commanded acceleration (a prescribed base keeps its own)."""

    name = "computed_torque"

    def law_at_desired(self, k):
        d, m = self.desired, self.model
        return pin.rnea(m.model, m.data, d.q[k], d.v[k], d.a[k])[self.ic].copy()

    def gain_at(self, k, A, B):
        """M(q) [Kp, Kd], M from B's lower block: the loop [[0, I], [-Kp, -Kd]]."""
        return np.linalg.solve(B[self.nc:], np.hstack([self.gains["Kp"], self.gains["Kd"]]))

    def law(self, k, q, v, e):
        m, nc = self.model, self.nc
        a = self.desired.a[k].copy()
        a[self.ic] -= self.gains["Kp"] @ e[:nc] + self.gains["Kd"] @ e[nc:]
        return pin.rnea(m.model, m.data, q, v, a)[self.ic]

    def settings(self):
        return super().settings() | {"law": "M(q) (a_d - Kp e_q - Kd e_v) + h(q, v)"}


class PDGravity(_ClassicalLaw):
    """u = g^(q) - Kp' e_q - Kd' e_v, constant torque gains Kp' = M0 Kp, Kd' = M0 Kd."""

    name = "pd_gravity"

    def law_at_desired(self, k):
        m = self.model
        return pin.computeGeneralizedGravity(m.model, m.data, self.desired.q[k])[self.ic].copy()

    def gain_at(self, k, A, B):
        return np.hstack([self.gains["Kp_torque"], self.gains["Kd_torque"]])

    def law(self, k, q, v, e):
        m, nc = self.model, self.nc
        g = pin.computeGeneralizedGravity(m.model, m.data, q)[self.ic]
        return g - self.gains["Kp_torque"] @ e[:nc] - self.gains["Kd_torque"] @ e[nc:]

    def settings(self):
        return super().settings() | {
            "law": "g(q) - Kp' e_q - Kd' e_v, Kp' = M(q_d(0)) Kp, Kd' = M(q_d(0)) Kd",
            "Kp_torque_diag": np.diag(self.gains["Kp_torque"]).tolist(),
            "Kd_torque_diag": np.diag(self.gains["Kd_torque"]).tolist()}


def _anchor_gains(model: SDCModel, desired: DesiredTrajectory, Q, Rinv, anchors, step):
    """K0 (a, m, n) and K1 (a, m, n, n) at the anchor samples, by central differences in e (the
    SDC matrices of every anchor's 1 + 2 n states at once, from :func:`_anchor_terms`)."""
    n = model.n
    errors = np.concatenate([np.zeros((1, n)), np.eye(n) * step, -np.eye(n) * step])
    A, B = matrices_from(model, _anchor_terms(model, desired, anchors, errors))
    A, B = A.reshape(len(anchors), len(errors), n, n), B.reshape(len(anchors), len(errors), n, -1)
    dA = (A[:, 1: n + 1] - A[:, n + 1:]) / (2 * step)
    dB = (B[:, 1: n + 1] - B[:, n + 1:]) / (2 * step)
    warm = WarmCare(Q)
    X0 = np.array([warm(A0, B0 @ Rinv @ B0.T) for A0, B0 in zip(A[:, 0], B[:, 0])])
    return first_order_gains(X0, A[:, 0], B[:, 0], dA, dB, Rinv)


ANCHOR_TERMS: dict = {}  # the last anchors' Pinocchio terms at 0 kg and per kg of payload


def _anchor_terms(model: SDCModel, desired: DesiredTrajectory, anchors, errors):
    """:func:`sdc.stacked_terms` at each anchor's states (the errors about its desired state).

    They are affine in the payload's mass (its shape, centre of mass and frame kept): those at
    0 kg and per kg are kept for the last anchors and payload shape, so that the series of the
    other masses of a search or a curve cost no Pinocchio call (the terms of a mass m are
    T(0) + m (T(1) - T(0)), equal to its own to rounding)."""
    rows = np.repeat(anchors, len(errors))
    qd, vd, ad = desired.q[rows], desired.v[rows], desired.a[rows]
    E = np.tile(errors, (len(anchors), 1))
    q, v = (np.array(x) for x in zip(*[model.perturbed(*d, e) for d, e in zip(zip(qd, vd), E)]))
    robot, payload = model.robot, model.robot.payload

    def terms(m: SDCModel):
        return stacked_terms(m, q, v, qd, vd, ad)

    if payload is None or (payload.inertia is not None and not payload.mass > 0):
        return terms(model)
    key = (id(robot.unloaded_model), robot.frame_id, repr(payload.with_mass(1.0)), id(desired),
           anchors.tobytes(), errors.tobytes(), model.nodes.tobytes())
    found = ANCHOR_TERMS.get(key)
    if found is None:
        at = [terms(SDCModel(robot.with_payload(payload.with_mass(mass)), nodes=len(model.nodes)))
              for mass in (0.0, 1.0)]
        slopes = tuple(one - zero for zero, one in zip(*at))
        found = (at[0], slopes, robot.unloaded_model, desired)  # the objects keep the key's ids
        ANCHOR_TERMS.clear()
        ANCHOR_TERMS[key] = found
    zero, slopes = found[:2]
    return tuple(z + payload.mass * s for z, s in zip(zero, slopes))


def _interpolate(values: np.ndarray, at: np.ndarray, count: int) -> np.ndarray:
    """Linear interpolation in the sample index of values (a, ...) known at samples ``at``."""
    k = np.arange(count)
    flat = values.reshape(len(at), -1)
    return np.stack([np.interp(k, at, column) for column in flat.T], axis=-1).reshape(
        (count,) + values.shape[1:])


def sample_matrices(model: SDCModel, desired: DesiredTrajectory, R: np.ndarray,
                    count: int = 60, spread: float = 0.0, seed: int = 0):
    """A, B, G at ``count`` samples of the desired trajectory (errors of size ``spread`` added)."""
    rng = np.random.default_rng(seed)
    Rinv = np.linalg.inv(R)
    ks = np.linspace(0, len(desired.t) - 1, count).astype(int)
    As, Bs, Gs = [], [], []
    for k in ks:
        q, v = desired.q[k].copy(), desired.v[k].copy()
        if spread:
            q[model.ic] += spread * rng.normal(size=model.nc)
            v[model.ic] += 10 * spread * rng.normal(size=model.nc)
        A, B = model.matrices(q, v, desired.q[k], desired.v[k], desired.a[k])
        As.append(A)
        Bs.append(B)
        Gs.append(B @ Rinv @ B.T)
    return np.array(As), np.array(Bs), np.array(Gs)


def build_controller(spec: ControllerSpec, model: SDCModel, desired: DesiredTrajectory, Q, R,
                     diagnose: bool = False) -> Controller:
    """The controller ``spec`` describes, for ``model`` along ``desired`` with weights Q, R."""
    Q, R = np.asarray(Q, float), np.asarray(R, float)
    check_weights(Q, R, model.n, model.nc)
    period = float(desired.t[1] - desired.t[0])  # the desired motion is sampled at it
    if spec.kind == "exact":
        if spec.design == "discrete":
            return DiscreteSDRE(Q, R, period, diagnose)
        return ExactSDRE(Q, R, spec.solver, diagnose)
    if spec.kind == "computed_torque":
        return ComputedTorque(model, desired, Q, R, diagnose)
    if spec.kind == "pd_gravity":
        return PDGravity(model, desired, Q, R, diagnose)
    if spec.kind == "series" and spec.expansion == "trajectory":
        return TrajectorySeries(model, desired, Q, R, spec.order, spec.spacing, diagnose=diagnose)
    As, Bs, Gs = sample_matrices(model, desired, R, count=max(60, 8 * spec.anchors))
    if spec.kind == "lqr":
        if spec.design == "discrete":
            return DiscreteLQR(As.mean(0), Bs.mean(0), Q, R, period, diagnose)
        return FrozenLQR(As.mean(0), Bs.mean(0), Q, R, diagnose)
    if spec.split == "exact":
        sp = exact_split(As, Gs, np.arange(model.nc, model.n))
    else:
        sp = compact_split(As, Gs, spec.split_tol)
    groups = np.array_split(np.arange(len(As)), spec.anchors)
    splits = [recentred(sp, As[g].mean(0), Gs[g].mean(0)) for g in groups]
    return SeriesSDRE(splits, Q, R, spec.order, spec.max_residual, diagnose)


def riccati_of(controller: Controller, A, B) -> np.ndarray:
    """The X a controller would use at (A, B), for comparisons."""
    G = B @ controller.Rinv @ B.T
    return controller.riccati(A, B, G)


def exact_riccati(A, B, Q, R) -> np.ndarray:
    """Independent exact solve at one state (scipy's CARE)."""
    return care_g(A, B @ np.linalg.solve(R, B.T), Q)
