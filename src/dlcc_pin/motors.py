"""Speed-torque envelope of DC motors (paper eqs. 21-22)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .errors import MotorDataError


@dataclass(frozen=True)
class Motors:
    """Motors of the controlled joints, in controlled-joint order.

    Attributes:
        names: joint names.
        stall_torque: U_s per joint (N m).
        no_load_speed: omega_s per joint (rad/s); ``inf`` gives a constant limit +-U_s.
    """

    names: tuple[str, ...]
    stall_torque: np.ndarray
    no_load_speed: np.ndarray

    def __post_init__(self):
        for name, u_s, w_s in zip(self.names, self.stall_torque, self.no_load_speed):
            if not (np.isfinite(u_s) and u_s > 0) or not w_s > 0:
                raise MotorDataError(
                    f"joint '{name}': stall torque {u_s} N m and no-load speed {w_s} rad/s must both "
                    "be positive; give them in the URDF <limit effort= velocity=> or as "
                    f"motors={{'{name}': (stall_torque, no_load_speed)}}"
                )

    def bounds(self, speed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper torque limits (N m) at joint speeds ``speed`` (rad/s), eqs. 21-22.

        ``speed`` may have any leading shape; the last axis is the joint.
        """
        upper = self.stall_torque - self._slope * speed
        return upper - self._span, upper

    @cached_property
    def _slope(self) -> np.ndarray:  # N m per rad/s
        return self.stall_torque / self.no_load_speed

    @cached_property
    def _span(self) -> np.ndarray:  # upper - lower (N m)
        return 2 * self.stall_torque

    def as_dict(self) -> dict:
        return {
            n: {"stall_torque": float(u), "no_load_speed": float(w)}
            for n, u, w in zip(self.names, self.stall_torque, self.no_load_speed)
        }
