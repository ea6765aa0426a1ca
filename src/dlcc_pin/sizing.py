"""Motor sizing: the smallest factor on the stall torques that carries a given payload."""

from __future__ import annotations

import copy
from collections.abc import Iterable
from pathlib import Path

from . import config
from .errors import DlccError, JointNotFound


def size_motors(case_data: dict, folder: str | Path, target_mass: float,
                joints: Iterable[str] | None = None, rel_tol: float = 1e-3,
                max_scale: float = 100.0) -> dict:
    """Smallest factor on the stall torques (of ``joints``, default all) carrying ``target_mass``.

    Feasibility grows with the factor, so this bisects on it (relative tolerance ``rel_tol``).
    Returns the scale, the motors it gives, and the simulations used.
    """
    from .dlcc import run

    folder = Path(folder)
    motors = config.robot_from(case_data, folder).motors
    chosen = list(joints or motors.names)
    for name in chosen:
        if name not in motors.names:
            raise JointNotFound(name, list(motors.names))
    runs = 0

    def table(scale: float) -> dict:
        return {n: spec.scaled(scale if n in chosen else 1.0).as_dict()
                for n, spec in zip(motors.names, motors.specs)}

    def feasible(scale: float) -> bool:
        nonlocal runs
        data = copy.deepcopy(case_data)
        data["robot"]["motors"] = table(scale)
        runs += 1
        cf = config.build(data, folder)
        return run(cf.case, target_mass, first_violation=True).feasible  # only asks whether it fails

    lo, hi = 0.0, 1.0
    while not feasible(hi):
        lo, hi = hi, 2 * hi
        if hi > max_scale:
            raise DlccError(f"{target_mass} kg is not carried even with {max_scale}x the stall "
                            "torque: another constraint (tracking, ZMP) binds")
    while hi - lo > rel_tol * hi:
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if feasible(mid) else (mid, hi)
    return {"scale": hi, "joints": chosen, "simulations": runs, "motors": table(hi)}
