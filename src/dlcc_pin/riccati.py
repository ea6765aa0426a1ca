"""Riccati and Lyapunov kernels: a robust CARE solve, residuals, and a fast warm-started solve.

Conventions: the CARE is  X A + A^T X - X G X + Q = 0  with G = B R^-1 B^T; a Lyapunov equation
is  Acl^T X + X Acl + C = 0  (note the sign: C is on the left-hand side).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from scipy.linalg import blas, lapack

from .errors import ControllerError


def check_weights(Q: np.ndarray, R: np.ndarray, n: int, m: int) -> None:
    """Q (n x n) symmetric positive semi-definite, R (m x m) symmetric positive definite."""
    for name, W, size in (("Q", Q, n), ("R", R, m)):
        if W.shape != (size, size):
            raise ControllerError(f"{name} must be {size} x {size}, got {W.shape}")
        if not np.all(np.isfinite(W)) or not np.allclose(W, W.T, atol=1e-12 * (1 + abs(W).max())):
            raise ControllerError(f"{name} must be finite and symmetric")
    if np.linalg.eigvalsh(Q).min() < -1e-12 * (1 + abs(Q).max()):
        raise ControllerError("Q must be positive semi-definite (an eigenvalue is negative)")
    if np.linalg.eigvalsh(R).min() <= 0:
        raise ControllerError("R must be positive definite (an eigenvalue is <= 0)")


def residual(X, A, G, Q) -> float:
    """Relative CARE residual ||XA + A^T X - XGX + Q|| / (||XA|| + ||A^T X|| + ||XGX|| + ||Q||)."""
    XA, XGX = X @ A, X @ G @ X
    num = np.linalg.norm(XA + XA.T - XGX + Q)
    return float(num / (2 * np.linalg.norm(XA) + np.linalg.norm(XGX) + np.linalg.norm(Q)))


def factor(G: np.ndarray) -> np.ndarray:
    """F with F F^T = G for a positive semi-definite G (negative round-off clipped)."""
    w, V = np.linalg.eigh((G + G.T) / 2)
    keep = w > 1e-14 * max(w.max(), 1e-300)
    return V[:, keep] * np.sqrt(w[keep])


def unstabilizable_states(A, B, tol: float = 1e-9) -> list[tuple[complex, int]]:
    """PBH test: (eigenvalue, state index most involved) of each mode B cannot reach, Re >= 0."""
    w, VL = sla.eig(A, left=True, right=False)
    bad = []
    scale = 1 + np.linalg.norm(B)
    for lam, vec in zip(w, VL.T):
        if lam.real >= -tol and np.linalg.norm(vec.conj() @ B) < tol * scale:
            bad.append((complex(lam), int(np.argmax(abs(vec)))))
    return bad


def care(A, B, Q, R, tol: float = 1e-8) -> np.ndarray:
    """Stabilizing solution of the CARE, checked. Raises ControllerError if there is none."""
    try:
        X = sla.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ControllerError(_no_solution(A, B, str(exc))) from None
    G = B @ np.linalg.solve(R, B.T)
    res = residual(X, A, G, Q)
    for _ in range(3):  # Newton polishing when scipy's Schur method is short of tol
        if not np.isfinite(res) or res <= tol:
            break
        X = lyapunov(A - G @ X, Q + X @ G @ X)
        res = residual(X, A, G, Q)
    if not np.isfinite(res) or res > tol:
        raise ControllerError(_no_solution(A, B, f"residual {res:.1e}"))
    return (X + X.T) / 2


def care_g(A, G, Q, tol: float = 1e-8) -> np.ndarray:
    """CARE given G = B R^-1 B^T directly."""
    F = factor(G)
    return care(A, F, Q, np.eye(F.shape[1]), tol)


def _no_solution(A, B, why: str) -> str:
    bad = unstabilizable_states(A, B)
    if bad:
        modes = ", ".join(f"eigenvalue {lam.real:+.3g}{lam.imag:+.3g}j (state {i})" for lam, i in bad)
        return (f"(A, B) is not stabilizable: the input cannot reach {modes}; check that every "
                "controlled joint has an actuator and that M(q) is not singular")
    return f"the Riccati equation has no stabilizing solution ({why}); check Q, R and (A, B)"


class SchurLyapunov:
    """Solves Acl^T X + X Acl + C = 0 for many C with one real Schur decomposition of Acl."""

    def __init__(self, Acl: np.ndarray):
        T, _, _, _, Z, _, info = lapack.dgees(_no_sort, Acl)
        if info != 0:
            raise ControllerError(f"Schur decomposition failed (LAPACK info {info})")
        self.T, self.Z = T, Z

    def solve(self, C: np.ndarray) -> np.ndarray:
        Z = self.Z
        Y, scale, info = lapack.dtrsyl(self.T, self.T, -(Z.T @ C @ Z), trana="T")
        if info < 0:
            raise ControllerError(f"Sylvester solve failed (LAPACK info {info})")
        X = Z @ (Y / scale) @ Z.T
        return (X + X.T) / 2


def _norm(M: np.ndarray) -> float:
    """Frobenius norm of a contiguous matrix (BLAS dnrm2: a fifth of numpy.linalg.norm's cost)."""
    return blas.dnrm2(M.ravel())


def _no_sort(re, im):
    return 0


def lyapunov(Acl: np.ndarray, C: np.ndarray) -> np.ndarray:
    """X with Acl^T X + X Acl + C = 0."""
    return SchurLyapunov(Acl).solve(C)


class WarmCare:
    """Fast CARE solves for a sequence of slowly varying (A, G): warm-started Newton-Kleinman.

    Each call starts from the linear extrapolation of the last two solutions; each Newton step is
    one Lyapunov solve (dgees + dtrsyl). After a step from X to X+ the residual is exactly
    -(X+ - X) G (X+ - X), so the check costs two products, or none when its bound
    ||X+ - X||^2 ||G|| (Frobenius) already passes. When it stays above ``tol`` (relative
    to ||Q|| + ||X G X||, which is stricter than :func:`residual`) after ``max_steps``, or the
    closed loop is not Hurwitz, the robust solve takes over and ``fallbacks`` counts it.
    """

    def __init__(self, Q: np.ndarray, tol: float = 1e-10, max_steps: int = 4):
        self.Q, self.tol, self.max_steps = Q, tol, max_steps
        self.Q_norm = float(np.linalg.norm(Q))
        self.X: np.ndarray | None = None
        self.X_before: np.ndarray | None = None
        self.fallbacks = 0
        self.steps = 0
        self.last_residual = np.nan

    def __call__(self, A: np.ndarray, G: np.ndarray) -> np.ndarray:
        if self.X is not None:
            X = self.X if self.X_before is None else 2 * self.X - self.X_before
            G_norm = _norm(G)
            for _ in range(self.max_steps):
                GX = G @ X
                T, _, wr, _, Z, _, info = lapack.dgees(_no_sort, A - GX)
                if info != 0 or wr.max() >= 0:
                    break
                XGX = X @ GX
                Y, scale, _ = lapack.dtrsyl(T, T, -(Z.T @ (self.Q + XGX) @ Z), trana="T")
                X_new = (Z @ Y) @ Z.T
                if scale != 1.0:
                    X_new /= scale
                D = X_new - X
                self.steps += 1
                scale = self.Q_norm + _norm(XGX)
                res = _norm(D) ** 2 * G_norm / scale  # >= ||D G D|| / scale: skip the products
                if res > self.tol:
                    res = _norm(D @ G @ D) / scale
                X = X_new
                if res <= self.tol:
                    return self._accept((X + X.T) / 2, res)
        if self.X is not None:
            self.fallbacks += 1
        X = care_g(A, G, self.Q, max(self.tol, 1e-8))
        return self._accept(X, residual(X, A, G, self.Q))

    def _accept(self, X: np.ndarray, res: float) -> np.ndarray:
        self.X_before, self.X, self.last_residual = self.X, X, res
        return X

    def reset(self) -> None:
        self.X = self.X_before = None
