"""Case files (TOML): any robot, any task, the constraints, the controller and the search.

The keys and their types come from the settings themselves: ``[robot]`` from
:func:`robot.load_robot`'s keywords, ``[controller]`` from :class:`sdre.ControllerSpec`,
``[simulation]`` from :class:`simulate.SimSettings`, ``[search]`` from
:class:`dlcc.SearchSettings`, ``[task]`` and ``[constraints]`` from the sections below. Every
value is checked against its type (numbers finite, list lengths, array elements) before
anything runs, and every problem names the file, the key and the fix. See
``examples/cases/ur5_line.toml`` for one commented example of every field.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from ..capacity.dlcc import Case, SearchSettings
from ..control.sdre import ControllerSpec
from ..control.weights import ORIENTATION_TOLERANCE
from ..errors import CaseFileError, DlccError
from ..model.payload import Payload, Shape
from ..model.robot import load_robot
from ..options import Mismatch, UnknownKey, conform, fields_of, parameters_of
from ..sim.simulate import SimSettings, check_memory
from ..task.base import base_motion
from ..task.ik import Redundancy, Task, desired_trajectory
from ..task.trajectory import (
    SplinePath,
    TimingName,
    line,
    polygon,
    square,
    time_grid,
    timing_law,
    waypoints,
)

TaskKind = Literal["line", "polygon", "waypoints", "square", "joint"]
CARTESIAN = ("orientation", "orientation_tolerance", "seed", "min_singular_value", "relative",
             "redundancy")
# The end pose is held this long (s) after the path: a run ends settled, so no DLCC exceeds what
# the arm holds at rest there (models/urdf/README.md). Five time constants of a 10 rad/s mode.
DEFAULT_HOLD = 0.5
TASK_KEYS = {  # besides kind, timing, hold and base: the keys each kind of task reads
    "line": ("points", "duration", *CARTESIAN), "polygon": ("points", "duration", *CARTESIAN),
    "waypoints": ("points", "durations", *CARTESIAN), "joint": ("points", "durations"),
    "square": ("upper_left", "side", "duration", "clockwise", *CARTESIAN)}


@dataclass(frozen=True)
class BaseSection:
    """``[task.base]``: a prescribed wheeled base (see examples/cases/mobile_square.toml).

    Attributes:
        points: the path of the base's point F, [x, y] waypoints (m).
        durations: the time of each segment between the points (s).
        L0: the distance from F back to the driving-wheel axle (m, eq. 31).
        theta0: the initial heading (rad).
    """

    points: list[list[float]]
    durations: list[float]
    L0: float
    theta0: float = 0.0


@dataclass(frozen=True)
class TaskSection:
    """``[task]``: what the payload frame does (see examples/cases/ur5_line.toml).

    Attributes:
        kind: ``line`` (start and end), ``polygon`` (its corners and back to the first, each
            side rest to rest in a time proportional to its length), ``waypoints`` (a segment
            time each), ``square`` (``upper_left``, ``side``, in the horizontal plane) or
            ``joint`` (joint-space points).
        points: the positions (m; a joint task: joint values, rad or m) the motion goes through.
        duration: the total time of a line, polygon or square (s).
        durations: the time of each segment of a waypoints or joint task (s).
        timing: the time law along the path: ``quintic`` (rest to rest, smooth), ``trapezoid``,
            or ``spline`` (joint tasks: one quintic spline through the points, at rest at both
            ends).
        orientation: ``hold`` keeps the start orientation; ``free`` tracks the position only.
        seed: joint values near the first pose: they pick the inverse-kinematics branch.
        upper_left: a square's upper-left corner [x, y] (m).
        side: a square's side length (m).
        clockwise: a square's direction.
        min_singular_value: paths closer than this to a singularity (smallest singular value
            of the task Jacobian) are refused; 0 turns the guard off.
        base: a prescribed wheeled base (``[task.base]``).
        orientation_tolerance: a held orientation's tolerance (rad) in Bryson's weights.
        relative: ``points`` (or a square's ``upper_left``) are offsets (m) from the payload
            frame's position at ``seed`` (which it then needs).
        hold: the end pose held at rest after the path (s), every constraint still applied.
        redundancy: how an arm with more joints than task coordinates chooses its self-motion:
            ``posture`` (minimum-norm joint acceleration for the task plus a null-space pull back
            to the first pose) or ``least_acceleration`` (the null-space motion only damped; the
            posture may drift); task.ik.REDUNDANCY_RULES.
    """

    kind: TaskKind
    points: list[list[float]] | None = None
    duration: float | None = None
    durations: list[float] | None = None
    timing: TimingName = "quintic"
    orientation: Literal["hold", "free"] = "hold"
    seed: list[float] | None = None
    upper_left: tuple[float, float] | None = None
    side: float = 1.0
    clockwise: bool = True
    min_singular_value: float | None = None
    base: BaseSection | None = None
    orientation_tolerance: float = ORIENTATION_TOLERANCE
    relative: bool = False
    hold: float = DEFAULT_HOLD
    redundancy: Redundancy = "posture"


@dataclass(frozen=True)
class ConstraintsSection:
    """``[constraints]``: what the payload is carried within.

    Attributes:
        delta: the allowed tracking error of the payload frame's position (m, eq. 24).
        contacts: floor-contact frames of a wheeled base: they add the ZMP constraint
            (eqs. 25-27).
        delta_angle: an optional bound on the frame's orientation error (rad).
    """

    delta: float
    contacts: tuple[str, ...] = ()
    delta_angle: float | None = None


@dataclass(frozen=True)
class SearchSection(SearchSettings):
    """``[search]``: the search settings.

    Attributes:
        payload_com: the older spelling of ``[payload] com``.
    """

    payload_com: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class PayloadSection:
    """``[payload]``: where the payload sits and its size (the search varies its mass).

    Attributes:
        mass: the mass (kg) at which ``inertia`` is given (it scales with the searched mass).
        com: its centre of mass in the payload frame (m).
        inertia: its inertia about the centre of mass (kg m^2): 3x3, or the 6 entries ixx ixy
            ixz iyy iyz izz.
        shape: ``point``, or a uniform solid: ``box`` (``size``), ``cylinder`` (``radius``,
            ``length`` along z) or ``sphere`` (``radius``).
        size: a box's edge lengths along x, y, z (m).
        radius: a cylinder's or a sphere's radius (m).
        length: a cylinder's length along the payload frame's z (m).
    """

    mass: float | None = None
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: list[float] | list[list[float]] | None = None
    shape: Shape = "point"
    size: tuple[float, float, float] | None = None
    radius: float | None = None
    length: float | None = None


@dataclass(frozen=True)
class DutySection:
    """``[duty]``: the cycle over which the thermal constraint takes the RMS torque.

    Attributes:
        dwell: the rest after the motion, at zero torque, before it repeats (s).
    """

    dwell: float = 0.0


ROBOT_KEYS = {"urdf": str, **parameters_of(load_robot)}
SECTIONS = {"robot": ROBOT_KEYS, "task": TaskSection, "controller": ControllerSpec,
            "constraints": ConstraintsSection, "simulation": SimSettings, "search": SearchSection,
            "payload": PayloadSection, "duty": DutySection}
REQUIRED = {"robot": ("urdf",), "task": ("kind",), "constraints": ("delta",)}


def keys_of(section: str) -> dict:
    """{key: type} of a case-file section."""
    spec = SECTIONS[section]
    return spec if isinstance(spec, dict) else fields_of(spec)


@dataclass(frozen=True)
class CaseFile:
    """A parsed case file: the problem, the search settings and the checked data."""

    case: Case
    search: SearchSettings
    source: dict

    @property
    def tol(self) -> float:
        return self.search.tol

    @property
    def max_mass(self) -> float:
        return self.search.max_mass


def load_toml(path: str | Path) -> dict:
    """The raw, checked contents of a case file."""
    path = Path(path)
    return checked(read_toml(path, "case file"), path)


def read_toml(path: Path, what: str) -> dict:
    """A TOML file's contents; a missing, unreadable or invalid file is a CaseFileError."""
    if not path.exists():
        raise CaseFileError(f"{what} '{path}' not found")
    if not path.is_file():
        raise CaseFileError(f"{what} '{path}' is a folder, not a file")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8-sig"))  # a BOM is not TOML
    except (OSError, UnicodeDecodeError) as exc:
        raise CaseFileError(f"cannot read the {what} '{path}': {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise CaseFileError(f"{path}: not valid TOML: {exc}") from None


def read(path: str | Path, overrides: dict | None = None) -> CaseFile:
    """Read a case file; ``overrides`` (same layout) win over the file."""
    path = Path(path)
    data = read_toml(path, "case file")
    for section, values in (overrides or {}).items():
        data.setdefault(section, {}).update(values)
    return build(checked(data, path), path.parent, path)


def checked(data: dict, source) -> dict:
    """``data`` with every key known, every required key given and every value of its type."""
    out = {}
    for section, values in data.items():
        if section == "name":
            out["name"] = _conform(values, str, "name", source)
            continue
        if section not in SECTIONS:
            raise CaseFileError(f"{source}: unknown key '{section}'; valid keys here: name, "
                                f"{', '.join(SECTIONS)}")
        if not isinstance(values, dict):
            raise CaseFileError(f"{source}: '{section}' must be a table ([{section}])")
        out[section] = _section(values, keys_of(section), section, source)
    for section, keys in REQUIRED.items():
        for key in keys:
            if key not in out.get(section, {}):
                raise CaseFileError(f"{source}: [{section}] needs '{key}'")
    return out


def _section(values: dict, keys: dict, where: str, source) -> dict:
    out = {}
    for key, value in values.items():
        if key not in keys:
            raise CaseFileError(f"{source}: unknown key '{where}.{key}'; valid keys here: "
                                f"{', '.join(keys)}")
        out[key] = _conform(value, keys[key], f"{where}.{key}", source)
    return out


def _conform(value, hint, key: str, source):
    try:
        return conform(value, hint)
    except Mismatch as exc:
        at = f"{key}{exc.path}" if exc.path.startswith("[") else (
            f"{key}.{exc.path}" if exc.path else key)
        if isinstance(exc, UnknownKey) and exc.value is None:
            raise CaseFileError(f"{source}: [{at.rsplit('.', 1)[0]}] needs '{exc.expected}'") \
                from None
        if isinstance(exc, UnknownKey):
            raise CaseFileError(f"{source}: unknown key '{at}'; valid keys here: "
                                f"{exc.expected}") from None
        raise CaseFileError(f"{source}: '{at}' must be {exc.expected}, got {exc.value!r}; fix "
                            "that value") from None


class _Where:
    """Prefixes errors raised while one section is built with the file and the section."""

    def __init__(self, source, section: str):
        self.source, self.section = source, section

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if exc is not None and isinstance(exc, DlccError) and not isinstance(exc, CaseFileError):
            raise CaseFileError(f"{self.source}: [{self.section}] {exc}") from exc
        return False


def urdf_file(urdf: str, folder: Path) -> Path | None:
    """The file a case's ``robot.urdf`` names, relative to the case file's ``folder`` (None for a
    shipped model's or an example-robot-data name, or a URDF string)."""
    if urdf.lstrip().startswith("<"):
        return None
    path = Path(urdf)
    named_file = path.suffix or len(path.parts) > 1 or path.is_absolute()
    candidate = path if path.is_absolute() else Path(folder) / path
    return candidate if named_file or candidate.is_file() else None


def robot_from(data: dict, folder: Path, source=None):
    """The robot of checked case-file data (file paths relative to ``folder``)."""
    r = dict(data["robot"])
    urdf = r.pop("urdf")
    path = urdf_file(urdf, folder)
    if path is not None:
        urdf = str(path)
    if "package_dirs" in r:
        r["package_dirs"] = [Path(folder) / d for d in r["package_dirs"]]
    with _Where(source or folder, "robot"):
        return load_robot(urdf, **r)


MOTIONS: dict = {}  # recent (robot, settings, desired motion, base) by what determines them
MOTIONS_KEPT = 4


def motion(data: dict, folder: Path, source=None):
    """(robot, simulation settings, task section, desired motion, base motion) of checked
    case-file data. The last few are kept, keyed by the robot, task and simulation sections and
    the robot file's size and time, so the points of a study that differ only in the controller,
    the constraints or the payload solve their motion once."""
    source = source or folder
    urdf = urdf_file(str(data["robot"]["urdf"]), Path(folder))
    stamp = (urdf.stat().st_size, urdf.stat().st_mtime_ns) if urdf is not None and urdf.is_file() \
        else None
    key = json.dumps([data["robot"], data["task"], data.get("simulation", {}), str(folder), stamp],
                     sort_keys=True, default=str)
    found = MOTIONS.get(key)
    if found is None:
        found = MOTIONS[key] = _motion(data, folder, source)
        while len(MOTIONS) > MOTIONS_KEPT:
            MOTIONS.pop(next(iter(MOTIONS)))
    return found


def _motion(data: dict, folder: Path, source):
    robot = robot_from(data, folder, source)
    with _Where(source, "simulation"):
        sim = SimSettings(**data.get("simulation", {}))
    spec_data = TaskSection(**{**data["task"], "base": None})
    base_data = BaseSection(**data["task"]["base"]) if "base" in data["task"] else None
    with _Where(source, "task"):
        if spec_data.relative:
            _unused_keys(spec_data, source)  # relative applies to this kind
            spec_data = absolute(spec_data, base_data, robot, source)
        path = _path(spec_data, source)
        _unused_keys(spec_data, source)
        check_memory(robot, path.duration + spec_data.hold, sim)
        task = _task(spec_data, base_data, path, robot, sim, source)
        desired = desired_trajectory(robot, task, time_grid(task.duration, sim.control_period))
        base = _base(base_data, task.duration, sim.dt / 2, task.hold) if task.base else None
    return robot, sim, spec_data, desired, base


def build(data: dict, folder: Path, source=None) -> CaseFile:
    """Turn checked case-file data into a :class:`Case` (paths relative to ``folder``)."""
    source = source or folder
    robot, sim, spec_data, desired, base = motion(data, folder, source)
    with _Where(source, "controller"):
        spec = ControllerSpec(**data.get("controller", {}))
    with _Where(source, "search"):
        search = SearchSection(**data.get("search", {}))
    with _Where(source, "payload"):
        payload = _payload(data.get("payload", {}), search.payload_com, source)
    constraints = ConstraintsSection(**data["constraints"])
    duty = DutySection(**data.get("duty", {}))
    with _Where(source, "constraints"):
        case = Case(robot, desired, constraints.delta, spec, sim, base, constraints.contacts,
                    payload, data.get("name", "case"), duty.dwell,
                    orientation_tolerance=spec_data.orientation_tolerance,
                    delta_angle=constraints.delta_angle)
    return CaseFile(case, SearchSettings(search.tol, search.max_mass, search.max_simulations,
                                         search.sensitivities),
                    data)


def _payload(table: dict, old_com, source) -> Payload:
    """The payload's shape from [payload] (and the older search.payload_com)."""
    if old_com is not None and "com" in table:
        raise CaseFileError(f"{source}: give the payload's centre of mass once: [payload] com "
                            "(search.payload_com is its older spelling)")
    p = PayloadSection(**table)
    if p.inertia is not None and p.mass is None:
        raise CaseFileError(f"{source}: [payload] inertia needs the mass it belongs to "
                            "([payload] mass, kg): it scales with the searched mass")
    return Payload(p.mass if p.mass is not None else 1.0, old_com or p.com, p.inertia, p.shape,
                   p.size, p.radius, p.length)


def _path(t: TaskSection, source):
    """The task's path (Cartesian or joint), with the keys its kind needs."""

    def need(*keys):
        for key in keys:
            if getattr(t, key) is None:
                raise CaseFileError(f"{source}: a '{t.kind}' task needs task.{key}")

    if t.timing == "spline" and t.kind != "joint":
        raise CaseFileError(f"{source}: task.timing = 'spline' is for joint tasks (kind = "
                            f"'joint'), not '{t.kind}'; use quintic or trapezoid")
    law = None if t.timing == "spline" else timing_law(t.timing)
    if t.kind == "square":
        need("upper_left", "duration")
        return square(t.upper_left, t.side, t.duration, t.clockwise, law)
    need("points")
    lengths = {len(p) for p in t.points}
    if len(lengths) != 1:
        raise CaseFileError(f"{source}: task.points must all have the same number of coordinates, "
                            f"got {sorted(lengths)}")
    if t.kind == "line":
        need("duration")
        if len(t.points) != 2:
            raise CaseFileError(f"{source}: a line task needs exactly two task.points, got "
                                f"{len(t.points)}")
        return line(*t.points, t.duration, law)
    if t.kind == "polygon":
        need("duration")
        return polygon(t.points, t.duration, law)
    need("durations")
    if t.timing == "spline":  # one quintic spline through the joint points (dlcc optimize writes it)
        return SplinePath(t.points, t.durations)
    return waypoints(t.points, t.durations, law)


def start_position(robot, seed, base: BaseSection | None = None) -> np.ndarray:
    """The payload frame's world position (m) at the controlled joints' ``seed``, with a
    prescribed base at its first pose."""
    q = robot.configuration(np.asarray(seed, float))
    if base is not None and len(robot.prescribed):
        start = [*base.points[0][:2], base.theta0]
        for name, value in zip(robot.prescribed, start):
            q[robot.model.idx_qs[robot.model.getJointId(name)]] = value
    return robot.frame_pose(q).translation.copy()


def absolute(t: TaskSection, b: BaseSection | None, robot, source) -> TaskSection:
    """A relative task (``task.relative = true``) with its ``points`` or ``upper_left`` made
    absolute: offsets from the payload frame's position at ``task.seed``."""
    if t.seed is None:
        raise CaseFileError(f"{source}: task.relative = true needs task.seed: the joint values "
                            "where the offsets start (one per controlled joint: "
                            f"{', '.join(robot.controlled)}; `dlcc info` prints the frame's pose "
                            "at --q)")
    if len(t.seed) != len(robot.controlled):
        raise CaseFileError(f"{source}: task.seed has {len(t.seed)} values; give one per "
                            f"controlled joint ({len(robot.controlled)}: "
                            f"{', '.join(robot.controlled)})")
    start = start_position(robot, t.seed, b)
    if t.kind == "square":
        if t.upper_left is None:
            return t
        return dataclasses.replace(t, upper_left=tuple(float(x) for x in np.add(
            t.upper_left, start[:2])))
    if t.points is None:
        return t
    dims = {len(p) for p in t.points}
    if not dims <= {2, 3}:
        raise CaseFileError(f"{source}: relative task.points are offsets of 2 (x, y) or 3 "
                            f"(x, y, z) coordinates, got {sorted(dims)}")
    return dataclasses.replace(t, points=[[float(x) for x in np.add(p, start[:len(p)])]
                                          for p in t.points])


def _unused_keys(t: TaskSection, source) -> None:
    """A task key its kind does not read is an error (it would be silently ignored)."""
    for f in dataclasses.fields(t):
        if getattr(t, f.name) != f.default and f.name not in (*TASK_KEYS[t.kind], "kind",
                                                               "timing", "hold", "base"):
            raise CaseFileError(f"{source}: task.{f.name} does not apply to a '{t.kind}' task "
                                f"(it reads {', '.join(TASK_KEYS[t.kind])}); remove it")


def _task(t: TaskSection, b: BaseSection | None, path, robot, sim: SimSettings, source) -> Task:
    base = _base(b, path.duration + t.hold, sim.control_period, t.hold) if b is not None else None
    seed = None
    if t.seed is not None:
        if len(t.seed) != len(robot.controlled):
            raise CaseFileError(f"{source}: task.seed has {len(t.seed)} values; give one per "
                                f"controlled joint ({len(robot.controlled)}: "
                                f"{', '.join(robot.controlled)})")
        seed = np.asarray(t.seed, float)
    extra = {} if t.min_singular_value is None else {"min_singular_value": t.min_singular_value}
    return Task(path, hold_orientation=t.orientation == "hold", seed=seed, base=base,
                joint_space=t.kind == "joint", hold=t.hold, redundancy=t.redundancy, **extra)


def _base(b: BaseSection, duration: float, step: float, hold: float):
    """The prescribed base motion of a case file's [task.base], sampled every ``step`` s over
    ``duration`` s (its path, then ``hold`` s at rest)."""
    return base_motion(waypoints(b.points, b.durations), time_grid(duration, step), b.L0, b.theta0,
                       hold)
