"""Building checked case-file data into the problem: the robot, the desired motion (a few kept
for a study's points), the controller, payload, constraints and search settings, every problem
a CaseFileError naming the file and the section (:func:`build`); :func:`check` for everything
short of solving the motion."""

from __future__ import annotations

import dataclasses
import json
import resource
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..capacity.case import Case, SearchSettings
from ..control.sdre import ControllerSpec
from ..errors import CaseFileError, DlccError, WorkTooLarge, brief
from ..model.payload import Payload
from ..model.robot import load_robot
from ..model.urdf import is_text as urdf_text
from ..sim.simulate import SimSettings, check_memory, memory_estimate
from ..sim.step import chosen_step
from ..task.base import base_motion
from ..task.ik import Task, desired_trajectory
from ..task.profile import SpeedProfile
from ..task.trajectory import (
    SplinePath,
    line,
    polygon,
    square,
    time_grid,
    timing_law,
    waypoints,
)
from .case_schema import (
    READ_BY,
    TASK_KEYS,
    BaseSection,
    ConstraintsSection,
    DutySection,
    PayloadSection,
    SearchSection,
    TaskSection,
)

# Integration steps a search may take (steps of one run x search.max_simulations) unless
# search.long (``--long``) says the work is meant: 1e7 is about 1.5 h at 0.5 ms a step.
WORK_BUDGET = 1e7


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


def refuse_unread_controller_keys(case_file: CaseFile, source, flags: dict | None = None) -> None:
    """A controller key (or its flag) set away from its default where the case's own controller
    does not read it is an error: it would do nothing (a key at its default, as
    examples/cases/ur5_line.toml lists them, changes nothing either way; the analyses that swap
    controllers, ``dlcc compare``, read them)."""
    spec, given = case_file.case.controller, case_file.source.get("controller", {})
    defaults = ControllerSpec()
    for key, (reads, who) in READ_BY.items():
        if key in given and given[key] != getattr(defaults, key) and not reads(spec):
            flag = (flags or {}).get(f"controller.{key}")
            what = f"{flag} {brief(given[key])}" if flag else f"{source}: controller.{key}"
            raise CaseFileError(f"{what} is read only by {who}; this case runs kind = "
                                f"\"{spec.kind}\", which would ignore it: remove it or change "
                                "the controller")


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
    if urdf_text(urdf, folder):
        return None
    path = Path(urdf)
    named_file = path.suffix or len(path.parts) > 1 or path.is_absolute()
    candidate = path if path.is_absolute() else Path(folder) / path
    return candidate if named_file or candidate.is_file() else None


def robot_from(data: dict, folder: Path, source=None):
    """The robot of checked case-file data (file paths relative to ``folder``)."""
    r = dict(data["robot"])
    urdf = r.pop("urdf")
    if not urdf.strip():
        raise CaseFileError(f"{source or folder}: robot.urdf is empty; give a URDF path, a URDF "
                            "string, a models/urdf name or an example-robot-data name")
    path = urdf_file(urdf, folder)
    if path is not None:
        urdf = str(path)
    if "package_dirs" in r:
        r["package_dirs"] = [Path(folder) / d for d in r["package_dirs"]]
    with _Where(source or folder, "robot"):
        robot = load_robot(urdf, **r)
    check_torques(robot.motors, source or folder)
    return robot


TORQUE_FLOOR = 1e-6  # N m: a motor weaker than a micronewton metre holds nothing (Bryson's R,
# 1/torque^2, overflows near 1e-154)


def check_torques(motors, source) -> None:
    """Refuse a motor whose largest torque (peak, or stall intercept) is below TORQUE_FLOOR."""
    for name, (peak, intercept, _) in zip(motors.names, motors.lines):
        if min(peak, intercept) < TORQUE_FLOOR:
            raise CaseFileError(f"{source}: the motor of joint '{name}' gives at most "
                                f"{min(peak, intercept):.3g} N m, below {TORQUE_FLOOR:g} N m: no "
                                "arm is held by it; give its torque in N m ([robot.motors] or "
                                "the URDF's <limit effort=>)")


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
    robot, sim, spec_data, base_data, task = _task_parts(data, folder, source)
    with _Where(source, "task"):
        desired = desired_trajectory(robot, task, time_grid(task.duration, sim.control_period))
        base = _base(base_data, task.duration, sim.dt / 2, task.hold) if task.base else None
    return robot, sim, spec_data, desired, base


def task_of(data: dict, folder: Path, source=None):
    """(robot, :class:`ik.Task`) of checked case-file data: the path with its timing law, as
    :func:`build` solves it."""
    source = source or folder
    robot = motion(data, folder, source)[0]
    return robot, _task_parts(data, folder, source, robot)[4]


def _task_parts(data: dict, folder: Path, source, robot=None):
    """(robot, simulation settings, task section, base section, task) of checked data: all
    that the desired motion is solved from."""
    if robot is None:
        robot = robot_from(data, folder, source)
    with _Where(source, "simulation"):
        sim = sim_settings(data.get("simulation", {}), robot)
    spec_data = TaskSection(**{**data["task"], "base": None})
    base_data = BaseSection(**data["task"]["base"]) if "base" in data["task"] else None
    with _Where(source, "task"):
        if spec_data.relative:
            _unused_keys(spec_data, source)  # relative applies to this kind
            spec_data = absolute(spec_data, base_data, robot, source)
        check_times(spec_data, base_data, sim, source)
        path = _path(spec_data, source)
        _unused_keys(spec_data, source)
        check_memory(robot, path.duration + spec_data.hold, sim)
        check_room(robot, path.duration + spec_data.hold, sim)
        check_work(path.duration + spec_data.hold, sim, data.get("search", {}), source)
        task = _task(spec_data, base_data, path, robot, sim, source)
    return robot, sim, spec_data, base_data, task


def sim_settings(values: dict, robot) -> SimSettings:
    """The ``[simulation]`` section's settings; without ``dt``, the step
    :func:`step.chosen_step` chooses for ``robot`` at its control period, with its reason."""
    if "dt" in values:
        return SimSettings(**values)
    period = values.get("control_period", SimSettings.control_period)
    step = chosen_step(robot, period, SimSettings.dt)
    return SimSettings(**values, dt=step.dt, dt_why=step.why())


def check(data: dict, folder: Path, source=None, memo: dict | None = None) -> None:
    """Everything :func:`build` checks short of solving the desired motion (the pose solves and
    the bounds and runs that follow): a study checks every point with it before its first
    simulation. ``memo``: a dict kept across calls, so that each group of sections is checked,
    and each robot loaded, once per distinct content."""
    source = source or folder

    def once(sections: tuple, make):
        if memo is None:
            return make()
        key = (sections, *(json_text(data.get(s), memo) for s in sections))
        if key not in memo:
            memo[key] = make()
        return memo[key]

    robot = once(("robot",), lambda: robot_from(data, folder, source))
    once(("robot", "task", "simulation"), lambda: _task_parts(data, folder, source, robot)[1:])
    refuse_idle_settings(data, _settings(data, source, once)[0], robot, source)


def json_text(value, memo: dict) -> str:
    """``value`` as sorted JSON, made once per object while ``memo`` holds it (the sections a
    study's points share are the same objects)."""
    found = memo.get(id(value))
    if found is None or found[0] is not value:
        found = memo[id(value)] = (value, json.dumps(value, sort_keys=True, default=str))
    return found[1]


def build(data: dict, folder: Path, source=None) -> CaseFile:
    """Turn checked case-file data into a :class:`Case` (paths relative to ``folder``)."""
    source = source or folder
    robot, sim, spec_data, desired, base = motion(data, folder, source)
    spec, search, payload, constraints, duty = _settings(data, source)
    refuse_idle_settings(data, spec, robot, source)
    with _Where(source, "constraints"):
        case = Case(robot, desired, constraints.delta, spec, sim, base, constraints.contacts,
                    payload, data.get("name", "case"), duty.dwell,
                    orientation_tolerance=spec_data.orientation_tolerance,
                    delta_angle=constraints.delta_angle)
    return CaseFile(case, SearchSettings(search.tol, search.max_mass, search.max_simulations,
                                         search.sensitivities),
                    data)


def check_moves(case: Case, source) -> None:
    """Refuse a case whose desired motion never moves where its duration is scaled (`dlcc
    pareto`, shortest duration): standing still takes any time, so there is no curve."""
    if not np.any(case.desired.v):
        raise CaseFileError(f"{source}: the task's path does not move (its points are one pose), "
                            "so its payload does not depend on its duration: give task.points "
                            "that differ, or use dlcc run")


def refuse_idle_settings(data: dict, spec: ControllerSpec, robot, source) -> None:
    """A payload error the controller does not know of, or a dwell where no motor has a rated
    torque, is an error: either would do nothing."""
    if data.get("controller", {}).get("payload_error", 0.0) and not spec.knows_payload:
        raise CaseFileError(f"{source}: controller.payload_error is the error of the payload "
                            "the controller knows; with knows_payload = false it does nothing: "
                            "remove one of them")
    if data.get("duty", {}).get("dwell", 0.0) > 0 and not np.isfinite(
            robot.motors.rated_torque).any():
        raise CaseFileError(f"{source}: [duty] dwell is the rest in the duty cycle of the thermal "
                            "constraint, which only joints with a rated_torque have; no motor "
                            "has one, so it does nothing: give [robot.motors.<joint>] "
                            "rated_torque, or remove dwell")


def _settings(data: dict, source, once=lambda sections, make: make()):
    """The controller, search, payload, constraints and duty sections of checked data, built
    (``once(sections, make)``: how each group is made, e.g. remembered by :func:`check`)."""

    def controller():
        with _Where(source, "controller"):
            return ControllerSpec(**data.get("controller", {}))

    def search():
        with _Where(source, "search"):
            return SearchSection(**data.get("search", {}))

    def payload():
        with _Where(source, "payload"):
            return _payload(data.get("payload", {}), settings.payload_com, source)

    settings = once(("search",), search)
    return (once(("controller",), controller), settings, once(("search", "payload"), payload),
            once(("constraints",), lambda: _constraints(data["constraints"], source)),
            once(("duty",), lambda: DutySection(**data.get("duty", {}))))


ERROR_FLOOR = 1e-6  # m and rad: no arm tracks a path closer than a micrometre (a microradian)


def _constraints(table: dict, source) -> ConstraintsSection:
    """The ``[constraints]`` section, its positive bounds no finer than ERROR_FLOOR (Bryson's Q,
    1/delta^2, overflows near 1e-154 m)."""
    c = ConstraintsSection(**table)
    for key, value, unit in (("delta", c.delta, "m"), ("delta_angle", c.delta_angle, "rad")):
        if value is not None and 0 < value < ERROR_FLOOR:
            raise CaseFileError(f"{source}: constraints.{key} = {value:g} {unit} is below "
                                f"{ERROR_FLOOR:g} {unit}, finer than any arm tracks; give the "
                                f"allowed tracking error in {unit}")
    return c


def _payload(table: dict, old_com, source) -> Payload:
    """The payload's shape from [payload] (and the older search.payload_com)."""
    if old_com is not None and "com" in table:
        raise CaseFileError(f"{source}: give the payload's centre of mass once: [payload] com "
                            "(search.payload_com is its older spelling)")
    p = PayloadSection(**table)
    if p.inertia is not None and p.mass is None:
        raise CaseFileError(f"{source}: [payload] inertia needs the mass it belongs to "
                            "([payload] mass, kg): it scales with the searched mass")
    if p.mass is not None and p.inertia is None:
        raise CaseFileError(f"{source}: [payload] mass says at which mass the given inertia "
                            "holds; without an inertia it does nothing (the search finds the "
                            "mass): remove it, or give [payload] inertia")
    return Payload(p.mass if p.mass is not None else 1.0, old_com or p.com, p.inertia, p.shape,
                   p.size, p.radius, p.length)


ROOM_FACTOR = 2  # the run's arrays and the desired motion's, about as large


def check_room(robot, duration: float, sim: SimSettings) -> None:
    """Refuse, before anything is allocated, a task whose arrays (ROOM_FACTOR x the run's
    :func:`memory_estimate`) do not fit in the address space this process may still take
    (``ulimit -v``) or in the memory the machine has free (MemAvailable and free swap)."""
    need = ROOM_FACTOR * memory_estimate(robot, duration, sim)
    for room, what, fix in _rooms():
        if need > room:
            raise WorkTooLarge(
                f"a {duration:g} s task at a {sim.control_period * 1e3:g} ms control "
                f"period needs about {need / 2**30:.3g} GiB, more than the {room / 2**30:.3g} GiB "
                f"{what}; {fix}, shorten the task, or lengthen simulation.control_period (and dt)")


def _rooms() -> list[tuple[float, str, str]]:
    """(bytes, what they are, how to get more) of the memory limits that apply now."""
    out = []
    limit = resource.getrlimit(resource.RLIMIT_AS)[0]
    if limit != resource.RLIM_INFINITY:
        used = _kib("/proc/self/status", "VmSize")
        out.append((limit - (used or 0), "of address space this process has left (ulimit -v)",
                    "raise the limit (ulimit -v)"))
    free = _kib("/proc/meminfo", "MemAvailable")
    if free is not None:
        out.append((free + (_kib("/proc/meminfo", "SwapFree") or 0), "of memory free on this "
                    "machine", "free memory (close other programs)"))
    return out


def _kib(path: str, key: str) -> float | None:
    """Bytes of ``key`` in a /proc file of "key: n kB" lines (None where there is none)."""
    try:
        for entry in Path(path).read_text().splitlines():
            if entry.startswith(f"{key}:"):
                return float(entry.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def check_work(duration: float, sim: SimSettings, search: dict, source) -> None:
    """A search of a ``duration`` s task takes at most the steps of a run times
    ``search.max_simulations``; past :data:`WORK_BUDGET` it needs ``search.long`` (``--long``)."""
    steps = duration / sim.dt
    runs = search.get("max_simulations", SearchSettings.max_simulations)
    if steps * runs > WORK_BUDGET and not search.get("long", False):
        raise CaseFileError(f"{source}: a {duration:g} s task at dt = {sim.dt * 1e3:g} ms is "
                            f"{steps:.3g} steps a run; a search of up to {runs} runs "
                            f"(search.max_simulations) is {steps * runs:.3g} steps, past the "
                            f"budget of {WORK_BUDGET:g} "
                            "(about 1.5 h at 0.5 ms a step): shorten the task, lengthen dt, "
                            "lower search.max_simulations, or set search.long = true (`long`) if the "
                            "work is meant")


def check_times(t: TaskSection, b: BaseSection | None, sim: SimSettings, source) -> None:
    """Refuse a positive segment time or hold shorter than one control period (a 5e-324 s
    segment vanishes into the sum of the others; the non-positive ones are refused where the
    path is built)."""
    times = [("task.duration", t.duration), ("task.hold", t.hold)]
    times += [(f"task.durations[{i}]", d) for i, d in enumerate(t.durations or [])]
    times += [(f"task.base.durations[{i}]", d) for i, d in enumerate(b.durations if b else [])]
    for key, value in times:
        if value is not None and 0 < value < sim.control_period:
            raise CaseFileError(f"{source}: {key} = {value:g} s is shorter than one control "
                                f"period ({sim.control_period:g} s, simulation.control_period): "
                                f"give at least {sim.control_period:g} s (a hold may be 0)")


def _path(t: TaskSection, source):
    """The task's path (Cartesian or joint), with the keys its kind needs."""

    def need(*keys):
        for key in keys:
            if getattr(t, key) is None:
                raise CaseFileError(f"{source}: a '{t.kind}' task needs task.{key}")

    if t.timing == "spline" and t.kind != "joint":
        raise CaseFileError(f"{source}: task.timing = 'spline' is for joint tasks (kind = "
                            f"'joint'), not '{t.kind}'; use quintic or trapezoid")
    if (t.timing == "profile") != (t.profile is not None):
        raise CaseFileError(f"{source}: task.timing = 'profile' and task.profile go together "
                            "(the profile lists [path fraction, speed] pairs); give both or "
                            "neither")
    law = None if t.timing == "spline" else (
        SpeedProfile.of(t.profile) if t.timing == "profile" else timing_law(t.timing))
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
                                                               "timing", "hold", "base",
                                                               "profile"):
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
