"""The load carried by the payload frame: a mass, its centre of mass, and its size.

A payload is a point mass, a uniform solid (``box`` with ``size`` = (a, b, c) along the payload
frame's x, y, z; ``cylinder`` with ``radius`` and ``length`` along z; ``sphere`` with ``radius``),
or a given inertia tensor about its centre of mass. The DLCC search varies the mass: a solid keeps
its size (its density follows the mass), a given inertia scales with the mass (same shape and
density distribution). Everything else asks the payload for its spatial inertia.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from ..errors import PayloadError

Shape = Literal["point", "box", "cylinder", "sphere"]


def _inertia_matrix(value) -> np.ndarray:
    """A 3x3 tensor from a 3x3 or from its 6 entries (ixx, ixy, ixz, iyy, iyz, izz)."""
    tensor = np.asarray(value, float)
    if tensor.shape == (6,):
        ixx, ixy, ixz, iyy, iyz, izz = tensor
        tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    if tensor.shape != (3, 3) or not np.isfinite(tensor).all():
        raise PayloadError(f"payload inertia must be a finite 3x3 tensor or its 6 entries "
                           f"(ixx, ixy, ixz, iyy, iyz, izz), got {np.asarray(value).tolist()}")
    if not np.allclose(tensor, tensor.T, atol=1e-12 * (1 + np.abs(tensor).max())):
        raise PayloadError("payload inertia must be symmetric")
    eig = np.linalg.eigvalsh(tensor)
    tol = 1e-12 * max(1.0, np.abs(eig).max())
    if eig.min() < -tol or any(2 * e > eig.sum() + tol for e in eig):
        raise PayloadError(f"payload inertia with principal moments {np.round(eig, 9).tolist()} "
                           "kg m^2 is not a rigid body's (each >= 0, each at most the sum of the "
                           "other two)")
    return tensor


LARGEST = 100.0  # m: a payload's size, offset or radius of gyration beyond this is a unit slip


@dataclass(frozen=True)
class Payload:
    """A rigid load carried by the payload frame.

    Attributes:
        mass: kg.
        com: centre of mass in the payload frame (m).
        inertia: 3x3 inertia about the centre of mass (kg m^2) at this mass, or its 6 entries;
            None: from ``shape`` (a point mass by default).
        shape: ``point``, ``box``, ``cylinder`` or ``sphere`` (uniform density).
        size: box edges (a, b, c) along x, y, z (m). radius, length: cylinder (along z), sphere.
    """

    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: Sequence[float] | Sequence[Sequence[float]] | None = None
    shape: Shape = "point"
    size: tuple[float, float, float] | None = None
    radius: float | None = None
    length: float | None = None

    def __post_init__(self):
        if isinstance(self.mass, bool) or not isinstance(self.mass, int | float | np.floating):
            raise PayloadError(f"payload mass must be a number of kg, got {self.mass!r}")
        if not (np.isfinite(self.mass) and self.mass >= 0):
            raise PayloadError(f"payload mass must be finite and >= 0 kg, got {self.mass}")
        com = np.asarray(self.com, float)
        if com.shape != (3,) or not np.isfinite(com).all():
            raise PayloadError(f"payload centre of mass must be 3 finite numbers (m), got {self.com}")
        if np.abs(com).max() > LARGEST:
            raise PayloadError(f"payload centre of mass {com.tolist()} m is more than {LARGEST:g} m "
                               "from the payload frame: check the unit (m)")
        need = {"point": (), "box": ("size",), "cylinder": ("radius", "length"),
                "sphere": ("radius",)}
        if self.shape not in need:
            raise PayloadError(f"payload shape '{self.shape}' is not one of {', '.join(need)}")
        if self.inertia is not None and self.shape != "point":
            raise PayloadError("give the payload either an inertia or a shape, not both")
        for name in ("size", "radius", "length"):
            if getattr(self, name) is not None and name not in need[self.shape]:
                reads = " and ".join(need[self.shape]) or "no size (give a shape: box, cylinder "\
                    "or sphere)"
                raise PayloadError(f"a {self.shape} payload has no {name}, which would be ignored "
                                   f"(it reads {reads}); remove {name} or change the shape")
        for name in need[self.shape]:
            value = getattr(self, name)
            values = np.atleast_1d(np.asarray(value if value is not None else np.nan, float))
            if (name == "size" and values.shape != (3,)) or not (np.isfinite(values).all()
                                                                 and (values > 0).all()):
                raise PayloadError(f"a {self.shape} payload needs {name} > 0"
                                   + (" (3 edges, m)" if name == "size" else " (m)")
                                   + f", got {value}")
            if values.max() > LARGEST:
                raise PayloadError(f"a {self.shape} payload's {name} {value} m is over "
                                   f"{LARGEST:g} m: check the unit (m)")
        if self.inertia is not None:
            moments = np.linalg.eigvalsh(_inertia_matrix(self.inertia))
            if self.mass > 0 and np.sqrt(moments.max() / self.mass) > LARGEST:
                raise PayloadError(f"a payload inertia of {moments.max():.3g} kg m^2 at "
                                   f"{self.mass:g} kg spreads its mass over {LARGEST:g} m (its "
                                   "radius of gyration): check the units (kg m^2, about the "
                                   "centre of mass, at this mass)")

    def rotational_inertia(self) -> np.ndarray:
        """3x3 inertia about the centre of mass in the payload frame's axes (kg m^2)."""
        m = float(self.mass)
        if self.inertia is not None:
            return _inertia_matrix(self.inertia)
        if self.shape == "box":
            a, b, c = self.size
            return m / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
        if self.shape == "cylinder":
            r, h = self.radius, self.length
            side = m * (3 * r * r + h * h) / 12
            return np.diag([side, side, m * r * r / 2])
        if self.shape == "sphere":
            return np.eye(3) * 0.4 * m * self.radius**2
        return np.zeros((3, 3))

    def with_mass(self, mass: float) -> Payload:
        """The same payload with ``mass`` kg: a solid keeps its size, a given inertia scales."""
        if self.inertia is None:
            return replace(self, mass=float(mass))
        if not self.mass > 0:
            raise PayloadError("a payload given by its inertia needs its mass (> 0) to scale it")
        return replace(self, mass=float(mass),
                       inertia=tuple(map(tuple, _inertia_matrix(self.inertia) * (mass / self.mass))))

    def spatial_inertia(self):
        import pinocchio as pin

        return pin.Inertia(float(self.mass), np.asarray(self.com, float), self.rotational_inertia())

    @property
    def extent(self) -> float:
        """The radius of a sphere around it (m): for drawing (0 for a point mass)."""
        if self.shape == "box":
            return 0.5 * math.sqrt(sum(a * a for a in self.size))
        if self.shape == "cylinder":
            return math.hypot(self.radius, self.length / 2)
        return self.radius or 0.0
