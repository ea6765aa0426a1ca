"""Riccati and Lyapunov kernels: a robust CARE solve, residuals, and a fast warm-started solve.

* :func:`care` / :func:`care_g`: scipy's solution, refined by Newton steps and accepted by
  :func:`check_solution` (stabilizing, and a residual within what the problem's conditioning
  allows); a refusal says which check failed and by how much.
* :class:`WarmCare`: a sequence of CAREs (one per control step) by Newton steps whose Jacobian
  is kept from an earlier state, from an extrapolated X; every X it returns has its residual
  checked and a stabilizing closed loop.

Conventions: the CARE is  X A + A^T X - X G X + Q = 0  with G = B R^-1 B^T; a Lyapunov equation
is  Acl^T X + X Acl + C = 0  (note the sign: C is on the left-hand side).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.linalg import blas, lapack

from ..errors import ControllerError

gemm, nrm2, syr2k = blas.dgemm, blas.dnrm2, blas.dsyr2k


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


MAX_ALLOWED = 1e-5  # no relative residual above this is accepted, whatever the conditioning


@dataclass
class SolutionCheck:
    """The two acceptance checks of a CARE solution X (see :func:`check_solution`)."""

    residual: float  # relative residual, as residual()
    allowed: float  # the residual it may have: max(tol, min(n eps kappa, MAX_ALLOWED))
    kappa: float  # conditioning estimate (see check_solution)
    eigenvalue: complex  # the eigenvalue of A - G X with the largest real part
    margin: float  # its real part must be below -margin

    @property
    def stabilizing(self) -> bool:
        return bool(self.eigenvalue.real < -self.margin)

    @property
    def accurate(self) -> bool:
        return bool(self.residual <= self.allowed)  # False for nan

    @property
    def ok(self) -> bool:
        return self.stabilizing and self.accurate

    def failures(self) -> str:
        """Which checks fail, and by how much."""
        out = []
        if not self.stabilizing:
            lam = self.eigenvalue
            out.append(f"closed loop A - G X not stabilizing: eigenvalue {lam.real:+.3g}"
                       f"{lam.imag:+.3g}j (a real part below {-self.margin:.1e} needed)")
        if not self.accurate:
            out.append(f"relative residual {self.residual:.1e} > allowed {self.allowed:.1e} "
                       f"(conditioning estimate {self.kappa:.1e})")
        return "; ".join(out)


def check_solution(X, A, G, Q, tol: float = 1e-8) -> SolutionCheck:
    """Is X the stabilizing solution, to the accuracy the problem allows? Two checks:

    1. stabilizing: every eigenvalue of Acl = A - G X (computed on Acl balanced by a diagonal
       similarity, Acl_b) has a real part below -n eps ||Acl_b||_F, the size of the
       eigenvalues' own rounding (a real part closer to 0 than that is no stability margin);
    2. accurate: residual(X) <= allowed = max(tol, min(n eps kappa, MAX_ALLOWED)), with the
       componentwise conditioning

           kappa = (2 || |X| |A| || + 2 || |X| |G| |X| || + 2 || |Acl|^T |X| || + ||Q||)
                   / (2 ||X A|| + ||X G X|| + ||Q||)

       (|M| the entrywise absolute value, Frobenius norms; kappa >= ~1). Why: the residual of
       even the exact solution, rounded to X, is not zero in floating point. Rounding X
       (|dX| <= eps |X|) moves it by Acl^T dX + dX Acl, at most 2 eps || |Acl|^T |X| ||; a
       product of n-term inner products is off by at most gamma_n |X| |A| (gamma_n ~ n eps,
       Higham, Accuracy and Stability, sec. 3.5), so evaluating XA, A^T X and X G X adds up to
       n eps (2 || |X| |A| || + 2 || |X| |G| |X| ||), and Q one rounding. Together, over the
       denominator of residual(): n eps kappa, the residual below which a solution cannot be
       told from rounding. The entrywise products matter for mass matrices of long chains, whose
       X spans many orders of magnitude: there ||XGX|| << || |X| |G| |X| || (cancellation in
       the products the relative residual divides by), and a normwise rule (n^2 eps
       (2 ||Acl|| ||X|| + ...) / ..., used before) refused a 20-joint chain at 2 ms whose
       residual 1.3e-7 was above its 1.1e-7. Measured on planar, vertical and spatial chains of 12
       and 20 links along joint motions: scipy's refined X has a residual of 5e-4 to 1e-2 times
       n eps kappa (a worst-case bound: it refuses an X off by a relative 3e-9). The cap
       MAX_ALLOWED keeps a badly scaled problem (whose kappa overestimates what the balanced
       refinement reaches) from accepting a loose X.
    """
    Acl_b = _balance(A - G @ X)[0]
    return _check(X, A, G, Q, tol, np.linalg.eigvals(Acl_b), float(np.linalg.norm(Acl_b)))


def _balance(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(D^-1 M D, d) with D = diag(d) a diagonal scaling (powers of 2) balancing M (LAPACK)."""
    Mb, _, _, d, info = lapack.dgebal(M, scale=1, permute=0)
    return (Mb, d) if info == 0 else (M, np.ones(len(M)))


def _check(X, A, G, Q, tol, eigenvalues, balanced_norm) -> SolutionCheck:
    n = len(A)
    eps = np.finfo(float).eps
    XA, XGX = X @ A, X @ G @ X
    norms = 2 * np.linalg.norm(XA) + np.linalg.norm(XGX) + np.linalg.norm(Q)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        res = float(np.linalg.norm(XA + XA.T - XGX + Q) / norms)
        kappa = conditioning(X, A, G, A - G @ X, float(np.linalg.norm(Q)), norms)
    allowed = max(tol, min(n * eps * kappa, MAX_ALLOWED)) if np.isfinite(kappa) else tol
    lam = np.asarray(eigenvalues)
    worst = complex(lam[np.argmax(lam.real)]) if np.all(np.isfinite(lam)) else complex(np.nan)
    return SolutionCheck(res, float(allowed), kappa, worst, float(n * eps * balanced_norm))


def conditioning(X, A, G, Acl, Q_norm: float, norms: float) -> float:
    """kappa of :func:`check_solution` (Acl = A - G X; ``norms`` = 2 ||XA|| + ||XGX|| + ||Q||)."""
    aX = np.abs(X)
    rounding = (2 * _norm(aX @ np.abs(A)) + 2 * _norm(aX @ (np.abs(G) @ aX))
                + 2 * _norm(np.abs(Acl).T @ aX) + Q_norm)
    return float(rounding / norms)


def care(A, B, Q, R, tol: float = 1e-8) -> np.ndarray:
    """Stabilizing solution of the CARE, checked. Raises ControllerError if there is none.

    scipy's solution (Schur method on the Hamiltonian pencil), refined by up to three Newton
    (Kleinman) steps while they help, is accepted when it passes :func:`check_solution` (tol
    is the residual always allowed). When scipy's solver fails on (A, B, Q, R) (e.g. its
    reordering of the pencil, on badly scaled B), the same equation with B R^-1 B^T = F F^T,
    i.e. (A, F, Q, I), is tried. A refusal says which check failed and by how much, and names
    the modes B cannot reach when (A, B) is not stabilizable.
    """
    G = B @ np.linalg.solve(R, B.T)
    return _care(A, B, G, Q, tol, [("(A, B, Q, R)", lambda: sla.solve_continuous_are(A, B, Q, R)),
                                  ("(A, F, Q, I)", lambda: _factored(A, G, Q))])


def care_g(A, G, Q, tol: float = 1e-8) -> np.ndarray:
    """CARE given G = B R^-1 B^T directly (checked against this G)."""
    F = factor(G)
    return _care(A, F, G, Q, tol, [("(A, F, Q, I)", lambda: sla.solve_continuous_are(
        A, F, Q, np.eye(F.shape[1])))])


def _factored(A, G, Q):
    F = factor(G)
    return sla.solve_continuous_are(A, F, Q, np.eye(F.shape[1]))


def _care(A, B, G, Q, tol, solvers) -> np.ndarray:
    failures = []
    for label, solver in solvers:  # the next one only when scipy's solver fails on this one
        try:
            X = solver()
        except (np.linalg.LinAlgError, ValueError) as exc:
            failures.append(f"scipy's solver failed on {label}: {exc}")
            continue
        X, check = _refine(X, A, G, Q, tol)
        if check.ok:
            return X
        failures.append(check.failures())
        break
    raise ControllerError(_no_solution(A, B, "; ".join(failures)))


def _refine(X, A, G, Q, tol) -> tuple[np.ndarray, SolutionCheck]:
    """Newton steps from X while its residual is above tol and halves; the best X found.

    Each step solves the Lyapunov equation of the closed loop balanced by a diagonal similarity
    D^-1 Acl D (for Y = D X+ D), whose Schur form also gives the eigenvalues for the check.
    """
    X = (X + X.T) / 2
    best, previous = None, np.inf
    for _ in range(4):
        if not np.all(np.isfinite(X)):
            break
        Acl_b, d = _balance(A - G @ X)
        T, _, wr, wi, Z, _, info = lapack.dgees(_no_sort, Acl_b)
        lam = wr + 1j * wi if info == 0 else np.linalg.eigvals(Acl_b)
        check = _check(X, A, G, Q, tol, lam, float(np.linalg.norm(Acl_b)))
        if best is None or _better(check, best[1]):
            best = X, check
        if (check.residual <= tol and check.stabilizing or not check.stabilizing or info != 0
                or not check.residual < 0.5 * previous):  # done, hopeless, or stalled
            break
        previous = check.residual
        C = (Q + X @ G @ X) * np.outer(d, d)
        Y, scale, info = lapack.dtrsyl(T, T, -(Z.T @ C @ Z), trana="T")
        if info < 0:
            break
        X = (Z @ (Y / scale) @ Z.T) / np.outer(d, d)
        X = (X + X.T) / 2
    if best is None:  # not finite
        nan = float("nan")
        return X, SolutionCheck(nan, tol, nan, complex(nan), 0.0)
    return best


def _better(a: SolutionCheck, b: SolutionCheck) -> bool:
    """a passes more checks than b, or as many with a smaller residual against its allowance."""
    key = [(c.ok, c.stabilizing, -(c.residual / c.allowed) if np.isfinite(c.residual) else -np.inf)
           for c in (a, b)]
    return key[0] > key[1]


def _no_solution(A, B, why: str) -> str:
    bad = unstabilizable_states(A, B)
    if bad:
        modes = ", ".join(f"eigenvalue {lam.real:+.3g}{lam.imag:+.3g}j (state {i})" for lam, i in bad)
        return (f"(A, B) is not stabilizable: the input cannot reach {modes}; check that every "
                f"controlled joint has an actuator and that M(q) is not singular ({why})")
    return f"no stabilizing solution of the Riccati equation found: {why}; check Q, R and (A, B)"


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


def lyapunov_stack(Acl: np.ndarray, C: np.ndarray) -> np.ndarray:
    """D (a, j, n, n) with Acl^T D + D Acl + C = 0 for j symmetric C (a, j, n, n) per closed loop
    Acl (a, n, n): by the dense Lyapunov operator of each loop (:class:`_DenseInverse`, one
    stacked LU solve for all) for n <= ``DENSE_MAX``, else one Schur form per loop."""
    count, j, n = C.shape[0], C.shape[1], Acl.shape[-1]
    if n > DENSE_MAX:
        return np.array([[SchurLyapunov(a).solve(c) for c in cs] for a, cs in zip(Acl, C)])
    operator = _DenseInverse(n)
    size = operator.size
    L = np.zeros((count, size * size))
    entries = Acl.reshape(count, n * n)
    for positions, taken in operator.terms:
        L[:, positions] += entries[:, taken]
    first, second = np.triu_indices(n)
    c = C.reshape(count, j, n * n)[:, :, first * n + second].transpose(0, 2, 1)
    d = np.linalg.solve(L.reshape(count, size, size), -c)  # (a, size, j)
    return d[:, operator.sym].transpose(0, 2, 1).reshape(count, j, n, n)


def _fortran(M: np.ndarray) -> tuple[np.ndarray, int]:
    """(F-contiguous array, transpose flag) giving M to BLAS without a copy when M is contiguous."""
    return (M.T, 1) if M.flags.c_contiguous else (M, 0)


class _DenseInverse:
    """The inverse of the Lyapunov operator D -> Acl^T D + D Acl of one closed loop, on symmetric
    matrices, as a dense n (n + 1) / 2 square matrix: one solve is one matrix-vector product.

    In the coordinates d_s = D_mp, s = (m <= p), the operator's matrix has the entries
    (Acl^T E + E Acl)_kl for E = e_m e_p^T + e_p e_m^T (e_m e_m^T when m = p), four Kronecker
    delta patterns of Acl's entries gathered into place; it is inverted by LU. Costs O(n^6) to
    build, O(n^4) to apply: for small n only (see ``DENSE_MAX``).
    """

    def __init__(self, n: int):
        self.n = n
        first, second = np.triu_indices(n)  # rows (k, l), columns (m, p): k <= l
        size = len(first)
        where = np.empty((n, n), dtype=np.intp)
        where[first, second] = where[second, first] = np.arange(size)
        self.sym = where.ravel()  # entry (i, j) of a C-raveled matrix -> its coordinate
        self.upper_f = first + second * n  # coordinate s -> entry (m, p) of a Fortran-raveled matrix
        K, L = first[:, None], second[:, None]
        M, P = first[None, :], second[None, :]
        off = M < P
        self.terms = []  # (positions in the operator's raveled matrix, entries of raveled Acl)
        for pattern, i, j in (((P == L), M, K),  # (Acl^T e_m e_p^T)_kl = Acl_mk [p = l]
                              ((K == M), P, L),  # (e_m e_p^T Acl)_kl = Acl_pl [k = m]
                              ((M == L) & off, P, K),  # the mirror e_p e_m^T, when m < p
                              ((K == P) & off, M, L)):
            rows, cols = np.nonzero(np.broadcast_to(pattern, (size, size)))
            i, j = np.broadcast_to(i, (size, size)), np.broadcast_to(j, (size, size))
            self.terms.append((rows * size + cols, i[rows, cols] * n + j[rows, cols]))
        self.size = size
        self.M: np.ndarray | None = None

    def refresh(self, Acl: np.ndarray) -> bool:
        L = np.zeros(self.size * self.size)
        entries = np.ascontiguousarray(Acl).ravel()
        for positions, taken in self.terms:  # no repeated position within one pattern
            L[positions] += entries[taken]
        lu, piv, info = lapack.dgetrf(L.reshape(self.size, self.size), overwrite_a=1)
        if info != 0:
            return False
        inv, info = lapack.dgetri(lu, piv, overwrite_lu=1)
        if info != 0 or not np.all(np.isfinite(inv)):
            return False
        self.M = np.negative(inv, out=inv)
        return True

    def solve(self, C: np.ndarray) -> np.ndarray:
        """D with Acl^T D + D Acl + C = 0, C symmetric given by the upper triangle of a
        Fortran-ordered array (the other triangle is not read); D is exactly symmetric."""
        return (self.M @ C.ravel(order="F")[self.upper_f])[self.sym].reshape(self.n, self.n)


class _SchurInverse:
    """The same solve by one real Schur decomposition of the closed loop (Bartels-Stewart)."""

    def __init__(self, n: int):
        self.T: np.ndarray | None = None

    def refresh(self, Acl: np.ndarray) -> bool:
        T, _, wr, _, Z, _, info = lapack.dgees(_no_sort, Acl)
        if info != 0 or not np.all(np.isfinite(T)):
            return False
        self.T, self.Z, self.hurwitz = T, Z, bool(wr.max() < 0)
        return True

    def solve(self, C: np.ndarray) -> np.ndarray:
        """As _DenseInverse.solve (the upper triangle of C is read)."""
        Z = self.Z
        ZCZ = gemm(-1.0, Z, blas.dsymm(1.0, C, Z), trans_a=1)  # -Z^T C Z
        Y, scale, info = lapack.dtrsyl(self.T, self.T, ZCZ, trana="T", overwrite_c=1)
        D = gemm(1.0 if scale == 1.0 else 1.0 / scale, gemm(1.0, Z, Y), Z, trans_b=1)
        D += D.T
        D *= 0.5
        return D


DENSE_MAX = 16  # states up to which the dense inverse beats the Schur solve (O(n^4) vs O(n^3))
_PREDICTORS = 4  # extrapolation orders 0 (the last X) to 3 (cubic)
_NEWTON_STEPS = 8  # exact Newton steps per call at most
_NEWTON_RATE = 1e-2  # once in Newton steps, a new Schur form unless the residual fell this much


class WarmCare:
    """Fast CARE solves for a sequence of (A, G): preconditioned Newton from a predicted X.

    Each call:

    1. predicts X by extrapolating the last solutions, with the order (0: the last X, 1: linear,
       2: quadratic, 3: cubic) whose past predictions were best (a running mean of the log of
       each order's prediction error, i.e. the next backward difference): cubic on a smooth
       sequence, the last X when the states jump at random (extrapolating noise amplifies it);
    2. computes the residual Res = XA + A^T X - XGX + Q exactly and stops as soon as
       ||Res|| <= tol (||Q|| + ||XGX||) (Frobenius; stricter than :func:`residual`, whose
       denominator also has 2 ||XA||), or when a correction does not halve a residual that
       rounding alone may leave (:func:`residual` within the allowance of
       :func:`check_solution`: ill-conditioned problems such as long chains, whose residual
       cannot reach ``tol``);
    3. otherwise corrects X by D with Acl0^T D + D Acl0 + Res = 0, where Acl0 is a closed loop
       A - G X met earlier: a Newton step whose Jacobian is kept from an earlier state (the
       chord method), so that no Schur decomposition is needed at this state. For n <=
       ``DENSE_MAX`` the inverse of the Lyapunov operator of Acl0 is stored as a dense matrix
       and a correction is one matrix-vector product; above, one real Schur form of Acl0 is
       kept (dtrsyl);
    4. when a correction shrinks the residual by less than ``rate``, or the predicted X is far
       off (relative residual above ``jump``), the next corrections are exact Newton-Kleinman
       steps (a real Schur form of the current closed loop, which must be Hurwitz; a new one
       unless the residual fell by 100), and the stored inverse is taken again at the accepted
       X; it is also taken again once it costs one correction per call more than just after it
       was taken (the states drift away).

    Acceptance also needs a closed loop that is Hurwitz, certified without eigenvalues: with
    W = Q + XGX - Res = -(Acl^T X + X Acl), X > 0 and W > 0 (both by a Cholesky factorization)
    make x^T X x a Lyapunov function of A - G X. When the certificate does not apply (W or X
    only semi-definite) the eigenvalues decide. When the residual is still above ``tol`` after
    ``max_steps`` corrections, or a closed loop is not Hurwitz, the robust solve
    (:func:`care_g`) takes over and ``fallbacks`` counts it. When even that solve's residual is
    above ``tol`` (an X so ill-conditioned that rounding leaves more), the later calls accept
    twice the residual it reached (``reached``) instead of falling back at every step.

    Counters: ``steps`` (corrections), ``refreshes`` (stored inverses taken), ``fallbacks``;
    ``last_residual`` is the relative residual of the last X (in the sense above).
    """

    def __init__(self, Q: np.ndarray, tol: float = 1e-10, max_steps: int = 12, *,
                 rate: float = 0.25, jump: float = 0.1, dense: bool | None = None):
        self.Q, self.tol, self.max_steps, self.rate, self.jump = Q, tol, max_steps, rate, jump
        self.n = n = Q.shape[0]
        self.Q_norm = float(np.linalg.norm(Q))
        self.Q_full = np.asfortranarray(Q)
        dense = n <= DENSE_MAX if dense is None else dense
        self.inverse = (_DenseInverse if dense else _SchurInverse)(n)
        self.newton = _SchurInverse(n)  # Schur form of the current closed loop, in a call
        self.fallbacks = self.steps = self.refreshes = 0
        self.last_residual = np.nan
        self.reached = 0.0  # the residual a robust solve reached above tol, doubled (see __call__)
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
        res = _relative(X, A, G, self.Q, self.Q_norm)
        # what the robust solve reached is what this problem's conditioning allows: the next
        # warm solves accept twice that (else every step falls back on a badly conditioned X)
        self.reached = max(self.reached, 2 * res) if res > self.tol else self.reached
        return self._accept(X, res)

    def _solve(self, A, G) -> np.ndarray | None:
        depth, X = self.depth, self.X
        if depth > 1:
            order = min(range(depth), key=self.scores.__getitem__)
            if order:
                X = X + self.sums[order]
        Gf, tg = _fortran(G)
        At = A.T if A.flags.c_contiguous else np.asfortranarray(A.T)  # F-ordered A^T
        tol, Q_full, Q_norm, solve = (max(self.tol, self.reached), self.Q_full, self.Q_norm,
                                      self.inverse.solve)
        n, previous, newton, far = self.n, self.jump / self.rate, 0, False
        for used in range(self.max_steps + 1):
            Xf, tx = (X.T, 1) if X.flags.c_contiguous else (X, 0)  # X is exactly symmetric
            GX = gemm(1.0, Gf, Xf, trans_a=tg, trans_b=tx)
            XGX = gemm(1.0, Xf, GX, trans_a=tx)
            # the upper triangle of Res = X A + A^T X - X G X + Q (symmetric rank-2k update)
            Res = syr2k(1.0, Xf, At, beta=-1.0, c=XGX)
            Res += Q_full
            flat = Res.ravel(order="F")
            scale = Q_norm + nrm2(XGX.ravel(order="F"))
            res = math.sqrt(max(2 * lapack.dlantr("F", Res) ** 2 - nrm2(flat, n, 0, n + 1) ** 2,
                                0.0)) / scale
            slow = res > tol and res > (_NEWTON_RATE if newton else self.rate) * previous
            # stalled: the last correction did not even halve the residual; when rounding may
            # explain that residual, better cannot be expected
            if res <= tol or (used and res > 0.5 * previous and res <= MAX_ALLOWED
                              and rounding_allows(X, A, G, GX, XGX, res * scale, Q_norm)):
                # Stabilizing? X > 0 and W = -(Acl^T X + X Acl) > 0 (Lyapunov), else eigenvalues.
                W = Q_full + XGX
                W -= Res  # the upper triangles, as dpotrf reads
                if not (lapack.dpotrf(Xf)[1] == 0 and lapack.dpotrf(W)[1] == 0
                        or np.linalg.eigvals(A - GX).real.max() < 0):
                    return None
                if newton:  # the stored inverse is stale here
                    self._refresh(A - GX)
                    if far:  # a jump: extrapolating it would mislead the next predictions
                        self.depth = 0
                else:
                    self._track(used, A, GX)
                return self._accept(X, res)
            if slow:  # a Newton step (Schur form of this closed loop)
                far = far or used == 0
                newton += 1
                if newton > _NEWTON_STEPS or not self.newton.refresh(A - GX):
                    return None
                if not self.newton.hurwitz:  # Newton-Kleinman needs a stabilizing X
                    return None
                solve = self.newton.solve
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


def rounding_allows(X, A, G, GX, XGX, res_norm: float, Q_norm: float) -> bool:
    """Is a CARE residual of norm ``res_norm`` within what rounding alone may leave, i.e.
    :func:`check_solution`'s allowance n eps kappa (at most ``MAX_ALLOWED``) for
    :func:`residual`? (For ill-conditioned problems such as long chains, whose residual cannot
    reach a warm solve's tolerance; GX = G X, XGX = X G X.)"""
    norms = 2 * _norm(X @ A) + _norm(XGX) + Q_norm
    kappa = conditioning(X, A, G, A - GX, Q_norm, norms)
    return res_norm / norms <= min(len(X) * np.finfo(float).eps * kappa, MAX_ALLOWED)


def _relative(X, A, G, Q, Q_norm) -> float:
    """||XA + A^T X - XGX + Q|| / (||Q|| + ||XGX||), WarmCare's measure (>= residual())."""
    XA, XGX = X @ A, X @ G @ X
    return float(np.linalg.norm(XA + XA.T - XGX + Q) / (Q_norm + np.linalg.norm(XGX)))
