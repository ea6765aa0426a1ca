"""Reading a URDF and checking it before Pinocchio sees it.

urdfdom (Pinocchio's parser) silently drops a number it cannot read (``inf``, ``1e400``, ``abc``)
and builds that link with zero mass, so every number that matters to the dynamics (masses,
inertias, origins, axes, limits, joint dynamics) is read here first, checked finite and in range,
and any problem names the link or joint and the attribute.

yourdfpy is not used (and not a dependency): it reads numbers with Python's float, so
``mass value="1_0"`` comes through as 10 kg where urdfdom reads 0 (these checks must read numbers
as urdfdom does), and its import takes 0.94-1.21 s (trimesh), four times Pinocchio's 0.24-0.29 s;
ElementTree and the checks below are all that is needed. A ``.xacro`` is expanded first
(:mod:`xacros`).
"""

from __future__ import annotations

import contextlib
import importlib.resources
import math
import os
import re
import tempfile
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..errors import InertiaError, JointLimitError, JointNotFound, RobotFileError, UnsupportedJoint
from . import xacros
from .packages import Packages

SUPPORTED = {"revolute", "continuous", "prismatic", "fixed"}
INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
MAX_URDF_BYTES = 64 * 2**20  # the largest published URDFs are a few megabytes
MAX_DEPTH = 32  # a URDF's elements nest 4 or 5 deep (robot, joint, limit)
MAX_MOVING_JOINTS = 200  # Pinocchio's data takes about 64 nv^3 bytes: 0.5 GB at 200, 4 GB at 400
# (the largest published robots: tiago_dual with both hands, 101)
# The largest magnitude a URDF number may have, by attribute: beyond them a unit slipped (a
# 1e300 kg link reaches the Riccati solver as an IndexError); far beyond any robot.
LARGEST = {"mass": 1e5, "inertia": 1e5, "xyz": 1e3, "rpy": 1e3, "axis": 1e6, "limit": 1e6,
           "effort": 1e9, "velocity": 1e9, "dynamics": 1e9}


def models_dir() -> Path:
    """The folder of the URDFs shipped with the package (the paper's robots)."""
    return Path(str(importlib.resources.files("dlcc_pin.models")))


def is_text(source, folder: Path | str = ".") -> bool:
    """Is ``source`` a URDF given as text, not a path or a name: it starts with ``<`` (after
    blanks) and names no file (relative to ``folder``): a folder named ``<`` holds files too."""
    text = str(source)
    if not text.lstrip().startswith("<"):
        return False
    try:
        return len(text) > 4096 or not (Path(folder) / text).is_file()
    except (OSError, ValueError):  # too long a name, a NUL: not a path
        return True


def read_source(source, package_dirs, xacro_args: Mapping[str, object] | None = None
                ) -> tuple[str, Path | None, list[Path]]:
    """(URDF text, its path or None for a string, mesh folders) of a path, string or name; a
    ``.xacro`` file expanded with ``xacro_args`` (name -> value) and the ROS packages it names
    found as :mod:`packages` says."""
    dirs = [Path(d) for d in (package_dirs or [])]
    text = str(source)
    if xacro_args and not (Path(text).suffix in xacros.SUFFIXES and not is_text(text)):
        raise RobotFileError(f"xacro arguments (`xacro_args`; robot.xacro_args in a case file) are "
                             f"given, but the robot is not a .xacro file "
                             f"({text[:60]!r}); remove them or give the xacro")
    if is_text(text):
        if len(text) > MAX_URDF_BYTES:
            raise RobotFileError(f"the URDF string is {len(text) / 2**20:.0f} MiB, larger than "
                                 f"any URDF ({MAX_URDF_BYTES / 2**20:g} MiB)")
        return text, None, dirs
    path = Path(text)
    shipped = models_dir() / f"{text}.urdf"
    if not path.suffix and shipped.exists():
        path = shipped
    elif not path.is_file() and not path.suffix and len(path.parts) == 1:
        return _example_robot(text, dirs)  # a name (a folder of that name beside it is not it)
    if not path.exists():
        raise RobotFileError(f"URDF file '{path}' not found; give an existing .urdf path, a URDF "
                             "string, or an example-robot-data name (see `dlcc robots`)")
    if path.is_dir():
        raise RobotFileError(f"'{path}' is a folder, not a URDF file")
    if not path.is_file():
        raise RobotFileError(f"'{path}' is not a regular file; give a URDF file")
    if path.stat().st_size > MAX_URDF_BYTES:
        raise RobotFileError(f"'{path}' is {path.stat().st_size / 2**20:.0f} MiB, larger than "
                             f"any URDF ({MAX_URDF_BYTES / 2**20:g} MiB); give the URDF")
    if xacros.is_xacro(path):
        found = Packages(dirs, near=path)
        expanded = xacros.expand(path, xacro_args, found)
        return expanded, path.resolve(), dirs + [path.resolve().parent]
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise RobotFileError(f"cannot read the URDF '{path}': {exc.strerror}") from None
    return _decoded(raw, path), path.resolve(), dirs + [path.resolve().parent]


def _decoded(raw: bytes, path: Path) -> str:
    """The text of a URDF file: UTF-8, else the encoding its XML declaration names."""
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        pass
    try:
        root = ET.fromstring(raw)  # honours <?xml encoding=...?>
    except ET.ParseError:
        raise RobotFileError(f"cannot read the URDF '{path}': it is not UTF-8 and declares no "
                             "encoding that fits; save it as UTF-8") from None
    return ET.tostring(root, encoding="unicode")


def example_robot_files(name: str) -> tuple[Path, Path, Path | None]:
    """(URDF, model folder, SRDF or None) of an example-robot-data robot, found from its loader's
    class attributes (instantiating a loader builds the whole robot with its meshes: 0.3-0.7 s)."""
    import example_robot_data as erd
    from example_robot_data.utils import getModelPath

    if name not in erd.ROBOTS:
        raise RobotFileError(f"'{name}' is neither a file nor an example-robot-data robot; "
                             f"known robots: {', '.join(sorted(erd.ROBOTS))}")
    loader = erd.ROBOTS[name]
    if not loader.urdf_filename:
        raise RobotFileError(f"example-robot-data '{name}' is described by an SDF, not a URDF")
    relative = os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    model_dir = Path(loader.model_path or getModelPath(relative)).resolve()
    srdf = (model_dir / loader.path / loader.srdf_subpath / loader.srdf_filename
            if loader.srdf_filename else None)
    return (model_dir / relative).resolve(), model_dir, srdf


def _example_robot(name: str, dirs: list[Path]):
    path, model_dir, _ = example_robot_files(name)
    alias = aliased(name)
    if alias:
        warnings.warn(f"example-robot-data's '{name}' loads {path.name}, the robot it also names "
                      f"'{alias}' (its table gives both names one loader); for another robot "
                      "give its URDF path or another name (`dlcc robots`)", UserWarning,
                      stacklevel=4)
    return path.read_text(), path, dirs + [model_dir, model_dir.parent.parent]


def aliased(name: str) -> str | None:
    """The other example-robot-data name whose loader ``name`` shares, when the loader's URDF
    is named after that one and not after ``name`` (``ur3`` loads ur5_robot.urdf), else None."""
    import example_robot_data as erd

    loader = erd.ROBOTS[name]
    stem = str(loader.urdf_filename or "")
    if stem.startswith(name):
        return None
    return next((other for other, cls in erd.ROBOTS.items()
                 if cls is loader and other != name and stem.startswith(other)), None)


def parse(urdf: str, path: Path | None) -> ET.Element:
    """The <robot> element of a URDF text."""
    if "<!ENTITY" in urdf:
        raise RobotFileError(f"{path or 'URDF string'} declares XML entities, which Pinocchio's "
                             "URDF parser does not expand; write the values out")
    try:
        root = ET.fromstring(urdf)
    except ET.ParseError as exc:
        raise RobotFileError(f"{path or 'URDF string'} is not valid XML: {exc}") from None
    if root.tag != "robot":
        raise RobotFileError(f"{path or 'URDF string'}: root element is <{root.tag}>, not <robot>")
    depth = nesting(root)
    if depth > MAX_DEPTH:
        raise RobotFileError(f"{path or 'URDF string'}: its elements nest {depth} deep; a URDF "
                             f"nests a few (robot, joint, limit), at most {MAX_DEPTH}")
    moving = sum(joint.get("type") != "fixed" for joint in root.findall("joint"))
    if moving > MAX_MOVING_JOINTS:
        raise RobotFileError(f"{path or 'URDF string'} has {moving} moving joints; this toolkit "
                             f"handles up to {MAX_MOVING_JOINTS} (Pinocchio's data grows as the "
                             f"cube of their number: about {64 * moving**3 / 2**30:.2g} GiB here, "
                             "and the controller's Riccati equation as its square): give a model "
                             "of the arm that carries the load")
    return root


def nesting(root: ET.Element) -> int:
    """How deep the elements under ``root`` nest (walked without recursion)."""
    deepest, stack = 0, [(root, 1)]
    while stack:
        element, depth = stack.pop()
        deepest = max(deepest, depth)
        stack.extend((child, depth + 1) for child in element)
    return deepest


# ==================================================================================== numbers


NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
NOT_FINITE = re.compile(r"[+-]?(inf|infinity|nan)", re.IGNORECASE)


def numbers(tag: ET.Element | None, attribute: str, count: int, default: str, where: str,
            minimum: float | None = None, largest: float | None = None) -> np.ndarray:
    """``count`` finite numbers (>= ``minimum``, of magnitude <= ``largest``, if given) from a
    tag's attribute, spelled as urdfdom reads them: plain ASCII decimals, separated by spaces,
    a single value without any space around it (urdfdom silently drops what it cannot read, so
    this is stricter than Python's float: no "_", no other digits, no tabs)."""
    text = default if tag is None else tag.get(attribute, default)
    label = f"{where}: <{tag.tag if tag is not None else '?'} {attribute}=\"{text}\">"
    words = [w for w in text.split(" ") if w] if count > 1 else [text]
    if any(NOT_FINITE.fullmatch(w) for w in words):
        raise RobotFileError(f"{label} is not finite; give a finite value")
    if not all(NUMBER.fullmatch(w) for w in words):
        raise RobotFileError(f"{label} is not a number as Pinocchio's URDF parser reads it; give "
                             f"{count} plain decimal number(s) separated by single spaces")
    values = [float(w) for w in words]
    if len(values) != count:
        raise RobotFileError(f"{label} has {len(values)} number(s); give {count}")
    for value in values:
        if not math.isfinite(value):
            raise RobotFileError(f"{label} is not finite; give a finite value")
        if minimum is not None and value < minimum:
            raise RobotFileError(f"{label} is below {minimum:g}; give a value >= {minimum:g}")
        if largest is not None and abs(value) > largest:
            raise RobotFileError(f"{label} is beyond {largest:g}, larger than any robot's: check "
                                 "the unit (SI: kg, m, rad, N m, rad/s)")
    return np.array(values)


def _origin(element: ET.Element, where: str) -> None:
    origin = element.find("origin")
    numbers(origin, "xyz", 3, "0 0 0", where, largest=LARGEST["xyz"])
    numbers(origin, "rpy", 3, "0 0 0", where, largest=LARGEST["rpy"])


def check_numbers(root: ET.Element) -> None:
    """Every number the dynamics use is finite and in range (masses, inertias, origins, axes,
    limits, joint dynamics, mimic factors)."""
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        where = f"link '{link.get('name')}'"
        _origin(inertial, where)
        mass = inertial.find("mass")
        if mass is None:
            raise InertiaError(f"{where}: <inertial> has no <mass value=>; give the mass in kg")
        numbers(mass, "value", 1, "", where, minimum=0.0, largest=LARGEST["mass"])
        inertia = inertial.find("inertia")
        for key in INERTIA_KEYS:
            numbers(inertia, key, 1, "0", where, largest=LARGEST["inertia"])
    for joint in root.findall("joint"):
        where = f"joint '{joint.get('name')}'"
        _origin(joint, where)
        numbers(joint.find("axis"), "xyz", 3, "1 0 0", where, largest=LARGEST["axis"])
        limit = joint.find("limit")
        if limit is not None:
            for key in ("lower", "upper"):
                numbers(limit, key, 1, "0", where, largest=LARGEST["limit"])
            for key in ("effort", "velocity"):
                numbers(limit, key, 1, "0", where, minimum=0.0, largest=LARGEST[key])
        dynamics = joint.find("dynamics")
        if dynamics is not None:
            for key in ("damping", "friction"):
                numbers(dynamics, key, 1, "0", where, minimum=0.0, largest=LARGEST["dynamics"])
        mimic = joint.find("mimic")
        if mimic is not None:
            numbers(mimic, "multiplier", 1, "1", where)
            numbers(mimic, "offset", 1, "0", where)


def check_axes(root: ET.Element) -> None:
    """A moving joint needs an axis of non-zero length."""
    for joint in root.findall("joint"):
        if joint.get("type") == "fixed":
            continue
        axis = numbers(joint.find("axis"), "xyz", 3, "1 0 0", f"joint '{joint.get('name')}'")
        if np.linalg.norm(axis) < 1e-12:
            raise RobotFileError(f"joint '{joint.get('name')}': <axis xyz=\"0 0 0\"> has no "
                                 "direction; give a non-zero axis")


def check_joint_kinds(root: ET.Element) -> None:
    for joint in root.findall("joint"):
        name, kind = joint.get("name"), joint.get("type")
        if joint.find("mimic") is not None:
            raise UnsupportedJoint(f"joint '{name}' is a mimic joint; lock it (locked_joints=) or "
                                   "remove the <mimic> tag")
        if kind not in SUPPORTED:
            raise UnsupportedJoint(f"joint '{name}' has type '{kind}'; supported: "
                                   f"{', '.join(sorted(SUPPORTED))}")


# Published models carry inertias rounded to three or four digits, which can break the triangle
# inequality by a fraction of a percent (a simulator package's 6-joint arm: 0.003058 + 0.023644 <
# 0.0269 kg m^2, 0.74 %); violations up to this share of the largest principal moment are kept
# with a warning at the default inertia_check = "error" (models/urdf/README.md).
INERTIA_ROUND_OFF = 0.02


def inertia_violation(eig: np.ndarray) -> float:
    """How far principal moments ``eig`` are from a rigid body's, as a share of the largest: the
    most negative moment, or the largest moment's excess over the sum of the other two."""
    largest = max(abs(eig).max(), 1e-300)
    return float(max(-eig.min(), 2 * eig.max() - eig.sum(), 0.0) / largest)


def check_link_inertias(root: ET.Element, mode: str = "error") -> list[str]:
    """Each link's inertia is a rigid body's: principal moments >= 0, triangle inequality.

    A violation within INERTIA_ROUND_OFF of the largest moment (round-off in a published model)
    is kept with a note naming the link and the amount; a larger one raises InertiaError with
    ``mode="error"`` and is kept with a note with ``"warn"`` (published models with negligible
    links that break the rules; the Cholesky solves on M(q) still refuse a mass matrix that is
    not positive definite). Returns the notes.
    """
    notes = []
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        tag = inertial.find("inertia")
        ixx, ixy, ixz, iyy, iyz, izz = (float(tag.get(k, 0)) if tag is not None else 0.0
                                        for k in INERTIA_KEYS)
        eig = np.linalg.eigvalsh(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))
        off = inertia_violation(eig)
        if off <= 1e-12:
            continue
        text = (f"link '{link.get('name')}': inertia with principal moments "
                f"{np.round(eig, 6).tolist()} kg m^2 is not a rigid body's (must be >= 0 and obey "
                f"the triangle inequality; off by {off:.2%} of the largest)")
        if off <= INERTIA_ROUND_OFF:
            notes.append(f"{text}; kept as round-off (within {INERTIA_ROUND_OFF:.0%})")
        elif mode != "warn":
            raise InertiaError(f"{text}; fix its <inertia> or load with inertia_check = \"warn\" "
                               "to keep it")
        else:
            notes.append(f"{text}; kept (inertia_check = \"warn\"; a mass matrix that is not "
                         "positive definite is still refused where it occurs)")
    return notes


def check_tree(root: ET.Element) -> None:
    """Named links and joints, each name once, joints between known links, one root, no cycle,
    and a <limit> with an effort on every revolute and prismatic joint (urdfdom needs it)."""
    links = [link.get("name") for link in root.findall("link")]
    if not links:
        raise RobotFileError("the URDF has no <link>")
    for kind, names in (("link", links), ("joint", [j.get("name") for j in root.findall("joint")])):
        if any(not n for n in names):
            raise RobotFileError(f"a <{kind}> has no name; give every {kind} a name")
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise RobotFileError(f"{kind} name '{twice[0]}' is used twice; names must be unique")
    parent_of = {}
    for joint in root.findall("joint"):
        name = joint.get("name")
        ends = {tag: joint.find(tag) for tag in ("parent", "child")}
        for tag, element in ends.items():
            link = element.get("link") if element is not None else None
            if link not in links:
                raise RobotFileError(f"joint '{name}': its <{tag} link=> names "
                                     f"{'no link' if link is None else repr(link)}; give one "
                                     "of the URDF's links")
        child = ends["child"].get("link")
        if child in parent_of:
            raise RobotFileError(f"link '{child}' has two parent joints ('{parent_of[child][0]}' "
                                 f"and '{name}'); a URDF is a tree")
        parent_of[child] = (name, ends["parent"].get("link"))
        limit = joint.find("limit")
        if joint.get("type") in ("revolute", "prismatic") and (
                limit is None or limit.get("effort") is None or limit.get("velocity") is None):
            raise RobotFileError(f"joint '{name}' ({joint.get('type')}) needs <limit effort= "
                                 "velocity=> (and lower= upper=)")
    roots = [link for link in links if link not in parent_of]
    if len(roots) != 1:
        which = ", ".join(roots) or "none: a cycle"
        raise RobotFileError(f"the URDF has {len(roots)} root links ({which}); it needs exactly one")
    rooted = set(roots)  # links known to reach the root
    for link in links:  # walk up: a cycle never reaches the root
        path, seen = [], set()
        while link not in rooted:
            if link in seen:
                raise RobotFileError(f"the joints form a cycle through link '{link}'")
            seen.add(link)
            path.append(link)
            link = parent_of[link][1]
        rooted.update(path)


def masses(root: ET.Element) -> float:
    """The sum of every link's <mass> (kg)."""
    return sum(float(m.get("value")) for m in root.iter("mass"))


def massless_joints(root: ET.Element) -> list[str]:
    """The joints whose child link and everything beyond it have no mass (fingers without
    <inertial>): they would make M(q) singular."""
    mass = {link.get("name"): sum(float(m.get("value")) for m in link.iter("mass"))
            for link in root.findall("link")}
    below: dict[str, list[str]] = {}
    for joint in root.findall("joint"):
        if joint.find("parent") is not None and joint.find("child") is not None:
            below.setdefault(joint.find("parent").get("link"), []).append(
                joint.find("child").get("link"))
    children = {child for links in below.values() for child in links}
    order, stack, seen = [], [link for link in mass if link not in children], set()
    while stack:  # from the root, parents before children, without recursion (a chain may
        link = stack.pop()  # have thousands of joints)
        if link not in seen:
            seen.add(link)
            order.append(link)
            stack.extend(below.get(link, ()))
    carried: dict[str, float] = {}  # each link's mass and everything beyond it
    for link in reversed(order):
        carried[link] = mass.get(link, 0.0) + sum(carried.get(c, 0.0) for c in below.get(link, ()))
    return [name for name, link in child_links(root).items() if not carried.get(link, 0.0) > 0]


@contextlib.contextmanager
def captured_stderr(notes: list[str]):
    """Collect what C++ code writes to the process's stderr (urdfdom's "Error:" lines) into
    ``notes`` instead of the terminal."""
    try:
        saved = os.dup(2)
    except OSError:  # no file descriptor 2 (an embedded interpreter)
        yield
        return
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            notes += [line.strip() for line in sink.read().decode(errors="replace").splitlines()
                      if line.strip()]


def check_structure(root: ET.Element, inertia_check: str = "error") -> list[str]:
    """Tree, joint kinds, axes and link inertias (after :func:`check_numbers` and :func:`lock`);
    returns the notes of what ``inertia_check = "warn"`` kept."""
    check_tree(root)
    check_joint_kinds(root)
    check_axes(root)
    return check_link_inertias(root, inertia_check)


def drop_fixed_mimics(root: ET.Element) -> list[str]:
    """Remove <mimic> tags from fixed joints (they mimic nothing); returns those joints."""
    dropped = []
    for joint in root.findall("joint"):
        if joint.get("type") == "fixed":
            for mimic in joint.findall("mimic"):
                joint.remove(mimic)
                dropped.append(joint.get("name"))
    return dropped


def mesh_files(root: ET.Element, path: Path | None, dirs: Sequence[Path]) -> list[Path]:
    """The files the URDF's ``<mesh filename>`` s name that exist: relative to the URDF's folder
    (``path``), ``package://`` against each of ``dirs``, or ``file://``."""
    found = []
    for mesh in root.iter("mesh"):
        name = mesh.get("filename") or ""
        if name.startswith("package://"):
            candidates = [Path(d) / name.removeprefix("package://") for d in dirs]
        elif name.startswith("file://"):
            candidates = [Path(name.removeprefix("file://"))]
        elif name and path is not None:
            candidates = [Path(path).parent / name]
        else:
            candidates = []
        found += [c for c in candidates if c.is_file()]
    return found


def child_links(root: ET.Element) -> dict[str, str]:
    """Joint name -> the link it moves."""
    return {j.get("name"): j.find("child").get("link") for j in root.findall("joint")
            if j.find("child") is not None}


# ====================================================================================== locking


def lock(root: ET.Element, locked: Mapping[str, float]) -> None:
    """Turn each locked joint into a fixed joint at its position, in the URDF itself.

    Done in the XML rather than with Pinocchio's reduced models, which refuse models where a joint
    and a link share a name.
    """
    import pinocchio as pin

    joints = {j.get("name"): j for j in root.findall("joint")}
    for name, position in locked.items():
        if name not in joints:
            raise JointNotFound(name, list(joints))
        joint = joints[name]
        kind = joint.get("type")
        where = f"joint '{name}'"
        origin = joint.find("origin")
        xyz, rpy = numbers(origin, "xyz", 3, "0 0 0", where), numbers(origin, "rpy", 3, "0 0 0", where)
        axis = numbers(joint.find("axis"), "xyz", 3, "1 0 0", where)
        limit = joint.find("limit")
        if kind in ("revolute", "prismatic") and limit is not None:
            lower = numbers(limit, "lower", 1, "0", where)[0]
            upper = numbers(limit, "upper", 1, "0", where)[0]
            if lower < upper and not lower <= position <= upper:
                raise JointLimitError(f"locked joint '{name}' at {position} is outside its limits "
                                      f"[{lower}, {upper}]; lock it inside them")
        placement = pin.SE3(pin.rpy.rpyToMatrix(*rpy), xyz)
        if kind in ("revolute", "continuous"):
            motion = pin.SE3(pin.exp3(axis / np.linalg.norm(axis) * position), np.zeros(3))
        elif kind == "prismatic":
            motion = pin.SE3(np.eye(3), axis / np.linalg.norm(axis) * position)
        else:
            raise UnsupportedJoint(f"joint '{name}' of type '{kind}' cannot be locked")
        fixed = placement * motion
        for tag in ("axis", "limit", "dynamics", "mimic", "safety_controller", "calibration"):
            for child in joint.findall(tag):
                joint.remove(child)
        if origin is None:
            origin = ET.SubElement(joint, "origin")
        origin.set("xyz", " ".join(f"{v:.17g}" for v in fixed.translation))
        origin.set("rpy", " ".join(f"{v:.17g}" for v in pin.rpy.matrixToRpy(fixed.rotation)))
        joint.set("type", "fixed")
    for joint in root.findall("joint"):  # joints that mimicked a locked one are locked too
        mimic = joint.find("mimic")
        if mimic is not None and mimic.get("joint") in locked:
            raise UnsupportedJoint(f"joint '{joint.get('name')}' mimics the locked joint "
                                   f"'{mimic.get('joint')}'; lock it as well")


def check_position_limits(limits: Sequence[tuple[str, int, float, float]]) -> None:
    """Position limits (from :func:`robot.position_limits`) are finite, given and not crossed."""
    for name, _, lower, upper in limits:
        if not (np.isfinite(lower) and np.isfinite(upper)):
            raise JointLimitError(f"joint '{name}': position limits [{lower}, {upper}] are not "
                                  "finite; give <limit lower= upper=> or make it continuous")
        if lower == upper == 0:
            raise JointLimitError(f"joint '{name}': the URDF gives no position range (limits 0 "
                                  "and 0); give joint_limits={'" + name + "': (lower, upper)} "
                                  "(case file: [robot.joint_limits])")
        if lower >= upper:
            raise JointLimitError(f"joint '{name}': lower limit {lower} >= upper limit {upper}; "
                                  "swap or fix <limit lower= upper=>")
