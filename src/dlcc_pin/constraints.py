"""The DLCC constraints on a simulated run: torque envelope (eqs. 21-22), tracking (eqs. 23-24),
ZMP inside the support polygon. Each gives a signed, normalized margin (>= 0 holds) and, where
it fails, violations naming the joint, the time and the size."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .simulate import SimResult
from .zmp import margin


@dataclass(frozen=True)
class Violation:
    """Where a constraint fails first, and by how much at its worst.

    Attributes:
        constraint: ``torque``, ``tracking`` or ``zmp``.
        joint: the joint name (torque), else "".
        time: first time it fails (s).
        worst_time: time of the largest violation (s).
        size: the largest violation, in the constraint's unit (N m, m, m).
    """

    constraint: str
    joint: str
    time: float
    worst_time: float
    size: float

    def __str__(self) -> str:
        unit = "N m" if self.constraint == "torque" else "m"
        where = f" on {self.joint}" if self.joint else ""
        return (f"{self.constraint}{where}: fails from t = {self.time:.3f} s, worst "
                f"{self.size:.4g} {unit} over at t = {self.worst_time:.3f} s")

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Check:
    """Margins (normalized: torque by stall torque, tracking by delta, ZMP by the polygon's
    inradius; >= 0 holds) and the violations of one run."""

    margins: dict
    violations: list
    where: dict  # constraint -> (joint, time) of its smallest margin

    @property
    def feasible(self) -> bool:
        return not self.violations

    @property
    def margin(self) -> float:
        return min(self.margins.values())

    @property
    def binding(self) -> str:
        return min(self.margins, key=self.margins.get)


def check(result: SimResult, joints: tuple[str, ...], stall_torque: np.ndarray, delta: float,
          completed: bool = True) -> Check:
    """Every constraint on ``result``. An unfinished run (stopped early) counts as infeasible."""
    margins, where, violations = {}, {}, []
    over = np.maximum(result.tau - result.upper, result.lower - result.tau)  # > 0 violates
    normalized = -over / stall_torque
    k, j = np.unravel_index(np.argmin(normalized), normalized.shape)
    margins["torque"], where["torque"] = float(normalized[k, j]), (joints[j], float(result.t[k]))
    for jj, name in enumerate(joints):
        violations += _violations(result.t, over[:, jj], "torque", name)
    track = result.error - delta
    margins["tracking"] = float(-track.max() / delta)
    where["tracking"] = ("", float(result.t[np.argmax(track)]))
    violations += _violations(result.t, track, "tracking", "")
    if result.zmp_margin is not None:
        scale = _inradius(result)
        margins["zmp"] = float(result.zmp_margin.min() / scale)
        where["zmp"] = ("", float(result.t[np.argmin(result.zmp_margin)]))
        violations += _violations(result.t, -result.zmp_margin, "zmp", "")
    if not completed and not violations:
        violations.append(Violation("run", "", float(result.t[-1]), float(result.t[-1]), np.inf))
    return Check(margins, violations, where)


def _violations(t, over, constraint, joint) -> list[Violation]:
    bad = over > 0
    if not bad.any():
        return []
    return [Violation(constraint, joint, float(t[np.argmax(bad)]), float(t[np.argmax(over)]),
                      float(over.max()))]


def _inradius(result: SimResult) -> float:
    """Distance from the first support polygon's centroid to its nearest edge (m)."""
    poly = result.support[0] if result.support is not None else None
    if poly is None:
        return 1.0
    return max(margin(poly.mean(axis=0), poly), 1e-6)
