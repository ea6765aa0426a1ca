"""Dynamic Load Carrying Capacity: feasibility of one payload, the search, and the bounds.

* open-loop bound: with perfect tracking, the torque along the desired motion is affine in the
  payload mass, tau = tau_0(t) + m tau_1(t) (tau_1 from Pinocchio's joint-torque regressor), so the
  largest mass keeping it inside the envelope is a closed-form minimum over samples and joints;
* static capacity: the same with zero speed and acceleration (gravity against the stall torque);
* open-loop ZMP bound (wheeled bases): the ZMP is a ratio of two sums affine in the payload mass,
  so keeping it inside each edge of the support polygon is again a closed-form minimum;
* closed-loop DLCC: bracketed from the smallest open-loop bound, then a safeguarded regula falsi on the
  smallest normalized constraint margin, ending when the feasible and infeasible payloads are
  within ``tol``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from .base import BaseMotion
from .constraints import Check, Violation, check
from .errors import SearchError, SimulationDiverged
from .ik import DesiredTrajectory
from .robot import Payload, Robot, frame_index
from .sdc import SDCModel
from .sdre import build_controller
from .simulate import SimResult, SimSettings, jsonable, provenance, simulate
from .weights import bryson
from .zmp import contact_points, inward_edges, support_polygon
from .zmp import moments as zmp_moments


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


def run(case: Case, mass: float, diagnose: bool = False) -> Trial:
    """Simulate ``case`` carrying ``mass`` kg and check every constraint."""
    plant = case.robot.with_payload(case.payload(mass))
    spec = case.controller
    model_robot = plant if spec.knows_payload else case.robot
    model = SDCModel(model_robot, spec.feedforward, spec.nodes)
    Q, R = case.weights(model_robot)
    controller = build_controller(spec.kind, model, case.desired, Q, R, order=spec.order,
                                  split=spec.split, anchors=spec.anchors, solver=spec.solver,
                                  diagnose=diagnose)
    stall = plant.motors.stall_torque
    gross = _gross_violation(stall, case.delta)
    try:
        result = simulate(plant, controller, model, case.desired, case.sim, case.base,
                          list(case.contacts) or None, monitor=gross)
    except SimulationDiverged as exc:
        unstable = Violation("stability", "", exc.time, exc.time, np.inf)
        return Trial(mass, Check({"stability": -1.0}, [unstable], {"stability": ("", exc.time)}),
                     None)
    completed = result.status == "completed"
    return Trial(mass, check(result, plant.motors.names, stall, case.delta, completed), result)


def _gross_violation(stall, delta):
    """Stop a run early once it is hopeless: torque twice the stall or error ten times delta."""

    def monitor(k, tau, lower, upper, error):
        if np.max(np.maximum(tau - upper, lower - tau) / stall) > 1.0:
            return "torque more than twice over its envelope"
        if error > 10 * delta:
            return "tracking error above 10 delta"
        return None

    return monitor


# ======================================================================================= bounds


@dataclass(frozen=True)
class Bound:
    """A closed-form payload bound and where it binds."""

    mass: float
    joint: str
    time: float
    kind: str

    def as_dict(self):
        return {"mass": self.mass, "joint": self.joint, "time": self.time, "kind": self.kind}


def payload_torque(robot: Robot, payload: Payload, q, v, a) -> tuple[np.ndarray, np.ndarray]:
    """tau_0 (no payload) and tau_1 (per kg of payload) on the controlled joints, affine in mass.

    tau_1 = Y(q, v, a) pi_1, with Y Pinocchio's joint-torque regressor and pi_1 the dynamic
    parameters of 1 kg of the payload, expressed in its parent joint's frame.
    """
    model, data = robot.model, robot.model.createData()
    frame = model.frames[robot.frame_id]
    j = frame.parentJoint
    unit = replace(payload, mass=1.0,
                   inertia=None if payload.inertia is None else
                   np.asarray(payload.inertia) / max(payload.mass, 1e-300))
    pi = frame.placement.act(unit.spatial_inertia()).toDynamicParameters()
    tau0 = pin.rnea(model, data, q, v, a)[robot.ic].copy()
    Y = np.reshape(pin.computeJointTorqueRegressor(model, data, q, v, a), (model.nv, -1))
    tau1 = (Y[:, 10 * (j - 1): 10 * j] @ pi)[robot.ic]
    return tau0, tau1


def affine_bound(tau0: np.ndarray, tau1: np.ndarray, lower: np.ndarray, upper: np.ndarray):
    """Largest m >= 0 with lower <= tau0 + m tau1 <= upper at every (sample, joint), and where.

    Returns (mass, sample, joint); mass 0 if the bound fails already without payload.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        limit = np.where(tau1 > 0, (upper - tau0) / tau1,
                         np.where(tau1 < 0, (lower - tau0) / tau1, np.inf))
    limit = np.where((tau0 > upper) | (tau0 < lower), 0.0, limit)
    k, j = np.unravel_index(np.argmin(limit), limit.shape)
    return max(float(limit[k, j]), 0.0), int(k), int(j)


def open_loop_bound(case: Case) -> Bound:
    """Largest payload whose inverse-dynamics torque stays inside the envelope (perfect tracking)."""
    d, robot = case.desired, case.robot
    pairs = [payload_torque(robot, case.payload(1.0), q, v, a) for q, v, a in zip(d.q, d.v, d.a)]
    tau0, tau1 = np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])
    lower, upper = robot.motors.bounds(d.v[:, robot.ic])
    m, k, j = affine_bound(tau0, tau1, lower, upper)
    return Bound(m, robot.controlled[j], float(d.t[k]), "open_loop")


def zmp_bound(case: Case) -> Bound | None:
    """Largest payload whose ZMP stays in the support polygon with perfect tracking, or None
    without contacts. The ZMP is N(m) / D(m) with N and D affine in the payload mass, so each
    polygon edge gives  n . N(m) - offset D(m) >= 0, affine in m: a closed-form minimum."""
    if not case.contacts:
        return None
    d, robot = case.desired, case.robot
    unit = robot.with_payload(case.payload(1.0))
    m0, m1 = robot.model, unit.model
    data0, data1 = m0.createData(), m1.createData()
    ids = [frame_index(m0, name) for name in case.contacts]
    g0, g1 = [], []
    for q, v, a in zip(d.q, d.v, d.a):
        N0, D0 = zmp_moments(m0, data0, q, v, a)
        N1, D1 = zmp_moments(m1, data1, q, v, a)
        normals, offsets = inward_edges(support_polygon(contact_points(m0, data0, q, ids)))
        g0.append(normals @ N0 - offsets * D0)
        g1.append(normals @ (N1 - N0) - offsets * (D1 - D0))
    g0, g1 = np.array(g0), np.array(g1)
    m, k, _ = affine_bound(g0, g1, np.zeros_like(g0), np.full_like(g0, np.inf))
    return Bound(m, "", float(d.t[k]), "open_loop_zmp")


def static_bound(case: Case) -> Bound:
    """Largest payload held at rest at every pose of the path (gravity against stall torque)."""
    d, robot = case.desired, case.robot
    zero = np.zeros(robot.model.nv)
    pairs = [payload_torque(robot, case.payload(1.0), q, zero, zero) for q in d.q]
    tau0, tau1 = np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])
    stall = robot.motors.stall_torque
    m, k, j = affine_bound(tau0, tau1, -stall + 0 * tau0, stall + 0 * tau0)
    return Bound(m, robot.controlled[j], float(d.t[k]), "static")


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

    def evaluate(m):
        if len(trials) >= max_simulations:
            raise SearchError(f"no convergence within {max_simulations} simulations; "
                              "raise max_simulations or tol")
        trial = run(case, m)
        trials.append(trial)
        if progress:
            progress(trial)
        return trial

    ol, st, zb = open_loop_bound(case), static_bound(case), zmp_bound(case)
    guess = min(ol.mass, zb.mass) if zb else ol.mass
    lo, hi = _bracket(evaluate, guess, tol, max_mass)
    if lo is None:  # infeasible without payload
        return _result(case, tol, hi, hi, trials, ol, st, zb)
    if hi is None:
        raise SearchError(f"still feasible at max_mass = {max_mass} kg; raise max_mass")
    while hi.mass - lo.mass > tol:
        root = _secant(lo.mass, hi.mass, lo.check.margin, hi.check.margin)
        x = _aim(root, lo.mass, hi.mass, tol)
        trial = evaluate(x)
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


def _bracket(evaluate, guess, tol, max_mass):
    """(feasible trial, infeasible trial) around the root. From the open-loop guess, step 2 %
    towards the boundary; once two runs sit on the same side, extrapolate their margins (secant)
    and step just past the predicted root. (None, trial at 0) when even no payload fails."""
    first = evaluate(min(max(guess, tol), max_mass))
    step = max(0.02 * first.mass, 2 * tol)
    sign = 1.0 if first.feasible else -1.0  # search up from a feasible run, down from a failing one
    last, previous = first, None
    while True:
        x = last.mass + sign * step
        if previous is not None and last.check.margin != previous.check.margin:
            root = _secant(previous.mass, last.mass, previous.check.margin, last.check.margin)
            x = root + sign * step if (root - last.mass) * sign > 0 else x
        if sign < 0 and x <= tol:
            zero = evaluate(0.0)
            return (zero, last) if zero.feasible else (None, zero)
        if sign > 0 and last.mass >= max_mass:
            return last, None
        trial = evaluate(min(x, max_mass))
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
