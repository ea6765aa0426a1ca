"""Whether a feedback gain held over the control period keeps the loop stable and damped.

A controller that runs every T seconds with zero-order hold applies u_k = -K x_k over
[kT, (k+1)T). On the SDC model xdot = A x + B u, frozen over one period, Van Loan's block
exponential gives the exact sampled loop:

    E = expm([[A, B], [0, 0]] T),   Ad = E[:n, :n],   Bd = E[:n, n:],   x_{k+1} = (Ad - Bd K) x_k.

The loop *holds* when every mode of Ad - Bd K decays at least ``ratio`` times as fast as the
slowest mode of the continuous design A - B K: spectral radius rho <= exp(-ratio sigma_c T), with
sigma_c = min_i -Re lambda_i(A - B K) (1/s). A slow mode is kept by the hold (its rho is
exp(-sigma_c T) already); what the test catches is a fast mode that the hold turns into a slow
or growing one. ``ratio`` = 0.5 (DEFAULT_DECAY_RATIO): a sampled loop no worse than half the
design's slowest decay (models/urdf/README.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

DEFAULT_DECAY_RATIO = 0.5
CHECK_SAMPLES = 5  # states along the desired motion (first and last included) that are checked


def check_indices(samples: int) -> np.ndarray:
    """The indices, among ``samples`` control instants, of the states that are checked."""
    count = min(CHECK_SAMPLES, samples)
    return np.unique(np.linspace(0, samples - 1, count).round().astype(int))


def rate_text(period: float) -> str:
    """A control period (s) as a rate: 1e-3 -> '1 kHz', 2e-3 -> '500 Hz'."""
    hz = 1.0 / period
    return f"{hz / 1e3:.3g} kHz" if hz >= 1e3 else f"{hz:.3g} Hz"


def discretize(A: np.ndarray, B: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd): the zero-order-hold discretization of xdot = A x + B u over ``period`` s."""
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = A, B
    E = sla.expm(block * period)
    return E[:n, :n], E[:n, n:]


@dataclass(frozen=True)
class SampledLoop:
    """The sampled loop of one gain at one state over ``period`` s: its spectral radius, the
    continuous design's slowest decay rate (1/s) and the radius the test allows (``limit``)."""

    radius: float
    design_decay: float
    limit: float
    period: float

    @property
    def holds(self) -> bool:
        return bool(self.radius <= self.limit)

    def as_dict(self) -> dict:
        return {"spectral_radius": self.radius, "allowed_radius": self.limit,
                "design_slowest_decay_per_s": self.design_decay, "holds": self.holds}


def sampled_loop(A, B, K, period: float, ratio: float = DEFAULT_DECAY_RATIO) -> SampledLoop:
    """The sampled loop of u = -K x held over ``period`` s on xdot = A x + B u (see the module
    docstring)."""
    Ad, Bd = discretize(A, B, period)
    radius = float(np.abs(np.linalg.eigvals(Ad - Bd @ K)).max())
    sigma = float(-np.linalg.eigvals(A - B @ K).real.max())
    limit = math.exp(-ratio * sigma * period) if sigma > 0 else 0.0  # an unstable design fails
    return SampledLoop(radius, sigma, limit, period)
