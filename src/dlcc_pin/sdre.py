"""Controllers on the SDC model, behind one interface: u = -R^-1 B(x)^T X(x) e.

* ``lqr``: X frozen at the ARE solution of (A0, G0), the baseline.
* ``exact``: X(x) from the CARE at every control step (eqs. 4-5), warm-started Newton-Kleinman
  (``solver="newton"``) or scipy's solver from scratch (``solver="scipy"``).
* ``series``: the power series of :mod:`series` (eqs. 16-20 at order 1) about the nearest of
  ``anchors`` centres (A0, G0) taken along the task (1 anchor is the paper's method), falling back
  to the exact solve, counted, when the relative Riccati residual of the series' X exceeds
  ``max_residual``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from .errors import ControllerError
from .ik import DesiredTrajectory
from .riccati import WarmCare, care, care_g, check_weights, residual
from .sdc import SDCModel
from .series import SeriesSolution
from .split import Split, compact_split, exact_split, recentred

CONTROLLERS = ("lqr", "exact", "series")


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

    def __init__(self, Q: np.ndarray, R: np.ndarray, diagnose: bool = False):
        Q, R = np.asarray(Q, float), np.asarray(R, float)
        check_weights(Q, R, Q.shape[0], R.shape[0])
        self.Q, self.R, self.Rinv = Q, R, np.linalg.inv(R)
        self.diagnose, self.diagnostics = diagnose, Diagnostics()
        self.fallbacks = 0

    def riccati(self, A: np.ndarray, B: np.ndarray, G: np.ndarray) -> np.ndarray:
        raise NotImplementedError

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

    def fastest_mode(self, A: np.ndarray, B: np.ndarray) -> float:
        """|lambda| (rad/s) of the fastest closed-loop mode at (A, B)."""
        K = self.Rinv @ B.T @ self.riccati(A, B, B @ self.Rinv @ B.T)
        return float(np.abs(np.linalg.eigvals(A - B @ K)).max())


class FrozenLQR(Controller):
    """u = -K0 e with K0 = R^-1 B0^T X0 designed once at (A0, B0)."""

    name = "lqr"

    def __init__(self, A0, B0, Q, R, diagnose=False):
        super().__init__(Q, R, diagnose)
        self.X0 = care(A0, B0, self.Q, self.R)
        self.K0 = self.Rinv @ B0.T @ self.X0

    def riccati(self, A, B, G):
        return self.X0

    def fastest_mode(self, A, B):
        return float(np.abs(np.linalg.eigvals(A - B @ self.K0)).max())

    def control(self, e, A, B):
        if self.diagnose:
            self.diagnostics.max_real_eig.append(float(np.linalg.eigvals(A - B @ self.K0).real.max()))
        return -self.K0 @ e


class ExactSDRE(Controller):
    name = "exact"

    def __init__(self, Q, R, solver: str = "newton", diagnose=False):
        super().__init__(Q, R, diagnose)
        if solver not in ("newton", "scipy"):
            raise ControllerError(f"unknown CARE solver '{solver}'; choose newton or scipy")
        self.solver = solver
        self.warm = WarmCare(self.Q)

    def riccati(self, A, B, G):
        if self.solver == "scipy":
            return sla.solve_continuous_are(A, B, self.Q, self.R)
        X = self.warm(A, G)
        self.fallbacks = self.warm.fallbacks
        return X

    def settings(self):
        return super().settings() | {"solver": self.solver}


class SeriesSDRE(Controller):
    """Power series about the nearest of several anchors; all anchors share one basis V.

    Online: one scaled coordinate z(A, G) about the first anchor, the nearest anchor by
    ||z - c_a||, f = V^T z - V^T c_a, then one contraction per degree.
    """

    name = "series"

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


def build_controller(kind: str, model: SDCModel, desired: DesiredTrajectory, Q, R, *,
                     order: int = 1, split: str = "exact", split_tol: float = 1e-3,
                     solver: str = "newton", anchors: int = 16, max_residual: float = 0.25,
                     diagnose: bool = False) -> Controller:
    """A controller of ``kind`` (lqr, exact, series) for ``model`` along ``desired``."""
    if kind not in CONTROLLERS:
        raise ControllerError(f"unknown controller '{kind}'; choose one of {', '.join(CONTROLLERS)}")
    Q, R = np.asarray(Q, float), np.asarray(R, float)
    check_weights(Q, R, model.n, model.nc)
    if kind == "exact":
        return ExactSDRE(Q, R, solver, diagnose)
    As, Bs, Gs = sample_matrices(model, desired, R, count=max(60, 8 * anchors))
    if kind == "lqr":
        return FrozenLQR(As.mean(0), Bs.mean(0), Q, R, diagnose)
    if split == "exact":
        sp = exact_split(As, Gs, np.arange(model.nc, model.n))
    elif split == "compact":
        sp = compact_split(As, Gs, split_tol)
    else:
        raise ControllerError(f"unknown split '{split}'; choose exact or compact")
    if anchors < 1:
        raise ControllerError(f"the series needs >= 1 anchor, got {anchors}")
    groups = np.array_split(np.arange(len(As)), anchors)
    splits = [recentred(sp, As[g].mean(0), Gs[g].mean(0)) for g in groups]
    return SeriesSDRE(splits, Q, R, order, max_residual, diagnose)


def riccati_of(controller: Controller, A, B) -> np.ndarray:
    """The X a controller would use at (A, B), for comparisons."""
    G = B @ controller.Rinv @ B.T
    return controller.riccati(A, B, G)


def exact_riccati(A, B, Q, R) -> np.ndarray:
    """Independent exact solve at one state (scipy's CARE)."""
    return care_g(A, B @ np.linalg.solve(R, B.T), Q)
