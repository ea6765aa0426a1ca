"""The paper's two cases: robot, task and constraints (values and reasons in models/urdf/README.md)."""

from __future__ import annotations

import contextlib
from dataclasses import replace
from pathlib import Path

import numpy as np

from .base import base_motion
from .dlcc import Case, search
from .errors import DlccError, SearchError, TaskError
from .ik import DesiredTrajectory, Task, desired_trajectory, solve_position
from .provenance import dumps
from .results import ResultWriter, commit_member, write_run, write_text
from .robot import Robot, load_robot
from .sdre import ControllerSpec
from .simulate import SimSettings
from .trajectory import OutAndBack, line, square, time_grid, waypoints

SIXR_P0, SIXR_PF, SIXR_DURATION, SIXR_DELTA = (0.55, -0.1, 0.5), (0.1, -0.3, 0.22), 10.0, 0.022
# Elbow-up seed with the wrist in the arm's plane (theta_5 = -90 deg, theta_6 = 0).
SIXR_SEED = np.array([-0.2, -0.5, 1.0, 0.0, -np.pi / 2, 0.0])
MOBILE_DURATION, MOBILE_DELTA, MOBILE_SIDE = 12.0, 0.02, 1.0
# Upper-left corner of the square (m): puts the arm's relative path 0.5 m from F (see README).
MOBILE_UPPER_LEFT = (0.5 - 0.5 / np.sqrt(2), 0.5 + 0.5 / np.sqrt(2))
MOBILE_BASE_POINTS = ((0, 0), (1, 0), (2, 0), (1, 0), (0, 0))  # F at the square's corner times
MOBILE_SEED = np.array([0.5, 1.0])  # elbow on the positive side
MOBILE_L0 = 0.4
# The mobile task's timing, by name (models/urdf/README.md):
#   rest_to_rest: each side of the square rest to rest in 3 s; F stops at (1, 0), (2, 0), (1, 0)
#     when the tip reaches each corner.
#   perimeter: one quintic in arc length round the whole square (corners at 4.31, 6 and 7.69 s,
#     passed at 0.53, 0.63 and 0.53 m/s), each corner rounded over +-MOBILE_BLEND of arc length
#     (a sharp corner is a step in the desired velocity: no weight scale keeps the torques inside
#     their envelopes through it, even without payload); F_x = 1 - cos(2 pi psi(s)) with the same
#     s and psi = s + beta s (1 - s) warped so that F turns round at (2, 0) when s = MOBILE_TURN
#     (t = 5.74 s), which keeps the elbow between 47 and 145 deg.
MOBILE_TASKS = ("rest_to_rest", "perimeter")
MOBILE_TURN = 0.46
MOBILE_BLEND = 0.09  # m: cuts each corner by 0.156 * 0.09 * sqrt(2) = 19.9 mm, within delta

def sixr_robot(**options) -> Robot:
    return load_robot("sixr", **options)


def mobile_robot(**options) -> Robot:
    return load_robot("mobile_2link", prescribed=("x_f", "y_f", "theta_0"), **options)


def sixr_task(robot: Robot) -> Task:
    """Line P0 -> Pf in 10 s (quintic); the tool turns from its natural pose at P0 to that at Pf.

    The natural pose: elbow up, wrist in the arm's vertical plane (theta_5 = -90 deg,
    theta_6 = 0), found by a position solve of joints 1-4 from the seed.
    """
    arm = list(robot.controlled[:4])
    q0 = solve_position(robot, SIXR_P0, SIXR_SEED, arm)
    qf = solve_position(robot, SIXR_PF, q0, arm)
    R0, Rf = robot.frame_pose(q0).rotation, robot.frame_pose(qf).rotation
    return Task(line(SIXR_P0, SIXR_PF, SIXR_DURATION), orientation=(R0, Rf), seed=q0)


def _checked(task: str) -> str:
    if task not in MOBILE_TASKS:
        raise TaskError(f"unknown mobile task '{task}'; choose one of {', '.join(MOBILE_TASKS)}")
    return task


def mobile_base_path(task: str = "rest_to_rest"):
    """The path of F: stops at the corner times (rest_to_rest) or one out-and-back (perimeter)."""
    if _checked(task) == "perimeter":
        return waypoints([(0, 0), (2, 0)], [MOBILE_DURATION], OutAndBack(turn=MOBILE_TURN))
    return waypoints(MOBILE_BASE_POINTS, [MOBILE_DURATION / 4] * 4)


def mobile_base(t: np.ndarray, task: str = "rest_to_rest"):
    """F from the origin to (2, 0) and back (``task``: see MOBILE_TASKS)."""
    return base_motion(mobile_base_path(task), t, MOBILE_L0)


def mobile_path(task: str = "rest_to_rest", blend: float | None = None):
    """The tip's 1 m square in 12 s, clockwise from its upper-left corner.

    ``blend``: corner rounding of the perimeter task (m of arc length; None: MOBILE_BLEND).
    """
    if _checked(task) == "rest_to_rest":
        return square(MOBILE_UPPER_LEFT, MOBILE_SIDE, MOBILE_DURATION)
    return square(MOBILE_UPPER_LEFT, MOBILE_SIDE, MOBILE_DURATION, timing="perimeter",
                  blend=MOBILE_BLEND if blend is None else blend)


def mobile_task(t: np.ndarray, task: str = "rest_to_rest", blend: float | None = None) -> Task:
    """The 1 m square in 12 s, clockwise from its upper-left corner; F to (2, 0) and back."""
    return Task(mobile_path(task, blend), base=mobile_base(t, task), seed=MOBILE_SEED)


def sixr_desired(robot: Robot, dt: float) -> DesiredTrajectory:
    return desired_trajectory(robot, sixr_task(robot), time_grid(SIXR_DURATION, dt))


def mobile_desired(robot: Robot, dt: float, task: str = "rest_to_rest",
                   blend: float | None = None) -> DesiredTrajectory:
    t = time_grid(MOBILE_DURATION, dt)
    return desired_trajectory(robot, mobile_task(t, task, blend), t)


# ===================================================================================== reproduce

CONTACTS = ("wheel_left_contact", "wheel_right_contact", "castor_contact")
CASES = ("sixr", "mobile")
PAPER_RESULTS = {
    "sixr": {"dlcc_kg": 1.0, "notes": "motors at their largest torque at the start of the motion"},
    "mobile": {"dlcc_kg": 6.1, "notes": "largest tracking error near t = 4 s on the upper side; "
                                        "ZMP inside the wheel/castor triangle"},
}


def case(name: str, dt: float = 1e-3, control_period: float = 1e-3,
         controller: ControllerSpec | None = None, robot: Robot | None = None,
         task: str = "rest_to_rest", blend: float | None = None) -> Case:
    """The paper's case ``name`` (``sixr`` or ``mobile``) ready for :func:`dlcc.search`.

    ``task``, ``blend``: the mobile task's timing (MOBILE_TASKS) and the perimeter task's corner
    rounding (:func:`mobile_path`); unused for the 6R.
    """
    controller = controller or ControllerSpec()
    if name not in CASES:
        raise SearchError(f"unknown paper case '{name}'; choose one of {', '.join(CASES)}")
    settings = SimSettings(dt, control_period)
    if name == "sixr":
        robot = robot or sixr_robot()
        return Case(robot, sixr_desired(robot, control_period), SIXR_DELTA, controller, settings,
                    name="sixr")
    robot = robot or mobile_robot()
    base = mobile_base(time_grid(MOBILE_DURATION, dt / 2), task)
    return Case(robot, mobile_desired(robot, control_period, task, blend), MOBILE_DELTA, controller,
                settings, base, CONTACTS, name="mobile" if task == "rest_to_rest" else f"mobile_{task}")


def reproduce_all(names, out: Path, controllers=("exact", "series"), force: bool = False,
                  dt: float = 1e-3, control_period: float = 1e-3, tol: float = 0.01,
                  progress=None) -> dict:
    """:func:`reproduce` for each case, each written atomically as a result collection
    ``out/<case>`` (all output folders are checked before the first simulation)."""
    with contextlib.ExitStack() as stack:
        writers = {name: stack.enter_context(ResultWriter(out, name, force, kind="collection"))
                   for name in names}
        summaries = {}
        for name, writer in writers.items():
            summaries[name] = reproduce(name, writer.folder, controllers, dt, control_period, tol,
                                        progress)
            writer.commit(primary=controllers[0])
    return summaries


def reproduce(name: str, folder: Path, controllers=("exact", "series"), dt: float = 1e-3,
              control_period: float = 1e-3, tol: float = 0.01, progress=None) -> dict:
    """DLCC of a paper case with each controller, written into ``folder``: one result folder per
    controller, the paper's figures (from the first controller's run at its DLCC) in
    ``figures/`` and ``summary.json``."""
    folder = Path(folder)
    summary = {"case": name, "paper": PAPER_RESULTS[name], "results": {}}
    first = None
    base_case = case(name, dt, control_period)  # the desired motion is solved once
    for kind in controllers:
        c = replace(base_case, controller=ControllerSpec(kind=kind))
        result = search(c, tol=tol, progress=progress)
        trial = result.at_dlcc
        if trial.result is None:
            raise DlccError(f"{name} with the {kind} controller: the closed loop diverges even "
                            f"without payload ({result.binding.reason}); choose another "
                            "controller or softer weights")
        commit_member(folder, kind, lambda f, c=c, r=result: write_run(f, c.robot, r, c.delta))
        summary["results"][kind] = result_summary(result, trial.result)
        first = first or (c, trial.result)
    c, run_at_dlcc = first
    figures = paper_figures(name, run_at_dlcc, c.robot, c.delta, folder / "figures", c.desired)
    summary["figures"] = [str(f.relative_to(folder)) for f in figures]
    summary["assumptions"] = "models/urdf/README.md"
    write_text(folder / "summary.json", dumps(summary))
    return summary


def result_summary(result, run) -> dict:
    """What summary.json says of one controller's DLCC: the record's verdict and the run's
    statistics at the DLCC."""
    return {"dlcc_kg": result.dlcc, "tol_kg": result.tol, "binding": result.binding.as_dict(),
            "margins_at_dlcc": result.margins,
            "bounds": {k: b.as_dict() for k, b in result.bounds.items()},
            "simulations": result.simulations, **run.stats()}


def summary_text(summary: dict) -> str:
    """The lines ``dlcc paper`` prints for one case."""
    lines = [f"{summary['case']}: paper reports DLCC = {summary['paper']['dlcc_kg']} kg"]
    for kind, r in summary["results"].items():
        b, bounds = r["binding"], r["bounds"]
        where = f" on {b['joint']}" if b["joint"] else ""
        zmp = f", ZMP {bounds['zmp']['mass']:.3f} kg" if "zmp" in bounds else ""
        lines.append(f"  {kind:<7} DLCC = {r['dlcc_kg']:.3f} kg (+- {r['tol_kg']} kg), bound by "
                     f"{b['constraint']}{where} at t = {b['time']:.2f} s, {r['simulations']} "
                     f"simulations; open-loop bounds: torque {bounds['torque']['mass']:.3f} kg"
                     f"{zmp}; largest error {r['largest_error_m'] * 1e3:.2f} mm at "
                     f"{r['largest_error_time_s']:.2f} s")
    lines.append(f"  figures: {len(summary['figures'])} files")
    return "\n".join(lines)


# ===================================================================================== figures

# The paper's figures: (number, file stem, what). 6R: figs. 10-21; mobile: figs. 4-9.
MOBILE_FIGURES = ((4, "ee_path", "path"), (5, "tracking_error", "error"), (6, "angles", "q"),
                  (7, "velocities", "v"), (8, "zmp", "zmp"), (9, "torques", "torque"))
SIXR_PAIRS = (("joint1", "joint2"), ("joint3", "joint4"), ("joint5", "joint6"))


def paper_figures(name: str, run, robot: Robot, delta: float, out: Path,
                  desired=None) -> list[Path]:
    """Every figure the paper shows for case ``name``, numbered as in the paper, into ``out``."""
    from . import plots

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    joints = list(robot.controlled)
    files = []
    if name == "mobile":
        draw = {"path": lambda: plots.path_xy(run, base_xy=run.q[:, :2]),
                "error": lambda: plots.tracking_error(run, delta),
                "q": lambda: plots.joint_signal(run, robot, "q", joints, desired),
                "v": lambda: plots.joint_signal(run, robot, "v", joints, desired),
                "zmp": lambda: plots.zmp_path(run, run.q[:, :3]),
                "torque": lambda: plots.torques(run, robot, joints)}
        for number, stem, what in MOBILE_FIGURES:
            files.append(plots.save(draw[what](), out / f"fig{number:02d}_{stem}.png"))
        return files
    for n, pair in enumerate(SIXR_PAIRS):
        tag = f"joints_{pair[0][-1]}_{pair[1][-1]}"
        files.append(plots.save(plots.joint_signal(run, robot, "v", pair, desired),
                                out / f"fig{10 + n}_velocities_{tag}.png"))
        files.append(plots.save(plots.joint_signal(run, robot, "q", pair, desired),
                                out / f"fig{13 + n}_angles_{tag}.png"))
        files.append(plots.save(plots.torques(run, robot, pair), out / f"fig{16 + n}_torques_{tag}.png"))
    files.append(plots.save(plots.configurations_3d(run, robot), out / "fig19_configuration.png"))
    files.append(plots.save(plots.path_3d(run), out / "fig20_path.png"))
    files.append(plots.save(plots.tracking_error(run, delta), out / "fig21_tracking_error.png"))
    return sorted(files)
