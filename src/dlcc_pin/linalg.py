"""Small dense kernels on the joint-space mass matrix, without numpy.linalg's per-call overhead.

A closed-loop step solves with M(q) several times; at 2-12 joints numpy's wrappers cost 5x the
LAPACK call itself, so these call Cholesky (dposv) directly.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from .errors import InertiaError, SimulationDiverged


def index(indices) -> slice | np.ndarray:
    """``indices`` as a slice when they are contiguous (basic indexing is cheaper and gives views),
    else as an integer array."""
    indices = np.asarray(indices, int)
    if len(indices) and np.array_equal(indices, np.arange(indices[0], indices[0] + len(indices))):
        return slice(int(indices[0]), int(indices[0]) + len(indices))
    return indices


def joint_block(indices) -> tuple:
    """Index of the square block rows = columns = ``indices``."""
    span = index(indices)
    return (span, span) if isinstance(span, slice) else np.ix_(span, span)


def spd_solve(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with M x = b for a symmetric positive definite M (b a vector or a matrix)."""
    _, x, info = lapack.dposv(M, b)
    if info == 0:
        return x
    if not np.all(np.isfinite(M)):
        raise SimulationDiverged(np.nan, "the mass matrix is not finite (the state diverged)")
    raise InertiaError(f"the mass matrix is not positive definite at this configuration (LAPACK "
                       f"dposv info {info}): check the link masses and inertias in the URDF")

