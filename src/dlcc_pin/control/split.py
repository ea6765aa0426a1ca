"""Numeric split  A(x) = A0 + sum_i f_i(x) dA_i,  G(x) = G0 + sum_i f_i(x) dG_i  (paper eq. 16).

G = B R^-1 B^T carries a state-dependent B into the same coefficients. Both splits are an
orthonormal basis V (in a scaled coordinate z = [vec(A - A0)/s_A; vec(G - G0)/s_G]) with
f(x) = V^T z(x):

* ``exact``: one coefficient per entry of A that can vary (the dynamic rows) and per entry of the
  upper triangle of G's dynamic block; the split reproduces A and G at any state.
* ``compact``: the principal components of z sampled along the task, rank chosen so the discarded
  singular values are below ``tol`` (relative); :meth:`Split.error` reports what it misses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ControllerError


@dataclass(frozen=True)
class Split:
    """A0, G0 (n x n), dA, dG (j x n x n), the basis V and the scales of z."""

    A0: np.ndarray
    G0: np.ndarray
    dA: np.ndarray
    dG: np.ndarray
    V: np.ndarray
    scale: tuple[float, float]
    kind: str

    @property
    def terms(self) -> int:
        return self.V.shape[1]

    def z(self, A: np.ndarray, G: np.ndarray) -> np.ndarray:
        return np.concatenate([(A - self.A0).ravel() / self.scale[0],
                               (G - self.G0).ravel() / self.scale[1]])

    def coefficients(self, A: np.ndarray, G: np.ndarray) -> np.ndarray:
        """f(x) for the matrices at one state."""
        return self.V.T @ self.z(A, G)

    def error(self, A: np.ndarray, G: np.ndarray) -> float:
        """Relative part of (A - A0, G - G0) the split misses (0 for the exact split)."""
        z = self.z(A, G)
        norm = np.linalg.norm(z)
        return float(np.linalg.norm(z - self.V @ (self.V.T @ z)) / norm) if norm > 0 else 0.0


def recentred(split: Split, A0: np.ndarray, G0: np.ndarray) -> Split:
    """The same basis about another centre (A0, G0)."""
    return _assemble(A0, G0, split.V, split.scale, split.kind)


def _assemble(A0, G0, V, scale, kind) -> Split:
    n2 = A0.size
    n = A0.shape[0]
    dA = (V[:n2].T * scale[0]).reshape(-1, n, n)
    dG = (V[n2:].T * scale[1]).reshape(-1, n, n)
    return Split(A0, G0, dA, dG, V, scale, kind)


def _centre(As: np.ndarray, Gs: np.ndarray):
    A0, G0 = As.mean(axis=0), Gs.mean(axis=0)
    sA = max(np.abs(As - A0).max(), 1e-300)
    sG = max(np.abs(Gs - G0).max(), 1e-300)
    return A0, G0, (float(sA), float(sG))


def exact_split(As: np.ndarray, Gs: np.ndarray, dynamic_rows: np.ndarray) -> Split:
    """Entry-wise split; A0, G0 are the sample means. ``dynamic_rows`` are the rows that vary."""
    A0, G0, scale = _centre(As, Gs)
    n = A0.shape[0]
    columns = []
    for r in dynamic_rows:
        for c in range(n):
            col = np.zeros(2 * n * n)
            col[r * n + c] = 1.0
            columns.append(col)
    for i, r in enumerate(dynamic_rows):
        for c in dynamic_rows[i:]:
            col = np.zeros(2 * n * n)
            col[n * n + r * n + c] = col[n * n + c * n + r] = 1.0
            columns.append(col / np.linalg.norm(col))
    return _assemble(A0, G0, np.array(columns).T, scale, "exact")


def compact_split(As: np.ndarray, Gs: np.ndarray, tol: float = 1e-3,
                  max_terms: int | None = None) -> Split:
    """Principal-component split of sampled (A, G); keeps singular values above ``tol`` x largest."""
    if As.shape[0] < 2:
        raise ControllerError("a compact split needs at least two samples of A(x)")
    A0, G0, scale = _centre(As, Gs)
    Z = np.array([np.concatenate([(A - A0).ravel() / scale[0], (G - G0).ravel() / scale[1]])
                  for A, G in zip(As, Gs)])
    _, sv, Vt = np.linalg.svd(Z, full_matrices=False)
    rank = int(np.sum(sv > tol * sv[0])) if sv[0] > 0 else 0
    if max_terms is not None:
        rank = min(rank, max_terms)
    return _assemble(A0, G0, Vt[:rank].T, scale, "compact")
