"""Small dense kernels on the joint-space mass matrix, without numpy.linalg's per-call overhead.

A closed-loop step solves with M(q) several times; at 2-12 joints numpy's wrappers cost 5x the
LAPACK call itself, so these call Cholesky (dposv) directly.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from .errors import InertiaError, SimulationDiverged


def joint_block(indices: np.ndarray):
    """Index of the square block rows = columns = ``indices``: slices when they are contiguous."""
    indices = np.asarray(indices, int)
    if len(indices) and np.array_equal(indices, np.arange(indices[0], indices[0] + len(indices))):
        span = slice(int(indices[0]), int(indices[0]) + len(indices))
        return span, span
    return np.ix_(indices, indices)


def spd_solve(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with M x = b for a symmetric positive definite M (b a vector or a matrix)."""
    _, x, info = lapack.dposv(M, b)
    if info == 0:
        return x
    if not np.all(np.isfinite(M)):
        raise SimulationDiverged(np.nan, "the mass matrix is not finite (the state diverged)")
    raise InertiaError(f"the mass matrix is not positive definite at this configuration (LAPACK "
                       f"dposv info {info}): check the link masses and inertias in the URDF")

