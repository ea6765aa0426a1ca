"""One classical Runge-Kutta step of a second-order system on a Pinocchio configuration space."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def rk4_step(model: pin.Model, q: np.ndarray, v: np.ndarray, h: float, a1: np.ndarray,
             acceleration, mid: tuple, end: tuple) -> tuple[np.ndarray, np.ndarray]:
    """(q, v) after a step of ``h`` s from (q, v), whose acceleration there is ``a1``.

    ``acceleration(q, v, *mid)`` gives the acceleration at the half step and
    ``acceleration(q, v, *end)`` at the full step (the extra arguments say when: a time, a sample
    index, a torque). Positions move on the manifold (``pin.integrate``), so continuous and
    free joints are handled.
    """
    half, sixth = 0.5 * h, h / 6
    q2, v2 = pin.integrate(model, q, half * v), v + half * a1
    a2 = acceleration(q2, v2, *mid)
    q3, v3 = pin.integrate(model, q, half * v2), v + half * a2
    a3 = acceleration(q3, v3, *mid)
    q4, v4 = pin.integrate(model, q, h * v3), v + h * a3
    a4 = acceleration(q4, v4, *end)
    return (pin.integrate(model, q, sixth * (v + v4 + 2 * (v2 + v3))),
            v + sixth * (a1 + a4 + 2 * (a2 + a3)))
