"""Dynamic Load Carrying Capacity: feasibility of one payload and the search for the largest.

The search starts at the smallest open-loop bound (:mod:`bounds`, perfect tracking), aims its
second run where the open-loop margin of the binding constraint, shifted to match the first
run's closed-loop margin, reaches zero, then steps on a safeguarded regula falsi of the smallest
normalized constraint margin until the feasible and infeasible payloads are within ``tol``.
A run whose failure would close the bracket stops at its first violation (it is only asked
whether it fails), so its margin and the sizes in ``fails_above_with`` cover the part it ran.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .base import BaseMotion
from .bounds import Bound, OpenLoop, static_bound
from .constraints import Check, Violation, check
from .errors import SearchError, SimulationDiverged
from .ik import DesiredTrajectory
from .robot import Payload, Robot
from .sdc import SDCModel
from .sdre import build_controller
from .simulate import SimResult, SimSettings, jsonable, provenance, simulate
from .weights import bryson


@dataclass(frozen=True)
class ControllerSpec:
    """How to build the controller for each payload.

    ``Q``/``R`` None: Bryson's rule (:mod:`weights`) times ``q_scale``/``r_scale``.
    """

    kind: str = "exact"
    feedforward: str = "gravity"
    knows_payload: bool = True
    Q: np.ndarray | None = None
    R: np.ndarray | None = None
    q_scale: float = 1.0
    r_scale: float = 1.0
    order: int = 1
    expansion: str = "trajectory"
    spacing: float = 0.02
    split: str = "exact"
    anchors: int = 16
    solver: str = "newton"
    nodes: int = 2

    def as_dict(self) -> dict:
        out = {k: getattr(self, k) for k in self.__dataclass_fields__}
        for k in ("Q", "R"):
            out[k] = None if out[k] is None else np.asarray(out[k]).tolist()
        return out


@dataclass(frozen=True)
class Case:
    """A DLCC problem: robot without payload, desired motion, constraints, controller, settings."""

    robot: Robot
    desired: DesiredTrajectory
    delta: float
    controller: ControllerSpec = ControllerSpec()
    sim: SimSettings = SimSettings()
    base: BaseMotion | None = None
    contacts: tuple[str, ...] = ()
    payload_com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = "case"

    def __post_init__(self):
        if not (np.isfinite(self.delta) and self.delta > 0):
            raise SearchError(f"delta must be a positive distance in m, got {self.delta}")

    def payload(self, mass: float) -> Payload:
        return Payload(float(mass), self.payload_com)

    def weights(self, robot: Robot):
        spec = self.controller
        if spec.Q is not None and spec.R is not None:
            return np.asarray(spec.Q, float), np.asarray(spec.R, float)
        Q, R = bryson(robot, self.desired, self.delta, q_scale=spec.q_scale, r_scale=spec.r_scale)
        return (Q if spec.Q is None else np.asarray(spec.Q, float),
                R if spec.R is None else np.asarray(spec.R, float))


@dataclass
class Trial:
    """One simulated payload."""

    mass: float
    check: Check
    result: SimResult | None  # None when the run diverged

    @property
    def feasible(self) -> bool:
        return self.check.feasible


def run(case: Case, mass: float, diagnose: bool = False, first_violation: bool = False) -> Trial:
    """Simulate ``case`` carrying ``mass`` kg and check every constraint.

    A run stops early once it is hopeless (:func:`_monitor`) or, with ``first_violation``, at its
    first violation of any constraint (its margins and worst sizes then cover the part it ran).
    """
    plant = case.robot.with_payload(case.payload(mass))
    spec = case.controller
    model_robot = plant if spec.knows_payload else case.robot
    model = SDCModel(model_robot, spec.feedforward, spec.nodes)
    Q, R = case.weights(model_robot)
    controller = build_controller(spec.kind, model, case.desired, Q, R, order=spec.order,
                                  expansion=spec.expansion, spacing=spec.spacing, split=spec.split,
                                  anchors=spec.anchors, solver=spec.solver,
                                  diagnose=diagnose)
    stall = plant.motors.stall_torque
    monitor = _monitor(plant, case, first_violation)
    try:
        result = simulate(plant, controller, model, case.desired, case.sim, case.base,
                          list(case.contacts) or None, monitor=monitor)
    except SimulationDiverged as exc:
        unstable = Violation("stability", "", exc.time, exc.time, np.inf)
        return Trial(mass, Check({"stability": -1.0}, [unstable], {"stability": ("", exc.time)}),
                     None)
    completed = result.status == "completed"
    return Trial(mass, check(result, plant.motors.names, stall, case.delta, completed), result)


def _monitor(plant: Robot, case: Case, first_violation: bool):
    """Stop a run once it is hopeless (a torque over its envelope by more than the stall torque,
    or a tracking error above ten delta) or, with ``first_violation``, at any violation."""
    stall, delta = plant.motors.stall_torque, case.delta
    torque_slack, error_limit = (0.0, delta) if first_violation else (stall, 10 * delta)

    def monitor(rows: SimResult) -> str | None:
        if (np.maximum(rows.tau - rows.upper, rows.lower - rows.tau) > torque_slack).any():
            return "torque outside its envelope" + ("" if first_violation else " by > stall")
        if (rows.error > error_limit).any():
            return f"tracking error above {error_limit:g} m"
        if first_violation and rows.zmp_margin is not None and (rows.zmp_margin < 0).any():
            return "ZMP outside the support polygon"
        return None

    return monitor


# ======================================================================================= search


@dataclass
class DLCCResult:
    """The capacity and everything that explains it."""

    dlcc: float
    tol: float
    binding: dict
    margins: dict
    next_failure: list
    open_loop: Bound
    static: Bound
    zmp_open_loop: Bound | None
    simulations: int
    history: list
    at_dlcc: Trial | None = field(repr=False, default=None)
    info: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {"dlcc_kg": self.dlcc, "tol_kg": self.tol, "binding": self.binding,
                "margins_at_dlcc": self.margins, "fails_above_with": self.next_failure,
                "open_loop_bound": self.open_loop.as_dict(), "static_bound": self.static.as_dict(),
                "open_loop_zmp_bound": self.zmp_open_loop.as_dict() if self.zmp_open_loop else None,
                "simulations": self.simulations, "history": self.history, **self.info}

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(json.dumps(self.as_dict(), indent=2, default=jsonable))
        return path


def search(case: Case, tol: float = 0.01, max_mass: float = 1000.0, max_simulations: int = 30,
           progress=None) -> DLCCResult:
    """The largest payload (kg) for which every constraint holds, to within ``tol``.

    Args:
        case: the problem.
        tol: width of the final bracket [feasible, infeasible] (kg).
        max_mass: give up expanding the bracket above this (kg).
        max_simulations: hard cap on closed-loop runs.
        progress: optional callable(trial) after each run.
    """
    if not (np.isfinite(tol) and tol > 0):
        raise SearchError(f"tol must be a positive mass in kg, got {tol}")
    if not (np.isfinite(max_mass) and max_mass > tol):
        raise SearchError(f"max_mass must exceed tol, got {max_mass} kg")
    trials: list[Trial] = []

    def evaluate(m, closing=False):  # closing: failing would end the search, so stop at it
        if len(trials) >= max_simulations:
            raise SearchError(f"no convergence within {max_simulations} simulations; "
                              "raise max_simulations or tol")
        trial = run(case, m, first_violation=closing)
        trials.append(trial)
        if progress:
            progress(trial)
        return trial

    open_loop = OpenLoop(case)
    ol, st, zb = open_loop.torque_bound(), static_bound(case), open_loop.zmp_bound()
    guess = min(ol.mass, zb.mass) if zb else ol.mass

    def aim(trial):
        return open_loop.root(trial.check.binding, trial.mass, trial.check.margin, max_mass)

    lo, hi = _bracket(evaluate, guess, tol, max_mass, aim)
    if lo is None:  # infeasible without payload
        return _result(case, tol, hi, hi, trials, ol, st, zb)
    if hi is None:
        raise SearchError(f"still feasible at max_mass = {max_mass} kg; raise max_mass")
    while hi.mass - lo.mass > tol:
        root = _secant(lo.mass, hi.mass, lo.check.margin, hi.check.margin)
        x = _aim(root, lo.mass, hi.mass, tol)
        trial = evaluate(x, closing=x - lo.mass <= tol)
        if trial.feasible:
            lo = trial
        else:
            hi = trial
    return _result(case, tol, lo, hi, trials, ol, st, zb)


def _aim(root: float, lo: float, hi: float, tol: float) -> float:
    """Where to run next: just past the estimated root, towards the farther end of the bracket,
    and where a run that lands on the expected side closes the bracket to within ``tol``."""
    if hi - root > root - lo:  # expect infeasible just above the root
        x = root + 0.45 * tol
        if root - lo <= 0.95 * tol:
            x = min(x, lo + 0.95 * tol)
    else:  # expect feasible just below it
        x = root - 0.45 * tol
        if hi - root <= 0.95 * tol:
            x = max(x, hi - 0.95 * tol)
    return min(max(x, lo + 0.05 * tol), hi - 0.05 * tol)


def _secant(a, b, ga, gb) -> float:
    if not (np.isfinite(ga) and np.isfinite(gb)) or ga == gb:
        return (a + b) / 2
    return a - ga * (b - a) / (gb - ga)


def _bracket(evaluate, guess, tol, max_mass, aim):
    """(feasible trial, infeasible trial) around the root. From the open-loop guess, run next
    just past ``aim(first)`` (the predicted root), else 2 % towards the boundary; once two runs
    sit on the same side, extrapolate their margins (secant) and step just past the predicted
    root. (None, trial at 0) when even no payload fails."""
    first = evaluate(min(max(guess, tol), max_mass))
    step = max(0.02 * first.mass, 2 * tol)
    sign = 1.0 if first.feasible else -1.0  # search up from a feasible run, down from a failing one
    last, previous = first, None
    predicted = aim(first)
    while True:
        x = last.mass + sign * step
        ahead = predicted is not None and (predicted - first.mass) * sign > -0.05 * tol
        if previous is None and ahead:
            x = predicted + sign * 0.45 * tol
        elif previous is not None and last.check.margin != previous.check.margin:
            root = _secant(previous.mass, last.mass, previous.check.margin, last.check.margin)
            x = root + sign * step if (root - last.mass) * sign > 0 else x
        if sign < 0 and x <= tol:
            zero = evaluate(0.0)
            return (zero, last) if zero.feasible else (None, zero)
        if sign > 0 and last.mass >= max_mass:
            return last, None
        x = min(x, max_mass)
        trial = evaluate(x, closing=sign > 0 and x - last.mass <= tol)
        if trial.feasible != last.feasible:
            return (trial, last) if trial.feasible else (last, trial)
        previous, last, step = last, trial, 2 * step


def _result(case, tol, lo, hi, trials, ol, st, zb) -> DLCCResult:
    feasible = lo.feasible
    dlcc = lo.mass if feasible else 0.0
    binding_check = lo.check
    constraint = binding_check.binding
    joint, time = binding_check.where[constraint]
    binding = {"constraint": constraint, "joint": joint, "time": time,
               "reason": "" if feasible else "; ".join(str(v) for v in lo.check.violations)}
    return DLCCResult(
        dlcc=dlcc, tol=tol, binding=binding, margins=binding_check.margins,
        next_failure=[v.as_dict() for v in hi.check.violations] if hi is not lo else [],
        open_loop=ol, static=st, zmp_open_loop=zb, simulations=len(trials),
        history=[{"mass": t.mass, "feasible": t.feasible, "margin": t.check.margin,
                  "binding": t.check.binding,
                  "status": t.result.status if t.result else "diverged"} for t in trials],
        at_dlcc=lo,
        info={"case": case.name, "delta_m": case.delta, "controller": case.controller.as_dict(),
              "sim": {"dt": case.sim.dt, "control_period": case.sim.control_period,
                      "saturate": case.sim.saturate},
              "payload_com": list(case.payload_com), "provenance": provenance(case.robot)},
    )
