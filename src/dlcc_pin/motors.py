"""Actuator models. The plant, the bounds and the constraints ask an :class:`Actuator` for the
torque available at a speed; none of them hard-codes a motor formula.

:class:`Motors` is the paper's DC motor line (eqs. 21-22) from a stall torque and a no-load speed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Protocol

import numpy as np

from .errors import MotorDataError


class Actuator(Protocol):
    """What the rest of the package asks of the actuators of the controlled joints."""

    names: tuple[str, ...]

    def bounds(self, speed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper torque limits (N m) at joint speeds ``speed`` (rad/s, last axis the
        joint)."""

    @property
    def torque_scale(self) -> np.ndarray:
        """Torque available at rest per joint (N m): the unit of torque margins and of R."""

    @property
    def speed_scale(self) -> np.ndarray:
        """Speed per joint (rad/s) beyond which the actuator has nothing left."""

    def scaled(self, factors: Mapping[str, float]) -> Actuator:
        """The same actuators with the torques of the named joints multiplied by their factor."""

    def as_dict(self) -> dict:
        """Per joint, the data that defines it."""


@dataclass(frozen=True)
class Motors:
    """DC motors of the controlled joints, in controlled-joint order (paper eqs. 21-22).

    Attributes:
        names: joint names.
        stall_torque: U_s per joint (N m).
        no_load_speed: omega_s per joint (rad/s); ``inf`` gives a constant limit +-U_s.
    """

    names: tuple[str, ...]
    stall_torque: np.ndarray
    no_load_speed: np.ndarray
    kind = "dc"

    def __post_init__(self):
        for name, u_s, w_s in zip(self.names, self.stall_torque, self.no_load_speed):
            if not (np.isfinite(u_s) and u_s > 0) or not w_s > 0:
                raise MotorDataError(
                    f"joint '{name}': stall torque {u_s} N m and no-load speed {w_s} rad/s must both "
                    "be positive; give them in the URDF <limit effort= velocity=> or as "
                    f"motors={{'{name}': (stall_torque, no_load_speed)}}"
                )

    def bounds(self, speed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """-U_s - (U_s/w_s) w <= tau <= U_s - (U_s/w_s) w (N m) at speeds w (rad/s)."""
        upper = self.stall_torque - self._slope * speed
        return upper - self._span, upper

    @property
    def torque_scale(self) -> np.ndarray:
        return self.stall_torque

    @property
    def speed_scale(self) -> np.ndarray:
        return self.no_load_speed

    def scaled(self, factors: Mapping[str, float]) -> Motors:
        factor = np.array([factors.get(name, 1.0) for name in self.names], float)
        return replace(self, stall_torque=self.stall_torque * factor)

    @cached_property
    def _slope(self) -> np.ndarray:  # N m per rad/s
        return self.stall_torque / self.no_load_speed

    @cached_property
    def _span(self) -> np.ndarray:  # upper - lower (N m)
        return 2 * self.stall_torque

    def as_dict(self) -> dict:
        return {
            n: {"kind": self.kind, "stall_torque": float(u), "no_load_speed": float(w)}
            for n, u, w in zip(self.names, self.stall_torque, self.no_load_speed)
        }
