"""Motor sizing: the smallest factor on the stall torques that carries a given payload, and what
binds at that size."""

from __future__ import annotations

import copy
import time
from collections.abc import Iterable
from pathlib import Path

from . import config
from .errors import DlccError, JointNotFound


def size_motors(case_data: dict, folder: str | Path, target_mass: float,
                joints: Iterable[str] | None = None, rel_tol: float = 1e-3,
                max_scale: float = 100.0, progress=None, verify: bool = True) -> dict:
    """Smallest factor on the stall torques (of ``joints``, default all) carrying ``target_mass``.

    Feasibility grows with the factor, so this bisects on it (relative tolerance ``rel_tol``);
    each bisection run stops at its first violation (it is only asked whether it fails). With
    ``verify`` the case is then run whole at the found factor (``first_violation`` off), so that
    the result says what binds there and with which margin. ``progress``: an object with
    ``sized(scale, trial, seconds, whole)`` after each run and ``step(t, duration)`` as one goes
    (either may be missing).

    Returns {scale, joints, simulations, motors, target_kg, binding, margins, feasible} (the
    last three from the verifying run; ``binding`` a dict) and, under ``"_trial"``, that run.
    """
    from .dlcc import run

    folder = Path(folder)
    motors = config.robot_from(case_data, folder).motors
    chosen = list(joints or motors.names)
    for name in chosen:
        if name not in motors.names:
            raise JointNotFound(name, list(motors.names))
    runs = 0
    step = getattr(progress, "step", None)

    def table(scale: float) -> dict:
        return {n: spec.scaled(scale if n in chosen else 1.0).as_dict()
                for n, spec in zip(motors.names, motors.specs)}

    def trial(scale: float, first_violation: bool):
        nonlocal runs
        data = copy.deepcopy(case_data)
        data["robot"]["motors"] = table(scale)
        runs += 1
        started = time.perf_counter()
        cf = config.build(data, folder)
        out = run(cf.case, target_mass, first_violation=first_violation, progress=step)
        if hasattr(progress, "sized"):
            progress.sized(scale, out, time.perf_counter() - started, whole=not first_violation)
        return out, cf.case

    def feasible(scale: float) -> bool:
        return trial(scale, True)[0].feasible  # only asks whether it fails

    lo, hi = 0.0, 1.0
    while not feasible(hi):
        lo, hi = hi, 2 * hi
        if hi > max_scale:
            raise DlccError(f"{target_mass} kg is not carried even with {max_scale}x the stall "
                            "torque: another constraint (tracking, ZMP) binds")
    while hi - lo > rel_tol * hi:
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if feasible(mid) else (mid, hi)
    out = {"scale": hi, "joints": chosen, "simulations": runs, "motors": table(hi),
           "target_kg": target_mass, "rel_tol": rel_tol}
    if verify:
        final, case = trial(hi, False)
        check = final.check
        out |= {"simulations": runs, "feasible": check.feasible,
                "binding": check.binding.as_dict() | {"margin": check.margin},
                "margins": check.margins, "_trial": final, "_case": case}
    return out
