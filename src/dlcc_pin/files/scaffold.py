"""A ready, commented case file for any robot arm: what ``dlcc init ROBOT`` writes.

Every choice a new user would have to make is made here and written down beside its value:

* the payload frame, picked as ``dlcc info`` picks it;
* the joints that are locked: a gripper's (a mimic pair, or named like one), those that move no
  mass, those without motor data (a motorless base too: it stands still), and every moving joint
  off the chain from the root to the payload frame (another arm, a head, wheels);
* a seed pose well inside the joint ranges, far from singularities, where the motors hold the
  arm with torque to spare: of SEED_SAMPLES poses drawn inside the middle of every range, with
  the frame between 30 % and 85 % of the reach, the one with the largest product of its task
  Jacobian's smallest singular value (linear rows over the chain's length, angular rows as they
  are), the smallest joint's distance from its limits (over half its range) and the smallest
  share of a motor's torque left after holding the empty arm;
* a relative straight move from there: ``--move`` or, by default, MOVE_SHARE of the reach (within
  MOVE_RANGE) along the axis-aligned direction whose path stays farthest from singularities;
* its duration (``--duration``, default DURATION, lengthened until no joint needs more than
  SPEED_SHARE of its speed limit), the orientation held where the arm has six or more joints;
* a step that RK4 can integrate with the URDF's viscous friction;
* the motors of the catalogued robot it is (:func:`catalogue.recognized`), each table naming
  its datasheet, the sources above them.

What is not an arm is refused with its reason: a model with a free-flying base and further
limbs (legged robots, humanoids), one with two or more limbs besides the payload chain (hands,
multi-arm robots). A robot file without what a DLCC needs (links without ``<inertial>``, or no
joint with motor data) gives a case to fill in (:attr:`Scaffold.fill_in`): its joints without
motor data loaded with a STAND_IN motor rather than locked, each written as a commented
``[robot.motors.<joint>]`` table, the links named; it is checked against the schema only.
"""

from __future__ import annotations

import contextlib
import datetime
import os
import re
import unicodedata
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
import tomlkit

from ..atomic import kind_of, write_text
from ..capacity.rating import joint_ranges
from ..capacity.trial import run
from ..errors import (
    DlccError,
    InertiaError,
    OutputError,
    ResultExists,
    RobotFileError,
    TaskError,
)
from ..model import catalogue, xacros
from ..model import urdf as urdf_file
from ..model.lacks import Lacks
from ..model.motors import RK4_REAL_LIMIT, MotorSpec
from ..model.packages import Packages
from ..model.robot import Robot, load_robot
from ..model.survey import (
    chain_reach,
    limit_warnings,
    loadable,
    moving_joints,
    rated,
    rest_position,
    survey,
)
from ..sim.step import Step, chosen_step, neutral_inertia
from ..task.ik import Task, desired_trajectory
from ..task.trajectory import line, time_grid, waypoints
from . import case_build, case_schema
from .case_read import tomllib
from .case_schema import DEFAULT_HOLD

SEED_SAMPLES = 400
SEED_RANGE = 0.7  # seeds are drawn inside the middle 70 % of every joint range
DURATION = 1.5  # s
MOVE_SHARE, MOVE_RANGE = 0.2, (0.05, 0.3)  # m: a fifth of the reach, 5 to 30 cm
SPEED_SHARE = 0.5  # the task may use this share of a joint's speed limit; the rest is feedback's
DELTA = 0.01  # m: the tracking tolerance written (a pick-and-place centimetre)
LIMB_JOINTS = 3  # a branch with this many moving joints in a row is a limb (arm, leg, finger)
JOINT_MOVE_SHARE, JOINT_MOVE_MAX = 0.25, 0.5  # a joint move: this share of the range, rad at most
MIN_STEP = 1e-4  # s: the smallest RK4 step written; stiffer URDF damping is capped to it
CAP_SHARE = 0.5  # of the damping a MIN_STEP step follows alone: room for the arm's coupling and
# the feedback (tiago_no_hand's wrist at 0.99 of it diverged in the first 3 ms; at 0.5 it runs)
CONTROL_PERIOD = 1e-3
STAND_IN = MotorSpec("box", effort=1.0, velocity=1.0)  # N m, rad/s: loads a joint to fill in


class NotAnArm(DlccError):
    """The robot is not one fixed-base arm (a legged robot, a humanoid, a hand, ...)."""


@dataclass
class Scaffold:
    """What ``dlcc init`` chose, each with its reason, and the case file it writes."""

    robot: Robot | None = None
    name: str = ""
    name_why: str = ""  # why the name is not the robot's own
    urdf: str = ""  # the URDF as given (a name, a path)
    urdf_file: Path | None = None  # the URDF file read (absolute), None for a name
    reads: list = field(default_factory=list)  # the files read: the URDF, its meshes, includes
    locked: dict = field(default_factory=dict)  # joint -> (position, why)
    frame_why: str = ""
    seed: list = field(default_factory=list)
    seed_why: str = ""
    points: list = field(default_factory=list)
    move_why: str = ""
    kind: str = "line"
    duration: float = DURATION
    duration_why: str = ""
    orientation: str = "hold"
    orientation_why: str = ""
    dt: float = CONTROL_PERIOD
    dt_why: str = ""
    design: str = "continuous"  # the SDRE design (controller.design)
    design_why: str = ""
    joint_limits: dict = field(default_factory=dict)  # joint -> ((lo, hi), why)
    motors: dict = field(default_factory=dict)  # joint -> ({field: value}, why)
    inertia_check: str = "error"
    notes: list = field(default_factory=list)  # the robot's placeholder limits, said on top
    xacro_args: dict = field(default_factory=dict)  # the xacro's arguments, as given
    sheet: catalogue.RobotSheet | None = None  # the catalogued robot it is
    gaps: Lacks = field(default_factory=Lacks)  # what the robot file lacks
    stand_ins: list = field(default_factory=list)  # joints without motor data, to fill in
    loaded: object = None  # what is loaded: the source, or its URDF with stand-in inertials
    loaded_args: dict | None = None  # the xacro arguments to load it with

    @property
    def fill_in(self) -> list[str]:
        """What the case needs before it runs (empty: it runs as written)."""
        out = []
        if self.gaps.no_tag:
            out.append(f"add the <inertial> of {', '.join(self.gaps.no_tag)} to the robot file")
        if self.gaps.zero_mass:
            out.append(f"give the <inertial> of {', '.join(self.gaps.zero_mass)} its mass "
                       "(kg, above 0) in the robot file")
        if self.stand_ins:
            out.append(f"give [robot.motors.<joint>] for {', '.join(self.stand_ins)}")
        return out

    def options(self) -> dict:
        """The load_robot keywords of what was chosen (locks, assumed ranges, motor fields, the
        stand-ins of joints to fill in, the xacro's arguments)."""
        return {"locked_joints": {j: p for j, (p, _) in self.locked.items()},
                "joint_limits": {j: r for j, (r, _) in self.joint_limits.items()},
                "motors": {j: v for j, (v, _) in self.motors.items()}
                | dict.fromkeys(self.stand_ins, STAND_IN), "xacro_args": self.loaded_args}

    def said(self) -> list[str]:
        """What ``dlcc init`` prints besides the file: the catalogued robot it is."""
        return ([] if self.sheet is None else rated(self.sheet)) + (
            [f"  {n}" for n in self.notes] if self.fill_in else [])

    def text(self, command: str, path: Path) -> str:
        """The case file (TOML, written by tomlkit: no name can leave its string or comment),
        every chosen value with its reason; the URDF's path relative to ``path``'s folder."""
        doc = tomlkit.document()
        run = ([f"  dlcc run {path.name}"] if not self.fill_in else [
            "  dlcc run " + path.name + " once it is filled in: " + "; ".join(self.fill_in)])
        for said in [f"Written by `{command}` on {datetime.date.today()}. Run it with", *run,
                     "Every value was chosen by `dlcc init`; the comment beside it says why. Edit "
                     "any", "of them (examples/cases/ur5_line.toml documents every key).",
                     *(f"NOTE: {n}" for n in self.notes)]:
            doc.add(tomlkit.comment(_said(said)))
        doc.add(tomlkit.nl())
        doc.add("name", _why(self.name, self.name_why))
        doc.add(tomlkit.nl())
        doc.add("robot", self._robot(path))
        doc.add("task", self._task())
        doc.add("constraints", _table(delta=_why(DELTA, "m: the largest tracking error allowed "
                                                 "(eq. 24)")))
        if self.design != "continuous":
            doc.add("controller", _table(design=_why(self.design, self.design_why)))
        if self.dt != CONTROL_PERIOD:
            doc.add("simulation", _table(dt=_why(self.dt, f"s: {self.dt_why}"), control_period=_why(
                CONTROL_PERIOD, "s: 1 kHz control")))
        return tomlkit.dumps(doc)

    def _robot(self, path: Path):
        robot = _table(urdf=self._urdf(path))
        if self.xacro_args:
            robot.add("xacro_args", _inline({k: v for k, v in self.xacro_args.items()}))
        robot.add("payload_frame", _why(self.robot.payload_frame, self.frame_why))
        if self.gaps.no_tag:
            robot.add(tomlkit.comment(_said(
                f"TO FILL IN: the robot file has no <inertial> on {', '.join(self.gaps.no_tag)}; "
                "add each link's (mass in kg, centre of mass, inertia in kg m^2, from the maker "
                "or the CAD model) to it")))
        if self.gaps.zero_mass:
            robot.add(tomlkit.comment(_said(
                f"TO FILL IN: the robot file gives {', '.join(self.gaps.zero_mass)} a mass of 0; "
                "give each link's <inertial> its mass (kg, above 0), centre of mass and inertia "
                "(kg m^2) from the maker or the CAD model")))
        if self.inertia_check != "error":
            robot.add("inertia_check", _why(self.inertia_check, "the URDF has inertias no rigid "
                                            "body has (named in the warnings); kept"))
        robot.add("locked_joints", _inline({j: p for j, (p, _) in self.locked.items()}))
        for j, (p, why) in self.locked.items():
            robot.add(tomlkit.comment(_said(f"  {j} locked at {p:g}: {why}")))
        if self.joint_limits:
            robot.add("joint_limits", _inline({j: list(r) for j, (r, _) in
                                               self.joint_limits.items()}))
            for j, (_, why) in self.joint_limits.items():
                robot.add(tomlkit.comment(_said(f"  {j}: {why}")))
        robot.add(tomlkit.comment("motors: each joint's URDF <limit effort velocity> as a box "
                                  "envelope (effort: a peak torque) and"))
        robot.add(tomlkit.comment("its <dynamics> friction; give [robot.motors.<joint>] from the "
                                  "datasheet to override"))
        if self.sheet is not None:
            for said in [f"the motors below: {rated(self.sheet)[0]}", *_sources(self.sheet)]:
                robot.add(tomlkit.comment(_said(said)))
        if self.stand_ins:
            robot.add(tomlkit.comment(_said(
                f"TO FILL IN: no motor data in the robot file for {', '.join(self.stand_ins)}; "
                "remove the '#' of each table below and give the datasheet's values")))
        for joint in self.stand_ins:
            for said in (f"[robot.motors.{joint}]",
                         "effort = ...  # N m, the peak torque",
                         "velocity = ...  # rad/s, the speed limit",
                         "rated_torque = ...  # N m, the continuous torque (optional)"):
                robot.add(tomlkit.comment(_said(said)))
        if self.motors:
            motors = tomlkit.table(is_super_table=True)
            for joint, (values, why) in self.motors.items():
                motors.add(joint, _table(**{k: _plain(v) for k, v in values.items()}))
                motors[joint].comment(_said(why))
            robot.add("motors", motors)
        return robot

    def _urdf(self, path: Path) -> str:
        """The URDF as a case names it: a name as given, a file relative to ``path``'s folder
        (absolute where a bare relative name could be taken for a shipped model's)."""
        if self.urdf_file is None:
            return self.urdf
        relative = Path(os.path.relpath(self.urdf_file, Path(path).parent.resolve()))
        return str(relative if relative.suffix or len(relative.parts) > 1 else self.urdf_file)

    def _task(self):
        task = _table(kind=self.kind)
        if self.kind == "line":
            task.add("relative", _why(True, "points are offsets (m) from the frame's position at "
                                      "seed"))
            task.add("seed", _why(self.seed, self.seed_why))
            task.add("points", _why(self.points, self.move_why))
            task.add("duration", _why(self.duration, f"s: {self.duration_why}"))
            task.add("orientation", _why(self.orientation, self.orientation_why))
        else:
            task.add("points", _why(self.points, f"rad, from the seed pose: {self.seed_why}; "
                                    f"{self.move_why}"))
            task.add("durations", _why([self.duration], f"s: {self.duration_why}"))
        task.add("hold", _why(DEFAULT_HOLD, "s at rest at the end pose, every constraint applied "
                              "(the default)"))
        return task


def _plain(value):
    """``value`` as TOML takes it: Python floats (numpy's too) rounded to 12 digits, lists."""
    if isinstance(value, bool | str):
        return value
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return round(float(value), 12)


def _said(text: str) -> str:
    """``text`` fit for a TOML comment: every control character (a newline in a joint's name)
    written as its escape, so nothing leaves the comment."""
    return "".join(f"\\u{ord(c):04x}" if c != "\t" and unicodedata.category(c) in (
        "Cc", "Cs", "Zl", "Zp") else c for c in text)


def _why(value, why: str):
    """A TOML value with its reason beside it (two spaces, then the comment)."""
    item = tomlkit.item(_plain(value))
    if why:
        item.comment(_said(why))
        item.trivia.comment_ws = "  "
    return item


def _table(**values):
    table = tomlkit.table()
    for key, value in values.items():
        table.add(key, value if isinstance(value, tomlkit.items.Item) else _plain(value))
    return table


def _inline(values: dict):
    table = tomlkit.inline_table()
    for key, value in values.items():
        table.add(key, _plain(value))
    return table


def scaffold(source: str, *, frame: str | None = None, move=None, duration: float | None = None,
             orientation: str | None = None, name: str | None = None,
             xacro_args: dict | None = None, datasheet: str | None = None) -> Scaffold:
    """The case a new user would write for ``source`` (a URDF or xacro path, a models/urdf name
    or an example-robot-data name; ``xacro_args`` for a xacro), as the module docstring
    describes; with the motors of the catalogued robot it is (``datasheet``, a catalogue key,
    else recognized by its example-robot-data name). A robot file without the inertials or
    motor data a DLCC needs gives a case to fill in (:attr:`Scaffold.fill_in`). Raises NotAnArm,
    or the error loading the robot gives."""
    text, path, dirs = urdf_file.read_source(source, None, xacro_args)
    root = urdf_file.parse(text, path)
    out = Scaffold(xacro_args=dict(xacro_args or {}), sheet=catalogue.recognized(source,
                                                                                 datasheet))
    if out.sheet is not None:
        catalogue.fitted(out.sheet, moving_joints(root))
        out.motors = _datasheet_motors(out.sheet)
    out.loaded, out.gaps, given = loadable(source, root, {"xacro_args": xacro_args})
    out.loaded_args = given.get("xacro_args")
    out.stand_ins = _to_fill_in(root, out)
    out.locked, out.joint_limits = _locks(root, out), _assumed_ranges(root, out)
    out.urdf = str(source)
    out.robot, out.inertia_check = _load(frame, out)
    out.frame_why = "given" if frame else out.robot.source["payload_frame"]
    off_chain = _off_chain(out.robot, _free_flyer(source))
    if off_chain:
        out.locked |= off_chain
        out.stand_ins = [j for j in out.stand_ins if j not in off_chain]
        out.robot, out.inertia_check = _load(out.robot.payload_frame, out)
    out.name, out.name_why = _name(name or (str(source) if _is_name(source) else out.robot.name))
    if path is not None and not _is_name(source):
        out.urdf_file = path
        out.reads = [path, *urdf_file.mesh_files(root, path, dirs), *(xacros.included(
            path, xacro_args, Packages(dirs, near=path)) if xacros.is_xacro(path) else [])]
    if _friction_step(out):
        out.robot, _ = _load(out.robot.payload_frame, out, out.inertia_check)
    out.notes = out.gaps.notes() + limit_warnings(out.robot, placeholders=out.stand_ins,
                                                  mass_known=not out.gaps.no_dynamics)
    _task(out, move, duration, orientation)
    return out


def _datasheet_motors(sheet: catalogue.RobotSheet) -> dict:
    """{joint: ({field: value}, why)}: the catalogue's motors (peak torque as effort, speed
    limit as velocity, continuous torque as rated_torque), each naming its datasheet."""
    out = {}
    for joint, spec in sheet.motors().items():
        values = {k: getattr(spec, k) for k in SHEET_FIELDS if getattr(spec, k) is not None}
        if values:
            out[joint] = (values, f"datasheet {sheet.key} ({sheet.maker} {sheet.model}): "
                          f"{', '.join(values)}, sources above")
    return out


def _sources(sheet: catalogue.RobotSheet) -> list[str]:
    """The comment lines that give the source of each of the datasheet's motor fields."""
    return [f"  {k} ({SHEET_UNITS[k]}): {fact.source}" for k, name in SHEET_FIELDS.items()
            if (fact := getattr(sheet, name)) is not None]


SHEET_FIELDS = {"effort": "peak_torque_nm", "velocity": "speed_limit_rad_s",
                "rated_torque": "continuous_torque_nm"}  # a MotorSpec field: its catalogue fact
SHEET_UNITS = {"effort": "peak torque, N m", "velocity": "rad/s",
               "rated_torque": "continuous torque, N m"}


def _to_fill_in(root, plan: Scaffold) -> list[str]:
    """The joints without motor data a case must give motors for, when the robot file cannot
    give a case that runs (links without <inertial>, or no joint with motor data to move):
    loaded with a STAND_IN motor, written as a table to fill in. Otherwise none: such joints
    are locked."""
    found = survey(root, {"motors": plan.motors})
    bare = [n for n in found.bare if n not in found.base and n not in found.gripper_like]
    moving = [n for n in found.moving if n not in found.gripper_like and n not in found.base]
    return bare if plan.gaps.no_inertial or (bare and set(bare) >= set(moving)) else []


def _free_flyer(source: str) -> bool:
    import example_robot_data as erd

    loader = erd.ROBOTS.get(str(source))
    return bool(getattr(loader, "free_flyer", False))


def _is_name(source) -> bool:
    """A shipped or example-robot-data name (``ur5``), not a path or a URDF string."""
    text = str(source)
    return not Path(text).suffix and len(Path(text).parts) == 1 and not urdf_file.is_text(text)


def _name(wanted: str) -> tuple[str, str]:
    """(the case's name, why it differs from ``wanted``): ``wanted`` (a robot name as given,
    ``ur5``, or the URDF's robot name) if it is one folder name, else the nearest that is
    (accents dropped, other characters '_', no leading '.', '_' or '-', at most 100)."""
    plain = unicodedata.normalize("NFKD", wanted).encode("ascii", "ignore").decode()
    name = re.sub(r"[^A-Za-z0-9._-]", "_", plain).lstrip("._-")[:100].rstrip(".") or "robot"
    if name == wanted:
        return name, ""
    why = f"the robot's name {wanted!r} is not a folder name (1-100 letters, digits, '.', '_', '-')"
    warnings.warn(f"{why}; the case is named {name!r}", stacklevel=3)
    return name, why


def _locks(root, plan: Scaffold) -> dict:
    """{joint: (position, why)} of the joints a case locks before anything moves (not the
    plan's joints to fill in, nor those its datasheet gives motors)."""
    found = survey(root, {"motors": plan.motors | dict.fromkeys(plan.stand_ins)})
    joints = {j.get("name"): j for j in root.findall("joint")}
    out = {}
    for n, p in found.grippers.items():
        out[n] = (p, "a gripper joint (a mimic pair): the payload is held, the fingers still")
    for n, p in found.gripper_like.items():
        out.setdefault(n, (p, "named like a gripper joint: the payload is held, the gripper "
                              "still"))
    for n, p in found.massless.items():
        out.setdefault(n, (p, "moves no mass (no <inertial> beyond it)"))
    for n in found.bare:
        why = ("no motor data, and it carries every motorized joint (a base): it stands still"
               if n in found.base else "no motor data in the URDF (give [robot.motors."
               f"{n}] and remove it here to move it)")
        out.setdefault(n, (rest_position(joints[n]), why))
    return out


def _load(frame, plan: Scaffold, check: str | None = None):
    """(the robot with the plan's locks, ranges and motors, its inertia_check): inertias no
    rigid body has kept, and said, when the URDF has them; raises NotAnArm when no joint is left
    to move."""
    tries = (check,) if check else ("error", "warn")
    locked = plan.options()["locked_joints"]
    for attempt in tries:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return load_robot(plan.loaded, payload_frame=frame, inertia_check=attempt,
                                  **plan.options()), attempt
        except InertiaError:
            if attempt == tries[-1]:
                raise
        except RobotFileError as exc:
            source = plan.urdf or "the robot"
            if "no moving joint" in str(exc) and not locked:
                raise NotAnArm(f"{source}: no joint moves (a rigid body: a drone, a box)") \
                    from None
            if "no moving joint" in str(exc):
                raise NotAnArm(f"{source}: every joint is locked (grippers, joints without motor "
                               f"data: {', '.join(locked)}): nothing with a motor moves; give "
                               "[robot.motors] for the joints a case should move") from None
            raise
    raise AssertionError("unreachable: the last try raises")


def _assumed_ranges(root, plan: Scaffold) -> dict:
    """{joint: ((lo, hi), why)}: +-pi for a revolute joint with motor data (or to fill in) and
    no range."""
    found = survey(root, {"motors": plan.motors | dict.fromkeys(plan.stand_ins)})
    joints = {j.get("name"): j for j in root.findall("joint")}
    return {n: ((-round(np.pi, 6), round(np.pi, 6)), "no position range in the URDF: +-pi "
                "assumed; give the joint's range") for n in found.no_range
            if n not in found.bare and joints[n].get("type") == "revolute"}


def _off_chain(robot: Robot, free_flyer: bool) -> dict:
    """{joint: (position, why)} of the moving joints off the chain from the root to the payload
    frame; raises NotAnArm when those form limbs (LIMB_JOINTS moving joints in a row, two on a
    free-flying base; the fingers of a hand branching from the payload frame's joint are not
    limbs): two or more, or one on a free-flying base."""
    model = robot.model
    chain, k = set(), model.frames[robot.frame_id].parentJoint
    while k > 0:
        chain.add(k)
        k = model.parents[k]
    depth, limbs = {}, {}
    for k in range(1, model.njoints):  # parents come before their children
        if k in chain:
            continue
        parent = model.parents[k]
        depth[k] = depth.get(parent, 0) + 1
        top = k if parent in chain or parent == 0 else limbs[parent][0]
        limbs[k] = (top, depth[k])
    tops = {}
    for top, d in limbs.values():
        tops[top] = max(tops.get(top, 0), d)
    hand = model.frames[robot.frame_id].parentJoint  # branches from it are the hand's fingers
    least = 2 if free_flyer else LIMB_JOINTS  # a legged robot's legs may have two joints
    long_limbs = [model.names[t] for t, d in tops.items()
                  if d >= least and model.parents[t] != hand]
    what = (f"besides the chain to '{robot.payload_frame}' it has {len(long_limbs)} limb"
            f"{'s' if len(long_limbs) > 1 else ''} of {least} or more joints (from "
            f"{', '.join(long_limbs)})")
    if free_flyer and long_limbs:
        raise NotAnArm(f"{robot.name}: not a fixed-base arm: example-robot-data gives it a "
                       f"free-flying base, and {what}: a legged robot, humanoid or aerial robot")
    if len(long_limbs) >= 2:
        raise NotAnArm(f"{robot.name}: not one arm: {what}: a hand, a humanoid or a multi-arm "
                       "robot; give the URDF of one arm, or write a case that locks the rest")
    out = {}
    for k, (top, _) in limbs.items():
        name = model.names[k]
        j = model.idx_qs[k]
        lo, hi = model.lowerPositionLimit[j], model.upperPositionLimit[j]
        position = float(min(max(0.0, lo), hi)) if model.nqs[k] == model.nvs[k] and hi > lo \
            else 0.0
        out[name] = (position, "a finger of the hand at the payload frame: held still"
                     if model.parents[top] == hand else f"off the chain to "
                     f"'{robot.payload_frame}' (another limb, a head, a wheel): held still")
    return out


def _friction_step(out: Scaffold) -> bool:
    """The RK4 step the URDF's viscous friction needs (:func:`step.chosen_step`); a joint whose friction
    would need a step below MIN_STEP gets the viscous friction a MIN_STEP step follows (written in
    the case, with the URDF's value). True when a joint's friction was so capped (the robot is
    loaded again with it)."""
    robot = out.robot
    inertia = neutral_inertia(robot)
    viscous = robot.motors.viscous
    stiff = np.flatnonzero(robot.motors.viscous_steps(inertia) < MIN_STEP)
    for j in stiff:
        name = robot.motors.names[j]
        capped = float(np.format_float_positional(CAP_SHARE * RK4_REAL_LIMIT * inertia[j] / MIN_STEP,
                                                  precision=4, fractional=False))
        given = out.motors.get(name, ({}, ""))[0]  # a datasheet's fields, kept
        out.motors[name] = ({**given, "viscous_friction": capped}, (
            f"the URDF's damping {viscous[j]:g} N m s/rad on a joint of inertia {inertia[j]:.3g} kg "
            f"m^2 brakes it in {1e3 * inertia[j] / viscous[j]:.3g} ms (a simulator's numerical "
            f"damping, not a drive's): capped at {CAP_SHARE:g} of what a {MIN_STEP * 1e3:g} ms RK4 "
            "step follows; give the drive's friction"))
    step = chosen_step(robot, CONTROL_PERIOD, CONTROL_PERIOD)  # as `dlcc run` chooses it
    if stiff.size:  # the capped friction is what a MIN_STEP step follows
        step = Step(MIN_STEP, step.joint, MIN_STEP)
    if step.joint:
        out.dt, out.dt_why = step.dt, step.why()
    return bool(stiff.size)


# ======================================================================== the task


def _task(out: Scaffold, move, duration, orientation) -> None:
    robot = out.robot
    nc = len(robot.ic)
    if orientation not in (None, "hold", "free"):
        raise TaskError(f"`orientation` {orientation!r}: give hold or free")
    if duration is not None and not duration >= CONTROL_PERIOD:
        raise TaskError(f"`duration` {duration:g} s is shorter than one control period "
                        f"({CONTROL_PERIOD:g} s): give at least {CONTROL_PERIOD:g} s")
    if nc < 3:
        return _joint_task(out, duration, "an arm of fewer than three joints moves in joint space")
    out.orientation = orientation or ("hold" if nc >= 6 else "free")
    out.orientation_why = (
        "given" if orientation else f"{nc} controlled joints: "
        + ("the tool's orientation is held" if nc >= 6 else
           "too few to hold the tool's orientation as well as its position"))
    if out.orientation == "hold" and nc < 6:
        raise TaskError(f"`orientation` hold needs 6 or more controlled joints; {robot.name} has "
                        f"{nc} ({', '.join(robot.controlled)}): use `orientation` free")
    _, reach, length = chain_reach(robot)
    if not length > 0:
        _joint_task(out, duration, "the chain has no length (every joint origin is 0 0 0): no "
                    "straight move of the frame")
        return
    rows = np.arange(6) if out.orientation == "hold" else np.arange(3)
    seeds = _seeds(robot, rows, length, reach, out.stand_ins)
    if not seeds:
        raise TaskError(f"{robot.name}: no pose inside the joint ranges holds the frame between "
                        f"30 % and 85 % of its reach away from singularities; give a case by hand")
    size = float(np.clip(MOVE_SHARE * reach, *MOVE_RANGE))
    axes = np.vstack([np.eye(3)[[1, 0, 2]], -np.eye(3)[[1, 0, 2]]])  # +y, +x, +z, -y, -x, -z
    moves = [np.asarray(move, float)] if move is not None else list(size * axes)
    T = DURATION if duration is None else float(duration)
    best = None
    for score, angles in seeds[:5]:
        for delta in moves:
            found = _try_line(robot, angles, delta, T, out.orientation)
            if found is not None and (best is None or found[0] > best[0]):
                best = (found[0], angles, delta, score)
        if best is not None:
            break
    if best is None and move is not None:
        raise TaskError(f"{robot.name}: the move {list(move)} m from the five best-conditioned "
                        "poses leaves the reach, a joint range or the singularity guard; give "
                        "another `move` (m)")
    if best is None:  # e.g. joints in one plane: no straight line in space
        return _joint_task(out, duration, f"no straight {size:.3g} m move in any axis direction "
                           "stays in reach and away from singularities (are the joints' axes in "
                           "one plane?)", seeds[0][1])
    sigma, angles, delta, score = best
    out.seed = [round(float(a), 4) for a in angles]
    out.seed_why = (f"of {SEED_SAMPLES} poses inside the middle {SEED_RANGE:.0%} of the ranges, "
                    "the one farthest from singularities and limits with the most torque to "
                    f"spare (score {score:.3g})")
    out.points = [[0.0, 0.0, 0.0], [round(float(x), 4) for x in delta]]
    out.move_why = ("given (--move)" if move is not None else
                    f"a {np.linalg.norm(delta):.3g} m move ({MOVE_SHARE:.0%} of the {reach:.3g} m "
                    "reach): of the six axis directions, the one that stays farthest from "
                    f"singularities (smallest singular value {sigma:.3g} along it)")
    _timed(out, duration)


def _seeds(robot: Robot, rows, length: float, reach: float, skip=()) -> list:
    """(score, joint values) of the SEED_SAMPLES candidate seeds that hold the frame between
    30 % and 85 % of the reach, best first."""
    rng = np.random.default_rng(0)
    ranges = joint_ranges(robot)
    data = robot.model.createData()
    first = robot.model.getJointId(robot.controlled[0])
    out = []
    for _ in range(SEED_SAMPLES):
        angles = np.array([rng.uniform(lo + (1 - SEED_RANGE) / 2 * (hi - lo),
                                       hi - (1 - SEED_RANGE) / 2 * (hi - lo)) for lo, hi in ranges])
        q = robot.configuration(angles)
        pin.framesForwardKinematics(robot.model, data, q)
        distance = np.linalg.norm(data.oMf[robot.frame_id].translation
                                  - data.oMi[first].translation)
        if not 0.3 * reach <= distance <= 0.85 * reach:
            continue
        J = robot.frame_jacobian(q, data=data)[:, robot.ic]
        J[:3] /= length
        sigma = float(np.linalg.svd(J[rows], compute_uv=False).min())
        out.append((sigma * _margin(angles, ranges) * _spare(robot, q, data, skip), angles))
    return sorted(out, key=lambda item: -item[0])


def _spare(robot: Robot, q, data, skip=()) -> float:
    """The smallest share of a motor's torque at rest left once it holds the empty arm at q
    (0 where a motor cannot hold it), over the joints not in ``skip`` (stand-ins; 1 if none)."""
    held = np.abs(robot.gravity(q, data=data)[robot.ic]) / robot.motors.torque_scale
    judged = [i for i, n in enumerate(robot.motors.names) if n not in set(skip)]
    return float(max(0.0, 1.0 - held[judged].max())) if judged else 1.0


def joint_move_size(ranges: np.ndarray) -> np.ndarray:
    """(nc,) the size (rad) of a joint move on joints of ``ranges`` (nc, 2): JOINT_MOVE_SHARE of
    each range, at most JOINT_MOVE_MAX."""
    return np.minimum(JOINT_MOVE_SHARE * (ranges[:, 1] - ranges[:, 0]), JOINT_MOVE_MAX)


def _margin(angles, ranges) -> float:
    """The smallest distance of a joint from its nearest limit, as a share of half its range."""
    return float(min(2 * min(a - lo, hi - a) / (hi - lo) for a, (lo, hi) in zip(angles, ranges)))


def _try_line(robot: Robot, angles, delta, duration: float, orientation: str):
    """(smallest singular value along it,) of a relative line from ``angles`` by ``delta`` (m), or
    None when it leaves the reach, a range or the singularity guard (sampled every 10 ms)."""
    start = robot.frame_pose(robot.configuration(angles)).translation
    task = Task(line(start, start + delta, duration), hold_orientation=orientation == "hold",
                seed=np.asarray(angles))
    try:
        desired = desired_trajectory(robot, task, time_grid(duration, duration / 150))
    except TaskError:
        return None
    return (float(desired.min_singular_value),)


def _timed(out: Scaffold, duration) -> None:
    """The duration: given, or DURATION lengthened until no joint needs more than SPEED_SHARE of
    its speed limit (in 0.1 s steps)."""
    robot = out.robot
    T = DURATION if duration is None else float(duration)
    start = robot.frame_pose(robot.configuration(out.seed)).translation
    task = Task(line(start, start + np.array(out.points[1]), T),
                hold_orientation=out.orientation == "hold", seed=np.asarray(out.seed))
    desired = desired_trajectory(robot, task, time_grid(T, T / 150))
    use = float((np.abs(desired.v[:, robot.ic]) / robot.motors.speed_limit).max())
    out.duration = T
    if duration is not None:
        out.duration_why = "given (--duration)"
    elif use > SPEED_SHARE:
        out.duration = float(np.ceil(T * use / SPEED_SHARE * 10) / 10)
        out.duration_why = (f"{DURATION:g} s needed {use:.0%} of a joint's speed limit; lengthened "
                            f"so the task needs at most {SPEED_SHARE:.0%}, the rest is the "
                            "feedback's")
    else:
        out.duration_why = (f"the default; the task needs at most {use:.0%} of any joint's speed "
                            "limit")
    if out.stand_ins and duration is None:
        out.duration_why += (f" (of the {STAND_IN.velocity:g} rad/s stand-ins on "
                             f"{', '.join(out.stand_ins)}: revisit with the datasheet's)")


def _joint_task(out: Scaffold, duration, why: str, seed=None) -> None:
    """A joint move of each joint (:func:`joint_move_size`), from ``seed``
    (default: the middle of every range), towards or away from the middle of each range: of
    those, and of the same at half and a quarter of the size, the one whose end pose leaves the
    motors the most torque to spare holding the empty arm."""
    robot = out.robot
    ranges = joint_ranges(robot)
    middle = np.array([0.5 * (lo + hi) for lo, hi in ranges])
    start = middle if seed is None else np.asarray(seed, float)
    size = joint_move_size(ranges)
    toward = np.where(middle >= start, 1.0, -1.0)
    lo, hi = np.array(ranges).T
    data = robot.model.createData()
    best = None
    for share in (1.0, 0.5, 0.25):
        for sign in (toward, -toward):
            end = start + share * sign * size
            if np.all((end >= lo) & (end <= hi)):
                spare = _spare(robot, robot.configuration(end), data, out.stand_ins)
                if best is None or spare > best[0] + 1e-9:
                    best = (spare, end, share)
    _, end, share = best
    out.kind = "joint"
    out.seed = [round(float(a), 4) for a in start]
    out.points = [out.seed, [round(float(a), 4) for a in end]]
    out.seed_why = "the middle of every range" if seed is None else (
        "the pose farthest from singularities and limits, with the most torque to spare, of "
        "those sampled")
    out.move_why = (f"{why}: each joint {share:g} x {JOINT_MOVE_SHARE:.0%} of its range (at most "
                    f"{JOINT_MOVE_MAX:g} rad), "
                    "the way that leaves the motors the most torque to spare at the end")
    T = DURATION if duration is None else float(duration)
    speed = np.abs(waypoints(out.points, [T])(time_grid(T, T / 150))[1]).max(0)
    use = float((speed / robot.motors.speed_limit).max())
    out.duration = T if duration is not None or use <= SPEED_SHARE else float(
        np.ceil(T * use / SPEED_SHARE * 10) / 10)
    out.duration_why = "given (--duration)" if duration is not None else (
        f"the task needs at most {SPEED_SHARE:.0%} of any joint's speed limit")


def write(plan: Scaffold, out: str | Path | None, command: str, force: bool = False) -> Path:
    """Write the case file once it reads back as a case (its desired motion solved, its weights
    checked at the control period; a case to fill in: its keys checked) and return its path:
    ``out`` (``--out``), or ``<name>.toml`` in ``out`` when it is a folder or ends in '/' (the
    current folder when None). What is there is replaced only with ``force``, and only a regular
    file (or a link, not what it points to) that this command does not read."""
    path = case_path(out, plan.name)
    _replaceable(path, force, plan.reads)
    text = plan.text(command, path)
    made = _folders(path)
    try:
        if plan.fill_in:  # it runs once filled in: its keys are checked
            case_schema.checked(tomllib.loads(text), path)
        elif _holds_design(plan, _runs(plan, text, path)):
            text = plan.text(command, path)
            _runs(plan, text, path)
        return write_text(path, text)
    except BaseException:
        for folder in made:
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise


def case_path(out: str | Path | None, name: str) -> Path:
    """The file ``--out`` names (see :func:`write`)."""
    if out is None:
        return Path(f"{name}.toml")
    text = str(out)
    if text.endswith(("/", os.sep)) or Path(text).is_dir():
        return Path(text) / f"{name}.toml"
    return Path(text)


def _replaceable(path: Path, force: bool, reads: list) -> None:
    if not os.path.lexists(path):
        return
    if not force:
        raise ResultExists(f"`out` {path} exists; give another `out`, or `force` to replace it")
    what = kind_of(path)
    if what is not None:
        raise ResultExists(f"`out` {path} is {what}, not a case file: `force` replaces only a "
                           "file, never anything else; give another `out`")
    here = os.lstat(path)
    for read in reads:
        there = os.stat(read)
        if (here.st_dev, here.st_ino) == (there.st_dev, there.st_ino):
            raise ResultExists(f"`out` {path} is {read}, which this command reads; `force` never "
                               "replaces it: give another `out`")


def _folders(path: Path) -> list[Path]:
    """Create the folder of ``path`` and its missing parents; those created, deepest first."""
    missing = [f for f in path.parents if not f.exists()]
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the folder of `out` {path}: {exc.strerror}") from None
    return missing


def _holds_design(plan: Scaffold, case) -> bool:
    """Run ``case`` once without payload; when the continuous design's sampled loop goes unstable
    (the check at the desired states cannot see a loop that leaves them), choose the discrete
    design, stable at the control period by construction. True when the design changed."""
    if plan.design != "continuous":
        return False
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            empty = run(case, 0.0)  # to its end: a loop going unstable breaks a speed limit first
    except DlccError:  # the case cannot run (a mass matrix that is not positive definite...):
        return False  # `dlcc run` says why, in its own words
    if empty.feasible or empty.check.binding.constraint != "stability":
        return False
    plan.design = "discrete"
    plan.design_why = (f"the continuous design's 1 kHz loop went unstable without payload at t = "
                       f"{empty.check.binding.time:.3f} s; the discrete design (the SDC model "
                       "sampled at the control period) is stable there by construction")
    return True


def _runs(plan: Scaffold, text: str, path: Path):
    """``text`` read as the case file ``path`` would be (errors name ``path``); its case."""

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return case_build.build(case_schema.checked(tomllib.loads(text), path), path.parent,
                                    path).case
    except DlccError as exc:
        raise DlccError(f"dlcc init could not write a case that runs for {plan.robot.name}: "
                        f"{exc}") from None
