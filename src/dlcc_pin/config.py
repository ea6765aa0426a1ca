"""Case files (TOML): any robot, any task, the constraints, the controller and the search.

Every key is checked: an unknown one is an error that names it and lists the valid ones. See
``examples/cases/ur5_line.toml`` for one commented example of every field.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from .base import base_motion
from .dlcc import Case, ControllerSpec
from .errors import DlccError
from .ik import Task, desired_trajectory
from .robot import Payload, load_robot
from .simulate import SimSettings
from .trajectory import line, polygon, square, time_grid, timing_law, waypoints


class CaseFileError(DlccError):
    """A case file that cannot be read or has wrong, missing or unknown keys."""


SCHEMA = {
    "name": str,
    "robot": {"urdf": str, "package_dirs": list, "payload_frame": str, "locked_joints": dict,
              "joint_limits": dict, "prescribed": list, "motors": dict},
    "task": {"kind": str, "points": list, "duration": float, "durations": list, "timing": str,
             "orientation": str, "seed": list, "upper_left": list, "side": float,
             "clockwise": bool, "min_singular_value": float,
             "base": {"points": list, "durations": list, "L0": float, "theta0": float}},
    "controller": {"kind": str, "feedforward": str, "knows_payload": bool, "q_scale": float,
                   "r_scale": float, "order": int, "expansion": str, "spacing": float,
                   "split": str, "anchors": int, "solver": str, "nodes": int},
    "constraints": {"delta": float, "contacts": list},
    "simulation": {"dt": float, "control_period": float, "saturate": bool},
    "search": {"tol": float, "max_mass": float, "payload_com": list},
}
REQUIRED = {"robot": ["urdf"], "task": ["kind"], "constraints": ["delta"]}
TASK_KINDS = ("line", "polygon", "waypoints", "square", "joint")


@dataclass(frozen=True)
class CaseFile:
    """A parsed case file: the problem and the search settings."""

    case: Case
    tol: float
    max_mass: float
    source: dict


def load_toml(path: str | Path) -> dict:
    """The raw, checked contents of a case file."""
    path = Path(path)
    if not path.exists():
        raise CaseFileError(f"case file '{path}' not found")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise CaseFileError(f"{path}: not valid TOML: {exc}") from None
    _check(data, SCHEMA, "")
    return data


def read(path: str | Path, overrides: dict | None = None) -> CaseFile:
    """Read a case file; ``overrides`` (same layout) win over the file."""
    path = Path(path)
    data = load_toml(path)
    for section, values in (overrides or {}).items():
        data.setdefault(section, {}).update(values)
    _check(data, SCHEMA, "")
    for section, keys in REQUIRED.items():
        for key in keys:
            if key not in data.get(section, {}):
                raise CaseFileError(f"{path}: [{section}] needs '{key}'")
    return build(data, path.parent)


def _check(data: dict, schema: dict, where: str) -> None:
    for key, value in data.items():
        if key not in schema:
            raise CaseFileError(f"unknown key '{where}{key}'; valid keys here: "
                                f"{', '.join(schema)}")
        expected = schema[key]
        if isinstance(expected, dict):
            if not isinstance(value, dict):
                raise CaseFileError(f"'{where}{key}' must be a table")
            if key not in ("motors", "locked_joints", "joint_limits"):
                _check(value, expected, f"{where}{key}.")
            continue
        ok = isinstance(value, (int, float)) if expected is float else isinstance(value, expected)
        if not ok or (expected in (int, float) and isinstance(value, bool)):
            raise CaseFileError(f"'{where}{key}' must be a {expected.__name__}, got {value!r}")


def robot_from(data: dict, folder: Path):
    """The robot of a case file (URDF paths relative to ``folder``)."""
    r = data["robot"]
    urdf = r["urdf"]
    if urdf.endswith(".urdf") and not Path(urdf).is_absolute():
        urdf = str(folder / urdf)
    return load_robot(urdf, payload_frame=r.get("payload_frame", "ee"),
                      package_dirs=[folder / d for d in r.get("package_dirs", [])],
                      motors={k: tuple(v) for k, v in r.get("motors", {}).items()},
                      prescribed=tuple(r.get("prescribed", [])),
                      locked_joints=r.get("locked_joints"),
                      joint_limits={k: tuple(v) for k, v in r.get("joint_limits", {}).items()})


def payload_of(data: dict, mass: float) -> Payload:
    """The payload a case file describes, with ``mass`` kg."""
    return Payload(float(mass), tuple(data.get("search", {}).get("payload_com", (0.0, 0.0, 0.0))))


def build(data: dict, folder: Path) -> CaseFile:
    """Turn checked case-file data into a :class:`Case` (paths relative to ``folder``)."""
    robot = robot_from(data, folder)
    sim = SimSettings(**data.get("simulation", {}))
    task = _task(data["task"], robot, sim)
    desired = desired_trajectory(robot, task, time_grid(task.duration, sim.control_period))
    base = _base(data["task"]["base"], task.duration, sim.dt / 2) if task.base else None
    spec = ControllerSpec(**data.get("controller", {}))
    s = data.get("search", {})
    c = data["constraints"]
    case = Case(robot, desired, c["delta"], spec, sim, base, tuple(c.get("contacts", [])),
                tuple(s.get("payload_com", (0.0, 0.0, 0.0))), data.get("name", "case"))
    return CaseFile(case, s.get("tol", 0.01), s.get("max_mass", 1000.0), data)


def _task(t: dict, robot, sim: SimSettings) -> Task:
    kind = t["kind"]
    if kind not in TASK_KINDS:
        raise CaseFileError(f"unknown task kind '{kind}'; choose one of {', '.join(TASK_KINDS)}")
    law = timing_law(t.get("timing", "quintic"))
    if kind == "square":
        path = square(t["upper_left"], t.get("side", 1.0), t["duration"],
                      t.get("clockwise", True), law)
    elif kind == "line":
        path = line(*t["points"], t["duration"], law) if len(t["points"]) == 2 else _bad(
            "a line task needs exactly two points")
    elif kind == "polygon":
        path = polygon(t["points"], t["duration"], law)
    else:  # waypoints or joint
        path = waypoints(t["points"], t["durations"], law)
    base = _base(t["base"], path.duration, sim.control_period) if "base" in t else None
    orientation = t.get("orientation", "hold")
    if orientation not in ("hold", "free"):
        raise CaseFileError(f"task orientation '{orientation}' must be 'hold' or 'free'")
    seed = np.asarray(t["seed"], float) if "seed" in t else None
    return Task(path, hold_orientation=orientation == "hold", seed=seed, base=base,
                joint_space=kind == "joint", min_singular_value=t.get("min_singular_value", 1e-3))


def _base(b: dict, duration: float, step: float):
    """The prescribed base motion of a case file's [task.base], sampled every ``step`` s."""
    return base_motion(waypoints(b["points"], b["durations"]), time_grid(duration, step),
                       b.get("L0", 0.4), b.get("theta0", 0.0))


def _bad(message: str):
    raise CaseFileError(message)
