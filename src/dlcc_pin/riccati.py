"""Riccati and Lyapunov kernels: a robust CARE solve, residuals, and a fast warm-started solve.

Conventions: the CARE is  X A + A^T X - X G X + Q = 0  with G = B R^-1 B^T; a Lyapunov equation
is  Acl^T X + X Acl + C = 0  (note the sign: C is on the left-hand side).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla
from scipy.linalg import blas, lapack

from .errors import ControllerError

gemm, nrm2 = blas.dgemm, blas.dnrm2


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
    return blas.dnrm2(M.ravel(order="K"))


def _no_sort(re, im):
    return 0


def lyapunov(Acl: np.ndarray, C: np.ndarray) -> np.ndarray:
    """X with Acl^T X + X Acl + C = 0."""
    return SchurLyapunov(Acl).solve(C)


def _fortran(M: np.ndarray) -> tuple[np.ndarray, int]:
    """(F-contiguous array, transpose flag) giving M to BLAS without a copy when M is contiguous."""
    return (M.T, 1) if M.flags.c_contiguous else (M, 0)


class _DenseInverse:
    """The inverse of the Lyapunov operator D -> Acl^T D + D Acl of one closed loop, on symmetric
    matrices, as a dense (n^2, n^2) matrix: one solve is one matrix-vector product.

    Built from the n (n + 1) / 2 square matrix of the operator restricted to symmetric D (its LU
    inverse), with rows and columns duplicated so that it reads and writes whole n x n matrices.
    Costs O(n^6) to build, O(n^4) to apply: for small n only (see ``DENSE_MAX``).
    """

    def __init__(self, n: int):
        self.n = n
        upper = np.triu_indices(n)
        k = np.empty((n, n), dtype=np.intp)
        k[upper] = k[upper[::-1]] = np.arange(len(upper[0]))
        self.upper = upper[0] * n + upper[1]  # the upper triangle in a raveled n x n matrix
        self.lower = upper[1] * n + upper[0]  # and its mirror image
        self.upper_rows = self.upper[:, None]
        self.diagonal = np.flatnonzero(upper[0] == upper[1])
        self.sym = k.ravel()  # entry (i, j) of a raveled matrix -> its symmetric coordinate
        self.half = np.where(np.eye(n, dtype=bool).ravel(), -1.0, -0.5)  # sign and duplication
        self.eye = np.eye(n)
        self.M: np.ndarray | None = None

    def refresh(self, Acl: np.ndarray) -> bool:
        n = self.n
        L = np.einsum("mk,pl->klmp", Acl, self.eye) + np.einsum("km,pl->klmp", self.eye, Acl)
        L = L.reshape(n * n, n * n)
        Ls = L[self.upper_rows, self.upper] + L[self.upper_rows, self.lower]  # D_ij = D_ji
        Ls[:, self.diagonal] *= 0.5
        lu, piv, info = lapack.dgetrf(Ls, overwrite_a=1)
        if info != 0:
            return False
        inv, info = lapack.dgetri(lu, piv, overwrite_lu=1)
        if info != 0 or not np.all(np.isfinite(inv)):
            return False
        self.M = inv[self.sym][:, self.sym] * self.half
        return True

    def solve(self, C: np.ndarray) -> np.ndarray:
        """D with Acl^T D + D Acl + C = 0 for a symmetric contiguous C (D exactly symmetric)."""
        return (self.M @ C.ravel(order="K")).reshape(self.n, self.n)


class _SchurInverse:
    """The same solve by one real Schur decomposition of the closed loop (Bartels-Stewart)."""

    def __init__(self, n: int):
        self.T: np.ndarray | None = None

    def refresh(self, Acl: np.ndarray) -> bool:
        T, _, wr, _, Z, _, info = lapack.dgees(_no_sort, Acl)
        if info != 0 or not np.all(np.isfinite(T)):
            return False
        self.T, self.Z = T, Z
        return True

    def solve(self, C: np.ndarray) -> np.ndarray:
        Z = self.Z
        Y, scale, info = lapack.dtrsyl(self.T, self.T, -(Z.T @ C @ Z), trana="T")
        if scale != 1.0:
            Y /= scale
        D = Z @ Y @ Z.T
        return (D + D.T) / 2


DENSE_MAX = 16  # states up to which the dense inverse beats the Schur solve (O(n^4) vs O(n^3))
_PREDICTORS = 4  # extrapolation orders 0 (the last X) to 3 (cubic)


class WarmCare:
    """Fast CARE solves for a sequence of (A, G): preconditioned Newton from a predicted X.

    Each call:

    1. predicts X by extrapolating the last solutions, with the order (0: the last X, 1: linear,
       2: quadratic, 3: cubic) whose past predictions were best (a running mean of the log of
       each order's prediction error, i.e. the next backward difference): cubic on a smooth
       sequence, the last X when the states jump at random (extrapolating noise amplifies it);
    2. computes the residual Res = XA + A^T X - XGX + Q exactly and stops as soon as
       ||Res|| <= tol (||Q|| + ||XGX||) (Frobenius; stricter than :func:`residual`, whose
       denominator also has 2 ||XA||);
    3. otherwise corrects X by D with Acl0^T D + D Acl0 + Res = 0, where Acl0 is a closed loop
       A - G X met earlier: a Newton step whose Jacobian is kept from an earlier state (the
       chord method), so that no Schur decomposition is needed at this state. For n <=
       ``DENSE_MAX`` the inverse of the Lyapunov operator of Acl0 is stored as a dense matrix
       and a correction is one matrix-vector product; above, one real Schur form of Acl0 is
       kept (dtrsyl). When a correction shrinks the residual by less than ``rate``, Acl0 is
       taken at the current X (the next correction is then an exact Newton step).

    Acceptance also needs a closed loop that is Hurwitz, certified without eigenvalues: with
    W = Q + XGX - Res = -(Acl^T X + X Acl), X > 0 and W > 0 (both by a Cholesky factorization)
    make x^T X x a Lyapunov function of A - G X. When the certificate does not apply (W or X
    only semi-definite) the eigenvalues decide. When the residual is still above ``tol`` after
    ``max_steps`` corrections, or a closed loop is not Hurwitz, the robust solve
    (:func:`care_g`) takes over and ``fallbacks`` counts it.

    Counters: ``steps`` (corrections), ``refreshes`` (closed loops inverted), ``fallbacks``;
    ``last_residual`` is the relative residual of the last X (in the sense above).
    """

    def __init__(self, Q: np.ndarray, tol: float = 1e-10, max_steps: int = 12, *,
                 rate: float = 0.25, dense: bool | None = None):
        self.Q, self.tol, self.max_steps, self.rate = Q, tol, max_steps, rate
        self.n = n = Q.shape[0]
        self.Q_norm = float(np.linalg.norm(Q))
        self.Q_half = np.asfortranarray(Q / 2)
        self.Q_full = np.asfortranarray(Q)
        dense = n <= DENSE_MAX if dense is None else dense
        self.inverse = (_DenseInverse if dense else _SchurInverse)(n)
        self.fallbacks = self.steps = self.refreshes = 0
        self.last_residual = np.nan
        self.reset()

    def reset(self) -> None:
        """Forget the past solutions (the next call solves from scratch)."""
        self.X: np.ndarray | None = None
        # sums[k]: the backward differences of orders 1..k of X added up (sums[0] = 0), so that
        # X + sums[k] extrapolates with order k; depth: how many orders have a score.
        self.sums = [np.zeros((self.n, self.n))]
        self.depth = 0
        self.scores = [0.0] * _PREDICTORS  # running mean of log ||prediction error||, per order
        self.ready = False  # an inverse operator of an earlier closed loop is stored
        self._mean: float | None = None  # running mean of the corrections per call since then
        self._least = 0.0  # its least value since then

    def __call__(self, A: np.ndarray, G: np.ndarray) -> np.ndarray:
        if self.X is not None and self.ready:
            X = self._solve(A, G)
            if X is not None:
                return X
            self.fallbacks += 1
        X = care_g(A, G, self.Q, max(self.tol, 1e-8))
        self.ready = self._refresh(A - G @ X)
        self.depth = 0  # a jump: extrapolating it would mislead the next predictions
        return self._accept(X, _relative(X, A, G, self.Q, self.Q_norm))

    def _solve(self, A, G) -> np.ndarray | None:
        depth, X = self.depth, self.X
        if depth > 1:
            order = min(range(depth), key=self.scores.__getitem__)
            if order:
                X = X + self.sums[order]
        Af, ta = _fortran(A)
        Gf, tg = _fortran(G)
        tol, Q_half, Q_norm, solve = self.tol, self.Q_half, self.Q_norm, self.inverse.solve
        previous, refreshes = np.inf, 2
        for used in range(self.max_steps + 1):
            Xf, tx = (X.T, 1) if X.flags.c_contiguous else (X, 0)
            GX = gemm(1.0, Gf, Xf, trans_a=tg, trans_b=tx)
            half_XGX = gemm(0.5, Xf, GX, trans_a=tx)
            S = gemm(1.0, Xf, Af, 1.0, Q_half, trans_a=tx, trans_b=ta)  # XA + Q/2
            S -= half_XGX
            Res = S + S.T
            res = nrm2(Res.ravel(order="K")) / (Q_norm + 2 * nrm2(half_XGX.ravel(order="K")))
            if res <= tol:
                # Stabilizing? X > 0 and W = -(Acl^T X + X Acl) > 0 (Lyapunov), else eigenvalues.
                W = self.Q_full - Res
                W += half_XGX
                W += half_XGX
                if not (lapack.dpotrf(Xf)[1] == 0 and lapack.dpotrf(W)[1] == 0
                        or np.linalg.eigvals(A - GX).real.max() < 0):
                    return None
                self._track(used, A, GX)
                return self._accept(X, res)
            if res > self.rate * previous:  # slow: take the current closed loop
                if refreshes == 0 or not self._refresh(A - GX):
                    return None
                refreshes -= 1
            previous = res
            X = X + solve(Res)
            self.steps += 1
        return None

    def _track(self, used: int, A, GX) -> None:
        """Refresh the stored closed loop once it costs one correction per call more than at first.

        (The corrections per call grow as the states drift away from where it was taken.)
        """
        if self._mean is None:
            self._mean = self._least = float(used)
            return
        self._mean = 0.9 * self._mean + 0.1 * used
        self._least = min(self._least, self._mean)
        if self._mean > self._least + 1:
            self._refresh(A - GX)

    def _refresh(self, Acl: np.ndarray) -> bool:
        self.refreshes += 1
        self._mean = None
        return self.inverse.refresh(Acl)

    def _accept(self, X: np.ndarray, res: float) -> np.ndarray:
        if self.X is not None:
            # The backward difference of order p + 1 of X is the error of the prediction of
            # order p: the log of its norm (floored at the accuracy of X) updates that score.
            known, depth = self.depth, min(self.depth + 1, _PREDICTORS)
            sums, scores = self.sums, self.scores
            step = X - self.X
            floor = (self.tol * nrm2(X.ravel(order="K"))) ** 2 + 1e-300
            new_sums = [sums[0], step]
            for order in range(depth):
                error = step - sums[order] if order else step
                if 0 < order < _PREDICTORS - 1:
                    new_sums.append(new_sums[-1] + error)
                log = 0.5 * math.log(nrm2(error.ravel(order="K")) ** 2 + floor)
                scores[order] = 0.7 * scores[order] + 0.3 * log if order < known else log
            self.sums, self.depth = new_sums, depth
        self.X, self.last_residual = X, res
        return X


def _relative(X, A, G, Q, Q_norm) -> float:
    """||XA + A^T X - XGX + Q|| / (||Q|| + ||XGX||), WarmCare's measure (>= residual())."""
    XA, XGX = X @ A, X @ G @ X
    return float(np.linalg.norm(XA + XA.T - XGX + Q) / (Q_norm + np.linalg.norm(XGX)))
