"""Power-series solution of the SDRE (paper eqs. 6-20), multivariate and to any order.

With A = A0 + sum_i f_i dA_i and G = G0 + sum_i f_i dG_i, write X = sum_k X_k with X_k homogeneous
of degree k in f. Collecting degree k in  X A + A^T X - X G X + Q = 0  gives::

    X_0:  CARE(A0, G0, Q)                                             (eq. 9 / 18)
    Acl^T X_k + X_k Acl + X_{k-1} dA + dA^T X_{k-1}
        - sum_{m=1}^{k-1} X_m G0 X_{k-m} - sum_{m=0}^{k-1} X_m dG X_{k-1-m} = 0    (eqs. 10-11, 19)

with Acl = A0 - G0 X_0, dA = sum f_i dA_i, dG = sum f_i dG_i. The dG terms extend the paper
(which needs a constant B) to a state-dependent B. Each X_k = sum_{|alpha| = k} f^alpha L_alpha;
the L_alpha are state-independent and computed once.
"""

from __future__ import annotations

from collections import defaultdict
from math import comb

import numpy as np

from ..errors import ControllerError
from .riccati import SchurLyapunov, care_g, lyapunov_stack
from .split import Split

MAX_TERMS = 20000


class SeriesSolution:
    """The coefficients L_alpha of the series to ``order``, and its evaluation.

    Attributes:
        L0: the ARE solution (n x n).
        monomials: per degree k >= 1, an int array (count, k) of the indices in each f^alpha.
        stacks: per degree, the L_alpha stacked (count, n*n).
    """

    def __init__(self, split: Split, Q: np.ndarray, order: int):
        if order < 0:
            raise ControllerError(f"series order must be >= 0, got {order}")
        j = split.terms
        count = sum(_n_monomials(j, k) for k in range(1, order + 1))
        if count > MAX_TERMS:
            raise ControllerError(f"order {order} with {j} terms needs {count} matrices "
                                  f"(> {MAX_TERMS}); lower the order or use the compact split")
        self.split, self.order, self.n = split, order, split.A0.shape[0]
        self.L0 = care_g(split.A0, split.G0, Q)
        Acl = split.A0 - split.G0 @ self.L0
        if np.linalg.eigvals(Acl).real.max() >= 0:
            raise ControllerError("the series' base closed loop A0 - G0 L0 is not Hurwitz")
        lyap = SchurLyapunov(Acl)
        terms = [{(): self.L0}]
        for k in range(1, order + 1):
            rhs = _degree_rhs(terms, split, k)
            terms.append({alpha: lyap.solve(C) for alpha, C in rhs.items()})
        self.monomials = [np.array(sorted(t), dtype=int).reshape(len(t), k)
                          for k, t in enumerate(terms) if k > 0]
        self.stacks = [np.array([terms[k][tuple(a)] for a in self.monomials[k - 1]]).reshape(
            len(self.monomials[k - 1]), -1) for k in range(1, order + 1)]

    def degree_terms(self, f: np.ndarray) -> list[np.ndarray]:
        """X_1(f), ..., X_order(f), each n x n."""
        out = []
        for idx, stack in zip(self.monomials, self.stacks):
            weights = np.prod(f[idx], axis=1)
            out.append((weights @ stack).reshape(self.n, self.n))
        return out

    def evaluate(self, f: np.ndarray) -> tuple[np.ndarray, float]:
        """X(f) and the ratio ||X_order|| / ||X_(order-1)|| (a convergence estimate; 0 at order 0)."""
        terms = self.degree_terms(f)
        if not terms:
            return self.L0.copy(), 0.0
        X = self.L0 + sum(terms)
        previous = terms[-2] if len(terms) > 1 else self.L0
        norm = np.linalg.norm(previous)
        return X, float(np.linalg.norm(terms[-1]) / norm) if norm > 0 else 0.0


def _n_monomials(j: int, k: int) -> int:
    return comb(j + k - 1, k)


def _degree_rhs(terms: list[dict], split: Split, k: int) -> dict:
    """C_alpha of  Acl^T L_alpha + L_alpha Acl + C_alpha = 0  for every alpha of degree k."""
    rhs: dict[tuple, np.ndarray] = defaultdict(lambda: np.zeros_like(split.A0))
    dA, dG, G0 = split.dA, split.dG, split.G0
    with_dA = [i for i in range(split.terms) if np.any(dA[i])]
    with_dG = [i for i in range(split.terms) if np.any(dG[i])]
    for beta, L in terms[k - 1].items():
        for i in with_dA:
            alpha = tuple(sorted(beta + (i,)))
            LdA = L @ dA[i]
            rhs[alpha] += LdA + LdA.T
    for m in range(1, k):
        for beta, Lb in terms[m].items():
            for gamma, Lg in terms[k - m].items():
                rhs[tuple(sorted(beta + gamma))] -= Lb @ G0 @ Lg
    for m in range(0, k):
        for beta, Lb in terms[m].items():
            for i in with_dG:
                LbdG = Lb @ dG[i]
                for gamma, Lg in terms[k - 1 - m].items():
                    rhs[tuple(sorted(beta + (i,) + gamma))] -= LbdG @ Lg
    return dict(rhs)



def first_order_gains(X0: np.ndarray, A0: np.ndarray, B0: np.ndarray, dA: np.ndarray,
                      dB: np.ndarray, Rinv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gains K = R^-1 B^T X to first order in f for A = A0 + sum_i f_i dA_i, B = B0 + sum_i f_i dB_i,
    at a stack of expansion points (leading axis a: X0, A0 (a, n, n), B0 (a, n, m), dA (a, j, n, n),
    dB (a, j, n, m)).

    X0 solves the CARE at (A0, B0); each L1_i solves the degree-1 equation above (eq. 10) with
    dG_i = dB_i R^-1 B0^T + B0 R^-1 dB_i^T, and K1_i = R^-1 (dB_i^T X0 + B0^T L1_i): the j
    Lyapunov equations of each closed loop at once (:func:`riccati.lyapunov_stack`).

    Returns K0 (a, m, n) and K1 (a, m, n, j) with K(f) = K0 + K1 @ f.
    """
    Bt = B0.transpose(0, 2, 1)
    G0 = B0 @ Rinv @ Bt
    dG = dB @ (Rinv @ Bt)[:, None]
    XdA = X0[:, None] @ dA
    C = XdA + XdA.transpose(0, 1, 3, 2) - X0[:, None] @ (dG + dG.transpose(0, 1, 3, 2)) @ X0[:, None]
    L1 = lyapunov_stack(A0 - G0 @ X0, C)
    K1 = Rinv @ (dB.transpose(0, 1, 3, 2) @ X0[:, None] + Bt[:, None] @ L1)
    return Rinv @ Bt @ X0, K1.transpose(0, 2, 3, 1)
