"""Where a constraint binds, and where it fails: the one shape every report of it takes."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class Binding:
    """Where a constraint binds: its name, the joint (or ""), the time (s) and, when even no
    payload is feasible, the reason."""

    constraint: str
    joint: str = ""
    time: float = math.nan
    reason: str = ""

    def __str__(self) -> str:
        where = f" on {self.joint}" if self.joint else ""
        return f"{self.constraint}{where} at t = {self.time:.3f} s"

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Violation:
    """Where a constraint fails first, and by how much at its worst.

    Attributes:
        constraint: the constraint's name.
        joint: the joint name (torque), else "".
        time: first time it fails (s).
        worst_time: time of the largest violation (s).
        size: the largest violation, in ``unit``.
        unit: N m, m, ...
    """

    constraint: str
    joint: str
    time: float
    worst_time: float
    size: float
    unit: str = ""

    def __str__(self) -> str:
        where = f" on {self.joint}" if self.joint else ""
        return (f"{self.constraint}{where}: fails from t = {self.time:.3f} s, worst "
                f"{self.size:.4g} {self.unit} over at t = {self.worst_time:.3f} s")

    @property
    def binding(self) -> Binding:
        return Binding(self.constraint, self.joint, self.time)

    def as_dict(self) -> dict:
        return asdict(self)
