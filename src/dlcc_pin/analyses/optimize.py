"""The motion that carries the most (issue 21): between a case's end configurations and in its
duration, the rest-to-rest joint motion and the payload m that maximize m under the case's
actuator limits, then verified in closed loop and compared with the case's own motion.

The program is :class:`transcription.Transcription` (a quintic plus quintic B-spline bumps per
joint, m one more variable, every constraint at the collocation samples, analytic gradients from
Pinocchio's RNEA derivatives). It is solved with scipy's SLSQP:

* it is small and dense: (joints x (intervals - 1) + 1) variables (43 for the UR5 at 8
  intervals) and a few thousand inequality rows whose Jacobian is dense in the few columns of a
  joint; SLSQP's sequential least-squares QP on a BFGS Lagrangian Hessian takes the exact
  constraint Jacobian and returns the multipliers, so first-order optimality is checked;
* it is already a dependency (scipy): nothing more to install on a clean machine. CasADi's Ipopt
  would need the dynamics in CasADi's graph (``pinocchio.casadi`` is not in the ``pin`` 4.1.0
  wheel) or numpy callbacks with a quasi-Newton Hessian, which is what SLSQP does already;
  Crocoddyl's DDP-family solvers bound the controls but take no free parameter such as m with
  path inequalities on it (whether a Crocoddyl wheel installs beside ``pin`` 4.1 was not checked).

The program is not convex; SLSQP starts from the better (by the payload it carries) of the
joint-space quintic and the least-squares fit of the case's own motion, and the result is never
worse than its start. The optimum is checked, not trusted: the payload of the written motion is
the case's open-loop bound on the case's own time grid (:class:`bounds.OpenLoop`, between the
collocation samples too), and its closed-loop DLCC is the case's search (:func:`dlcc.search`).
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy.optimize import minimize, nnls

from ..capacity.bounds import Bound, OpenLoop
from ..capacity.dlcc import Case, DLCCResult, search
from ..errors import DlccError
from ..provenance import jsonable
from ..task.ik import Task, desired_trajectory
from ..task.trajectory import SplinePath, time_grid
from .transcription import ACTIVE, FEASIBLE, Transcription


@dataclass
class Optimum:
    """The solved program: the variables, the written motion and the solver's record.

    Attributes:
        transcription: the program.
        x: its solution (coefficients, payload).
        mass: the payload the motion carries on the collocation samples (kg), never above the
            solver's and with every row met there.
        start: which start the solver took (``quintic`` or ``own motion``) and its payload.
        path: the motion as a :class:`trajectory.SplinePath` (exactly the optimized motion):
            the least-effort one when phase 2 ran, else the most-payload one.
        record: solver status, iterations, evaluations, first-order optimality, wall time.
        candidates: the motions of both phases by name (``most payload``, ``least effort``),
            which :func:`compare` verifies in closed loop.
    """

    transcription: Transcription
    x: np.ndarray
    mass: float
    start: dict
    path: SplinePath
    record: dict
    candidates: dict = field(default_factory=dict)

    def case(self, case: Case) -> Case:
        """``case`` with this motion as its desired motion (on the case's own time grid)."""
        return moved(case, self.path)


def moved(case: Case, path: SplinePath) -> Case:
    """``case`` following the joint path ``path`` instead of its own motion (and its hold)."""
    task = Task(path, joint_space=True, hold=case.desired.info.get("hold_s", 0.0))
    t = time_grid(task.duration, case.sim.control_period)
    desired = desired_trajectory(case.robot, task, t)
    return replace(case, desired=desired, name=f"{case.name}_optimized")


def open_loop_capacity(case: Case) -> Bound:
    """The smallest open-loop bound of the case's constraints (perfect tracking, its time grid)."""
    bounds = OpenLoop(case, case.constraints()).bounds()
    return min(bounds.values(), key=lambda b: b.mass)


def optimize_motion(case: Case, intervals: int = 8, samples: int | None = None,
                    max_iter: int = 300, ftol: float = 1e-10, max_mass: float = 1000.0,
                    refinements: int = 4, reserve: float = 0.0,
                    least_effort: bool = True) -> Optimum:
    """Solve the program of ``case`` (module docstring) with SLSQP, refining the collocation.

    Phase 1 maximizes m. After each solve the motion is checked on the case's own time grid;
    where a row fails there (between collocation samples), those times join the samples and the
    program is solved again from where it stopped, up to ``refinements`` times. When the payload
    is set by a few instants (a hold at an end pose, one peak), many motions carry it and SLSQP
    stops at any of them, often one that rides the limits elsewhere too; phase 2
    (``least_effort``) then keeps the payload (m >= (1 - 1e-4) m*) and takes, among those
    motions, the one of least mean squared torque and speed use (:meth:`Transcription.effort`),
    refined the same way: it leaves headroom for the feedback wherever the payload allows.

    Args:
        case: the case; its desired motion gives the end configurations and the duration.
        intervals: spline intervals of the bumps; ``intervals - 1`` coefficients per joint.
        samples: collocation samples to begin with (default 16 per interval, + 1).
        max_iter, ftol: SLSQP's iteration cap per solve and its tolerance on the objective.
        max_mass: the payload's upper bound (kg).
        reserve: the share of the torque and speed limits the motion leaves for the feedback
            (:class:`transcription.Transcription`); the open-loop bound of the result is still
            on the whole envelope.
        least_effort: run phase 2.
    """
    d = case.desired
    tr = Transcription(case, intervals, samples if samples is not None else 16 * intervals + 1,
                       reserve)
    fine = Transcription(case, intervals, d.t - d.t[0], reserve)  # the check: the case's grid
    starts = {"quintic": np.zeros((tr.n, tr.nb)),
              "own motion": tr.motion.fit(d.t - d.t[0], d.q)}
    masses = {name: fine.largest_mass(C, max_mass) for name, C in starts.items()}
    name = max(masses, key=masses.get)
    began = time.perf_counter()

    def most(tr, C):
        scale = max(tr.largest_mass(C, max_mass), 1.0)  # objective -m / scale: of order one
        gradient = np.zeros(tr.size)
        gradient[-1] = -1.0 / scale
        return _slsqp(tr, tr.pack(C, tr.largest_mass(C, max_mass)), lambda x: -x[-1] / scale,
                      lambda x: gradient, (0.0, max_mass), max_iter, ftol), scale

    tr, (solution, scale), rounds = _refined(case, tr, fine, starts[name], most, refinements,
                                             max_mass)
    C = tr.unpack(solution.x)[0]
    record = {
        "solver": "scipy SLSQP", "status": rounds[-1]["status"], "message": rounds[-1]["message"],
        "success": rounds[-1]["status"] == 0,
        "iterations": sum(r["iterations"] for r in rounds),
        "function_evaluations": sum(r["function_evaluations"] for r in rounds),
        "variables": tr.size, "constraint_rows": int(len(tr.kinds())),
        "collocation_samples": len(tr.t), "check_samples": len(fine.t), "intervals": intervals,
        "reserve": reserve, "rounds": rounds, "solver_mass_kg": float(solution.x[-1]),
        "max_violation": float(max(0.0, -tr.constraints(solution.x).min())),
        "optimality": first_order(tr, solution.x, getattr(solution, "multipliers", None), scale),
    }
    mass = fine.largest_mass(C, max_mass)
    candidates = {"most payload": spline_path(tr, tr.pack(C, mass))}
    if least_effort and mass > 0:
        keep = (1 - 1e-4) * mass

        def least(tr, C):
            return _slsqp(tr, tr.pack(C, keep), lambda x: tr.effort(x)[0],
                          lambda x: tr.effort(x)[1], (keep, keep), max_iter, ftol), None

        effort = fine.effort(fine.pack(C, keep))[0]
        tr2, (polished, _), rounds2 = _refined(case, tr, fine, C, least, refinements, max_mass,
                                               keep)
        C2 = tr2.unpack(polished.x)[0]
        mass2 = fine.largest_mass(C2, max_mass)
        record["least_effort"] = {
            "status": rounds2[-1]["status"], "message": rounds2[-1]["message"],
            "iterations": sum(r["iterations"] for r in rounds2), "rounds": rounds2,
            "kept_mass_kg": keep, "effort_before": effort,
            "effort_after": fine.effort(fine.pack(C2, keep))[0], "used": mass2 >= keep}
        if mass2 >= keep:
            tr, C, mass = tr2, C2, mass2
            candidates["least effort"] = spline_path(tr, tr.pack(C, mass))
    record["wall_s"] = time.perf_counter() - began
    if mass < masses[name]:  # a solver that ends worse than it began: keep the start
        C, mass = starts[name], masses[name]
        record["kept_start"] = True
        candidates = {"start": spline_path(tr, tr.pack(C, mass))}
    x = tr.pack(C, min(mass, tr.largest_mass(C, max_mass)))
    return Optimum(tr, x, mass, {"from": name, "mass_kg": masses[name], "candidates_kg": masses},
                   spline_path(tr, x), record, candidates)


def _refined(case, tr: Transcription, fine: Transcription, C, solve, refinements: int,
             max_mass: float, mass: float | None = None):
    """``solve(tr, C)`` -> (scipy result, extra), then the check on ``fine`` at the result's
    mass (or ``mass``); failing samples join the collocation, up to ``refinements`` times.
    Returns (the last program, the last (result, extra), one record per round)."""
    rounds = []
    for _ in range(refinements + 1):
        out = solve(tr, C)
        solution = out[0]
        C = tr.unpack(solution.x)[0]
        m = mass if mass is not None else min(float(solution.x[-1]), tr.largest_mass(C, max_mass))
        g = fine.constraints(fine.pack(C, m))
        failing = np.unique(fine.row_samples[(g < FEASIBLE) & (fine.row_samples >= 0)])
        rounds.append({"samples": len(tr.t), "status": int(solution.status),
                       "message": str(solution.message), "iterations": int(solution.nit),
                       "function_evaluations": int(solution.nfev),
                       "solver_mass_kg": float(solution.x[-1]),
                       "failing_check_samples": int(len(failing))})
        if not len(failing) or len(rounds) > refinements:
            return tr, out, rounds
        tr = Transcription(case, tr.motion.intervals, np.r_[tr.t, fine.t[failing]], tr.reserve)
    return tr, out, rounds


def _slsqp(tr: Transcription, x0: np.ndarray, objective, gradient, mass_bounds, max_iter: int,
           ftol: float):
    return minimize(objective, x0, jac=gradient, method="SLSQP",
                    bounds=[(None, None)] * (tr.size - 1) + [mass_bounds],
                    constraints=[{"type": "ineq", "fun": tr.constraints, "jac": tr.jacobian}],
                    options={"maxiter": max_iter, "ftol": ftol})


def spline_path(tr: Transcription, x: np.ndarray, refine: int = 2) -> SplinePath:
    """The motion of ``x`` as a :class:`SplinePath` through it at the knot times (each interval
    cut in ``refine``): the interpolating quintic spline is the motion itself."""
    times = np.linspace(0.0, tr.motion.duration, tr.motion.intervals * refine + 1)
    q = tr.trajectory(x, times)[0]
    return SplinePath(q, np.diff(times))


def first_order(tr: Transcription, x: np.ndarray, multipliers=None, scale: float = 1.0) -> dict:
    """First-order optimality of maximizing m at ``x``: the stationarity residual
    |grad f - J_A^T lambda| / |grad f| (f = -m) with lambda >= 0 on the active rows (g <= 1e-6)
    by non-negative least squares, and with the solver's own multipliers when given; the active
    rows and the multipliers' sum by constraint kind."""
    g, J = tr.evaluate(x)
    grad = np.zeros(tr.size)
    grad[-1] = -1.0
    active = np.flatnonzero(g <= ACTIVE)
    kinds = tr.kinds()
    lam, residual = nnls(J[active].T, grad, maxiter=50 * max(len(active), 1)) if len(active) \
        else (np.zeros(0), float(np.linalg.norm(grad)))
    by_kind = {}
    for kind in np.unique(kinds[active]):
        pick = kinds[active] == kind
        by_kind[str(kind)] = {"active_rows": int(pick.sum()), "multiplier_sum": float(lam[pick].sum())}
    out = {"active_tolerance": ACTIVE, "active_rows": int(len(active)),
           "stationarity_nnls": float(residual), "by_kind": by_kind,
           "complementarity": 0.0}
    if multipliers is not None and len(np.ravel(multipliers)) == len(g):
        mu = np.ravel(multipliers) * scale  # the solver's objective was -m / scale
        out["stationarity_solver"] = float(np.linalg.norm(grad - J.T @ mu))
        out["complementarity"] = float(np.abs(mu * g).max())
        out["negative_multiplier"] = float(max(0.0, -mu.min()))
    return out


# ==================================================================================== the job


@dataclass
class Comparison:
    """The optimized motion against the case's own, open loop and closed loop."""

    optimum: Optimum
    own: Case
    optimized: Case
    own_open_loop: Bound
    optimized_open_loop: Bound
    own_dlcc: DLCCResult
    optimized_dlcc: DLCCResult
    wall_s: dict = field(default_factory=dict)
    path: SplinePath | None = None  # the chosen candidate's motion
    chosen: str = ""
    candidates: dict = field(default_factory=dict)  # name -> its open- and closed-loop payloads

    def as_dict(self) -> dict:
        o, own = self.optimized_dlcc, self.own_dlcc
        return {
            "case": self.own.name,
            "motion": {"end_points_rad": [self.optimum.transcription.motion.q0.tolist(),
                                          self.optimum.transcription.motion.qf.tolist()],
                       "duration_s": self.optimum.transcription.motion.duration,
                       "intervals": self.optimum.transcription.motion.intervals,
                       "written_points": len(self.path.points)},
            "program_mass_kg": self.optimum.mass,
            "chosen": self.chosen, "candidates": self.candidates,
            "start": self.optimum.start,
            "open_loop": {"own_kg": self.own_open_loop.mass,
                          "own_binding": self.own_open_loop.as_dict(),
                          "optimized_kg": self.optimized_open_loop.mass,
                          "optimized_binding": self.optimized_open_loop.as_dict(),
                          "gained_kg": self.optimized_open_loop.mass - self.own_open_loop.mass},
            "closed_loop": {"controller": self.own.controller.kind, "tol_kg": o.tol,
                            "own_kg": own.dlcc, "own_binding": own.binding.as_dict(),
                            "own_simulations": own.simulations,
                            "optimized_kg": o.dlcc, "optimized_binding": o.binding.as_dict(),
                            "optimized_simulations": o.simulations,
                            "gained_kg": o.dlcc - own.dlcc,
                            "optimized_below_open_loop_kg": self.optimized_open_loop.mass - o.dlcc},
            "solver": self.optimum.record, "wall_s": self.wall_s,
        }

    def summary(self) -> str:
        d = self.as_dict()
        ol, cl, s = d["open_loop"], d["closed_loop"], d["solver"]
        b = self.optimized_dlcc.binding
        return "\n".join([
            f"{d['case']}: the optimized motion carries {ol['optimized_kg']:.3f} kg open loop "
            f"(its own motion {ol['own_kg']:.3f} kg: {ol['gained_kg']:+.3f} kg)",
            f"  closed loop ({cl['controller']}, +- {cl['tol_kg']} kg): {cl['optimized_kg']:.3f} kg,"
            f" bound by {b} (own motion {cl['own_kg']:.3f} kg: {cl['gained_kg']:+.3f} kg; "
            f"{cl['optimized_below_open_loop_kg']:.3f} kg below its open-loop bound)",
            "  candidates in closed loop: " + ", ".join(
                f"{n} {v['closed_loop_kg']:.3f} kg" if v["closed_loop_kg"] is not None
                else f"{n} cannot run ({v['reason']})" for n, v in d["candidates"].items())
            + f" (kept: {d['chosen']})",
            f"  {s['solver']}: {s['message']} after {s['iterations']} iterations"
            + (f" (+ {s['least_effort']['iterations']} for the least effort)"
               if s.get("least_effort", {}).get("used") else "")
            + f", {s['wall_s']:.1f} s; stationarity {s['optimality']['stationarity_nnls']:.1e}, "
            f"largest violation {s['max_violation']:.1e}",
        ] + ([] if s["success"] else [
            f"  NOTE: SLSQP did not converge (status {s['status']}): the motion written is where it "
            "stopped, not an optimum; the numbers above are that motion's, verified as they are "
            "(try a smaller --reserve, more --max-iter or fewer --intervals)"]))


def compare(case: Case, intervals: int = 8, samples: int | None = None, tol: float = 0.01,
            max_mass: float = 1000.0, max_simulations: int = 30, max_iter: int = 300,
            reserve: float = 0.0, progress=None) -> Comparison:
    """Optimize the motion of ``case`` (:func:`optimize_motion`), verify each of its candidate
    motions (most payload, least effort) in closed loop and keep the one with the larger DLCC
    (then the larger open-loop bound); the same two numbers for the case's own motion."""
    began = time.perf_counter()
    optimum = optimize_motion(case, intervals, samples, max_iter, max_mass=max_mass,
                              reserve=reserve)
    wall = {"optimize": time.perf_counter() - began}
    began = time.perf_counter()
    own_bound, own = open_loop_capacity(case), search(case, tol, max_mass, max_simulations,
                                                      progress=progress)
    wall["own_search"] = time.perf_counter() - began
    began = time.perf_counter()
    verified, table = {}, {}
    for name, path in optimum.candidates.items():
        c = moved(case, path)
        bound = open_loop_capacity(c)
        try:
            result = search(c, tol, max_mass, max_simulations, progress=progress)
        except DlccError as exc:  # e.g. a motion whose closed loop is too fast to sample
            table[name] = {"open_loop_kg": bound.mass, "closed_loop_kg": None, "reason": str(exc)}
            continue
        verified[name] = (c, bound, result, path)
        table[name] = {"open_loop_kg": bound.mass, "closed_loop_kg": result.dlcc,
                       "binding": result.binding.as_dict()}
    wall["optimized_searches"] = time.perf_counter() - began
    if not verified:
        raise DlccError("no optimized motion can be searched in closed loop: " + "; ".join(
            f"{n}: {v['reason']}" for n, v in table.items()))
    chosen = max(verified, key=lambda n: (verified[n][2].dlcc, verified[n][1].mass))
    c, bound, result, path = verified[chosen]
    return Comparison(optimum, case, c, own_bound, bound, own, result, wall, path, chosen, table)


def optimize_case(case_path: str | Path, out: str | Path, force: bool = False, intervals: int = 8,
                  samples: int | None = None, tol: float | None = None, max_iter: int = 300,
                  duration: float | None = None, reserve: float = 0.0,
                  progress=None, figures: str = "basic") -> tuple[Comparison, Path]:
    """``dlcc optimize``: :func:`compare` on a case file (its motion's time ``duration`` s when
    given; ``reserve``: :func:`optimize_motion`), written atomically to ``out/<name>_optimized``:
    a collection of the result folders ``optimized/`` (the primary one, which ``dlcc plot`` and
    ``dlcc play`` show) and ``own/``, the optimized motion as the case file ``optimized.toml``,
    the record ``optimize.json`` and ``figures/`` (joint paths, torque use; ``figures =
    "none"``: no figures). The output folder is checked before anything runs.

    Returns (the comparison, the result folder).
    """
    from ..errors import CaseFileError
    from ..files import config, results
    from ..report.saved import draw

    case_path = Path(case_path)
    data = config.load_toml(case_path)
    name = f"{data.get('name', 'case')}_optimized"
    overrides = {}
    if duration is not None:
        if not (np.isfinite(duration) and duration > 0):
            raise CaseFileError(f"--duration must be a positive time in s, got {duration}")
        task = data["task"]
        if task.get("durations") is not None and task["kind"] in ("joint", "waypoints"):
            total = sum(task["durations"])
            overrides["task"] = {"durations": [d * duration / total for d in task["durations"]]}
        else:
            overrides["task"] = {"duration": duration}
    with results.ResultWriter(out, name, force, kind="collection",
                              inputs=[case_path]) as writer:
        case_file = config.read(case_path, overrides)
        s = case_file.search
        result = compare(case_file.case, intervals, samples, tol if tol is not None else s.tol,
                         s.max_mass, s.max_simulations, max_iter, reserve, progress)
        folder = writer.folder
        shutil.copyfile(case_path, folder / "case.toml")
        (folder / "overrides.json").write_text(json.dumps(overrides, indent=2))
        text = optimized_case_file(config.read_toml(case_path, "case file"), case_path.parent,
                                   result.path, f"{data.get('name', 'case')}_optimum")
        results.write_text(folder / "optimized.toml", text)
        for member, c, r in (("optimized", result.optimized, result.optimized_dlcc),
                             ("own", result.own, result.own_dlcc)):
            def fill(f, c=c, r=r):
                results.write_run(f, c.robot, r, c.delta)
                if figures != "none" and r.at_dlcc is not None and r.at_dlcc.result is not None:
                    draw(f / "figures", results.read(f, writing=True), figures)
            results.commit_member(folder, member, fill)
        if figures != "none":
            comparison_figures(result, folder / "figures")
        results.write_text(folder / "optimize.json",
                           json.dumps(result.as_dict(), indent=2, default=jsonable))
        return result, writer.commit(primary="optimized")


# ============================================================================== the case file


def optimized_case_file(data: dict, folder: Path, path: SplinePath, name: str) -> str:
    """The case file ``data`` (as read, relative paths from ``folder``) with its task replaced by
    the joint-space spline ``path``: ``dlcc run`` reruns, plots and plays the optimized motion."""
    data = json.loads(json.dumps(data))  # a deep copy
    robot = data["robot"]
    urdf = robot["urdf"]
    if urdf.endswith(".urdf") and not Path(urdf).is_absolute():
        robot["urdf"] = str((Path(folder) / urdf).resolve())
    if "package_dirs" in robot:
        robot["package_dirs"] = [str((Path(folder) / p).resolve()) for p in robot["package_dirs"]]
    data["name"] = name
    hold = {"hold": data["task"]["hold"]} if "hold" in data["task"] else {}
    data["task"] = {"kind": "joint", "timing": "spline",
                    "points": path.points.tolist(), "durations": path.durations.tolist(), **hold}
    head = ("# The motion that carries the most between this case's end points (dlcc optimize):\n"
            "# one quintic spline through these joint points, at rest at both ends.\n"
            "# Rerun it with: dlcc run optimized.toml --out OUT\n")
    return head + toml_text(data)


def toml_text(data: dict) -> str:
    """A TOML document of ``data`` (tables of strings, numbers, booleans, arrays and tables)."""
    lines: list[str] = []
    _table(data, [], lines)
    return "\n".join(lines).strip() + "\n"


def _table(table: dict, where: list[str], lines: list[str]) -> None:
    plain = {k: v for k, v in table.items() if not (isinstance(v, dict) and v)}
    nested = {k: v for k, v in table.items() if isinstance(v, dict) and v}
    if where and (plain or not nested):
        lines += ["", f"[{'.'.join(_key(k) for k in where)}]"]
    lines += [f"{_key(k)} = {_value(v)}" for k, v in plain.items()]
    for key, value in nested.items():
        _table(value, [*where, key], lines)


def _key(key: str) -> str:
    return key if key.replace("_", "").replace("-", "").isalnum() else json.dumps(key)


def _value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(float(value)) if isinstance(value, float) else str(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + "}"
    return "[" + ", ".join(_value(v) for v in value) + "]"


# ================================================================================== figures


def joint_paths(t, own: np.ndarray, optimized: np.ndarray, names, *, ax=None):
    """The joint angles of the case's own motion (dashed) and of the optimized one (rad)."""
    from ..report.plots import _axes, label

    ax = _axes(ax)
    for j, name in enumerate(names):
        (line,) = ax.plot(t, optimized[:, j], label=label(f"{name} optimized"))
        ax.plot(t, own[:, j], "--", color=line.get_color(), label=label(f"{name} own"))
    ax.set(xlabel="time (s)", ylabel="angle (rad)", title="joint paths: own (dashed), optimized")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return ax


def torque_use(case: Case, mass: float, title: str, *, ax=None):
    """Torque use along the case's desired motion at ``mass`` kg with perfect tracking: the
    motor torque over the envelope's limit on its side (1 and -1 are the envelope)."""
    from ..report.plots import _axes, label

    ax = _axes(ax)
    terms = OpenLoop(case, [])
    tau0, tau1 = terms.payload_torques
    tau = tau0 + mass * tau1
    lower, upper = case.robot.motors.bounds(case.desired.v[:, case.robot.ic])
    use = np.where(tau >= 0, tau / upper, -tau / lower)
    for j, name in enumerate(case.robot.controlled):
        ax.plot(case.desired.t, use[:, j], label=label(name))
    for level in (1.0, -1.0):
        ax.axhline(level, color="k", lw=0.8, ls=":")
    ax.set(xlabel="time (s)", ylabel="torque / limit", ylim=(-1.1, 1.1),
           title=f"{title} at {mass:.2f} kg")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return ax


def comparison_figures(result: Comparison, out: Path) -> list[Path]:
    """``joint_paths.png`` and ``torque_use.png`` (each motion at its open-loop capacity)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..report.plots import save

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ic = result.own.robot.ic
    files = [save(joint_paths(result.own.desired.t, result.own.desired.q[:, ic],
                              result.optimized.desired.q[:, ic], result.own.robot.controlled),
                  out / "joint_paths.png")]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    torque_use(result.own, result.own_open_loop.mass, "own motion", ax=axes[0])
    torque_use(result.optimized, result.optimized_open_loop.mass, "optimized", ax=axes[1])
    files.append(save(axes[0], out / "torque_use.png"))
    return files
