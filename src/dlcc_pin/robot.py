"""Load and validate a robot (URDF), read its motors, attach a payload on a copy.

Pinocchio supplies every dynamic quantity; this module only names them and guards the input.
"""

from __future__ import annotations

import hashlib
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import (
    FrameNotFound,
    InertiaError,
    JointLimitError,
    JointNotFound,
    RobotFileError,
    UnsupportedJoint,
)
from .motors import Motors

MODELS_DIR = Path(__file__).resolve().parents[2] / "models" / "urdf"
GRAVITY = 9.81  # m/s^2, Pinocchio's default gravity magnitude
_SUPPORTED = {"revolute", "continuous", "prismatic", "fixed"}


@dataclass(frozen=True)
class Payload:
    """A rigid load carried by the payload frame.

    Attributes:
        mass: kg.
        com: centre of mass in the payload frame (m).
        inertia: 3x3 inertia about the centre of mass (kg m^2); None for a point mass.
    """

    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple | None = None

    def spatial_inertia(self) -> pin.Inertia:
        rot = np.zeros((3, 3)) if self.inertia is None else np.asarray(self.inertia, float)
        return pin.Inertia(float(self.mass), np.asarray(self.com, float), rot)


@dataclass(frozen=True)
class Robot:
    """A validated robot: Pinocchio model, which joints are controlled, motors, payload frame.

    Build one with :func:`load_robot`. The model is never changed in place: :meth:`with_payload`
    returns a new Robot with a copy of the model.
    """

    model: pin.Model
    name: str
    urdf: str
    payload_frame: str
    controlled: tuple[str, ...]
    prescribed: tuple[str, ...]
    motors: Motors
    source: dict
    payload: Payload | None = None
    unloaded_model: pin.Model = field(repr=False, compare=False, default=None)
    data: pin.Data = field(repr=False, compare=False, default=None)

    def __post_init__(self):
        if self.unloaded_model is None:
            object.__setattr__(self, "unloaded_model", self.model)
        if self.data is None:
            object.__setattr__(self, "data", self.model.createData())

    # ---------------------------------------------------------------------------- indices
    @cached_property
    def frame_id(self) -> int:
        return frame_index(self.model, self.payload_frame)

    def v_index(self, joints: Sequence[str]) -> np.ndarray:
        """Velocity-vector indices of the named joints."""
        ids = [self.model.getJointId(j) for j in joints]
        return np.concatenate(
            [np.arange(self.model.idx_vs[i], self.model.idx_vs[i] + self.model.nvs[i]) for i in ids]
        ).astype(int) if ids else np.zeros(0, int)

    @cached_property
    def ic(self) -> np.ndarray:
        """Velocity indices of the controlled joints."""
        return self.v_index(self.controlled)

    @cached_property
    def ip(self) -> np.ndarray:
        """Velocity indices of the prescribed joints (a wheeled base)."""
        return self.v_index(self.prescribed)

    @property
    def total_mass(self) -> float:
        return float(sum(inertia.mass for inertia in self.model.inertias))

    # ------------------------------------------------------------------------- payload
    def with_payload(self, payload: Payload | float) -> Robot:
        """A new Robot carrying ``payload`` (kg or :class:`Payload`) at the payload frame."""
        if not isinstance(payload, Payload):
            payload = Payload(float(payload))
        if not np.isfinite(payload.mass) or payload.mass < 0:
            raise ValueError(f"payload mass must be finite and >= 0 kg, got {payload.mass}")
        model = pin.Model(self.unloaded_model)
        frame = model.frames[self.frame_id]
        model.inertias[frame.parentJoint] += frame.placement.act(payload.spatial_inertia())
        return replace(self, model=model, payload=payload, data=None)

    def without_payload(self) -> Robot:
        """The same robot with no payload."""
        return replace(self, model=self.unloaded_model, payload=None, data=None)

    # ------------------------------------------------------------------------ dynamics
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q), symmetric (kg, kg m, kg m^2)."""
        return pin.crba(self.model, self.data, q).copy()

    def coriolis(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """C(q, v) with dM/dt - 2C skew-symmetric."""
        return pin.computeCoriolisMatrix(self.model, self.data, q, v).copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q), generalized gravity (N, N m)."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def nonlinear_effects(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """C(q, v) v + g(q)."""
        return pin.nonLinearEffects(self.model, self.data, q, v).copy()

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        """tau = M(q) a + C(q, v) v + g(q) (RNEA)."""
        return pin.rnea(self.model, self.data, q, v, a).copy()

    def frame_pose(self, q: np.ndarray, frame: str | None = None) -> pin.SE3:
        """World placement of a frame (the payload frame by default)."""
        fid = self._frame(frame)
        pin.framesForwardKinematics(self.model, self.data, q)
        return pin.SE3(self.data.oMf[fid])

    def frame_jacobian(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        """6 x nv Jacobian [linear; angular] at the frame origin, in world-aligned axes."""
        fid = self._frame(frame)
        J = pin.computeFrameJacobian(self.model, self.data, q, fid,
                                     pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return np.reshape(J, (6, self.model.nv)).copy()  # a 1-dof model comes back flat

    def body_placements(self, q: np.ndarray) -> list[pin.SE3]:
        """World placement of every joint body (index 0 is the universe)."""
        pin.forwardKinematics(self.model, self.data, q)
        return [pin.SE3(m) for m in self.data.oMi]

    def _frame(self, frame: str | None) -> int:
        return frame_index(self.model, frame or self.payload_frame)

    def neutral(self) -> np.ndarray:
        return pin.neutral(self.model)

    def configuration(self, angles, q: np.ndarray | None = None) -> np.ndarray:
        """q with the controlled joints at ``angles`` (one value per controlled joint: rad or m).

        Continuous joints (two q entries each) are filled from their angle.
        """
        angles = np.asarray(angles, float)
        if angles.shape != (len(self.ic),):
            raise ValueError(f"{len(self.ic)} controlled-joint values expected, got {angles.shape}")
        base = self.neutral() if q is None else q.copy()
        for name, angle in zip(self.controlled, angles):
            j = self.model.getJointId(name)
            iq, nq = self.model.idx_qs[j], self.model.nqs[j]
            base[iq:iq + nq] = [np.cos(angle), np.sin(angle)] if nq == 2 else angle
        return base

    def summary(self) -> str:
        """A few lines that describe the robot."""
        lines = [
            f"robot {self.name}: nq = {self.model.nq}, nv = {self.model.nv}, "
            f"moving mass {self.total_mass:.3f} kg, payload frame '{self.payload_frame}'",
            f"source {self.source['path']} (sha256 {self.source['sha256'][:12]})",
        ]
        for name, u_s, w_s in zip(self.motors.names, self.motors.stall_torque,
                                  self.motors.no_load_speed):
            lines.append(f"  controlled {name:<12} stall {u_s:8.2f} N m  no-load {w_s:8.2f} rad/s")
        lines += [f"  prescribed {name}" for name in self.prescribed]
        return "\n".join(lines)


def frame_index(model: pin.Model, name: str) -> int:
    """Index of the frame called ``name``; a body frame wins when a joint frame shares the name."""
    matches = [i for i, f in enumerate(model.frames) if f.name == name]
    if not matches:
        raise FrameNotFound(name, [f.name for f in model.frames])
    bodies = [i for i in matches if model.frames[i].type == pin.FrameType.BODY]
    return (bodies or matches)[0]


# ================================================================================== loading


def load_robot(
    source: str | Path,
    *,
    payload_frame: str = "ee",
    package_dirs: Sequence[str | Path] | None = None,
    motors: Mapping[str, tuple[float, float]] | None = None,
    prescribed: Sequence[str] = (),
    locked_joints: Mapping[str, float] | None = None,
    joint_limits: Mapping[str, tuple[float, float]] | None = None,
) -> Robot:
    """Load and validate a robot.

    Args:
        source: a URDF path, a URDF string, the name of a file in ``models/urdf`` (``sixr``,
            ``mobile_2link``) or an ``example-robot-data`` name (``ur5``, ``panda``, ...).
        payload_frame: frame that carries the load.
        package_dirs: folders that ``package://`` mesh paths resolve against.
        motors: ``{joint: (stall_torque N m, no_load_speed rad/s)}``; overrides URDF limits.
        prescribed: joints that follow a prescribed motion (a wheeled base) rather than motors.
        locked_joints: ``{joint: position}`` made fixed at that position (fingers of a hand).
        joint_limits: ``{joint: (lower, upper)}`` position limits that replace the URDF's.

    Raises:
        RobotFileError, UnsupportedJoint, InertiaError, JointLimitError, MotorDataError,
        FrameNotFound, JointNotFound.
    """
    original, path, dirs = _read_source(source, package_dirs)
    root = _parse(original, path)
    urdf = original
    if locked_joints:
        _lock(root, locked_joints)
        urdf = ET.tostring(root, encoding="unicode")
    _check_joint_kinds(root)
    _check_link_inertias(root)
    model = pin.buildModelFromXML(urdf)
    for name, (lower, upper) in (joint_limits or {}).items():
        _set_limits(model, name, lower, upper)
    joint_names = list(model.names)[1:]
    for name in prescribed:
        if name not in joint_names:
            raise JointNotFound(name, joint_names)
    controlled = tuple(n for n in joint_names if n not in prescribed)
    frame_index(model, payload_frame)
    _check_moving_mass(model, root)
    _check_position_limits(model, controlled)
    motor_table = _motors(model, controlled, motors or {})
    source_info = {
        "path": str(path) if path else "<string>",
        "sha256": hashlib.sha256(original.encode()).hexdigest(),
        "package_dirs": [str(d) for d in dirs],
        "locked_joints": dict(locked_joints or {}),
        "joint_limits": {k: list(v) for k, v in (joint_limits or {}).items()},
    }
    return Robot(model, root.get("name", "robot"), urdf, payload_frame, controlled,
                 tuple(prescribed), motor_table, source_info)


def _read_source(source, package_dirs) -> tuple[str, Path | None, list[Path]]:
    dirs = [Path(d) for d in (package_dirs or [])]
    text = str(source)
    if text.lstrip().startswith("<"):
        return text, None, dirs
    path = Path(text)
    if not path.suffix and (MODELS_DIR / f"{text}.urdf").exists():
        path = MODELS_DIR / f"{text}.urdf"
    elif not path.exists() and not path.suffix:
        return _example_robot(text, dirs)
    if not path.exists():
        raise RobotFileError(f"URDF file '{path}' not found; give an existing .urdf path, a URDF "
                             "string, or an example-robot-data name (see `dlcc robots`)")
    return path.read_text(), path.resolve(), dirs + [path.resolve().parent]


def _example_robot(name: str, dirs: list[Path]):
    import example_robot_data as erd

    if name not in erd.ROBOTS:
        raise RobotFileError(f"'{name}' is neither a file nor an example-robot-data robot; "
                             f"known robots: {', '.join(sorted(erd.ROBOTS))}")
    loader = erd.ROBOTS[name]()
    path = Path(loader.df_path).resolve()
    if path.suffix != ".urdf":
        raise RobotFileError(f"example-robot-data '{name}' is described by {path.name}, not a URDF")
    model_dir = Path(loader.model_path).resolve()
    return path.read_text(), path, dirs + [model_dir, model_dir.parent.parent]


def _parse(urdf: str, path: Path | None) -> ET.Element:
    try:
        root = ET.fromstring(urdf)
    except ET.ParseError as exc:
        raise RobotFileError(f"{path or 'URDF string'} is not valid XML: {exc}") from None
    if root.tag != "robot":
        raise RobotFileError(f"{path or 'URDF string'}: root element is <{root.tag}>, not <robot>")
    return root


def _check_joint_kinds(root: ET.Element) -> None:
    for joint in root.findall("joint"):
        name, kind = joint.get("name"), joint.get("type")
        if joint.find("mimic") is not None:
            raise UnsupportedJoint(f"joint '{name}' is a mimic joint; lock it (locked_joints=) or "
                                   "remove the <mimic> tag")
        if kind not in _SUPPORTED:
            raise UnsupportedJoint(f"joint '{name}' has type '{kind}'; supported: "
                                   f"{', '.join(sorted(_SUPPORTED))}")


def _check_link_inertias(root: ET.Element) -> None:
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        name = link.get("name")
        mass = float(inertial.find("mass").get("value")) if inertial.find("mass") is not None else 0
        if not mass >= 0:
            raise InertiaError(f"link '{name}': mass {mass} kg; give a <mass value=> >= 0")
        tag = inertial.find("inertia")
        keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        ixx, ixy, ixz, iyy, iyz, izz = (float(tag.get(k, 0)) if tag is not None else 0 for k in keys)
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        eig = np.linalg.eigvalsh(inertia)
        tol = 1e-12 * max(1.0, abs(eig).max())
        if eig.min() < -tol or any(2 * e > eig.sum() + tol for e in eig):
            raise InertiaError(
                f"link '{name}': inertia with principal moments {np.round(eig, 6)} kg m^2 is not "
                "a rigid body's (must be >= 0 and obey the triangle inequality); fix its <inertia>"
            )


def _check_moving_mass(model: pin.Model, root: ET.Element) -> None:
    """Every moving joint must move some mass, or M(q) is singular."""
    subtree_mass = np.array([inertia.mass for inertia in model.inertias])
    for j in range(model.njoints - 1, 0, -1):
        subtree_mass[model.parents[j]] += subtree_mass[j]
    children = {j.get("name"): j.find("child").get("link") for j in root.findall("joint")}
    for j in range(1, model.njoints):
        if not subtree_mass[j] > 0:
            link = children.get(model.names[j], "?")
            raise InertiaError(
                f"joint '{model.names[j]}' moves no mass: link '{link}' and everything beyond it "
                "have no <inertial>, so M(q) is singular; add an <inertial> to that link"
            )


def _check_position_limits(model: pin.Model, controlled: Sequence[str]) -> None:
    for name in controlled:
        j = model.getJointId(name)
        if model.nqs[j] != model.nvs[j]:
            continue  # continuous joint: no position limit
        iq = model.idx_qs[j]
        lower, upper = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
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


def _motors(model: pin.Model, controlled, table: Mapping[str, tuple[float, float]]) -> Motors:
    joint_names = list(model.names)[1:]
    for name in table:
        if name not in joint_names:
            raise JointNotFound(name, joint_names)
    stall, speed = [], []
    for name in controlled:
        j = model.getJointId(name)
        iv = model.idx_vs[j]
        u_s, w_s = table.get(name, (model.upperEffortLimit[iv], model.upperVelocityLimit[iv]))
        stall.append(float(u_s))
        speed.append(float(w_s))
    return Motors(tuple(controlled), np.array(stall), np.array(speed))


def _set_limits(model: pin.Model, name: str, lower: float, upper: float) -> None:
    names = list(model.names)[1:]
    if name not in names:
        raise JointNotFound(name, names)
    j = model.getJointId(name)
    iq = model.idx_qs[j]
    model.lowerPositionLimit[iq], model.upperPositionLimit[iq] = lower, upper


def _lock(root: ET.Element, locked: Mapping[str, float]) -> None:
    """Turn each locked joint into a fixed joint at its position, in the URDF itself.

    Done in the XML rather than with Pinocchio's reduced models, which refuse models where a joint
    and a link share a name.
    """
    joints = {j.get("name"): j for j in root.findall("joint")}
    for name, position in locked.items():
        if name not in joints:
            raise JointNotFound(name, list(joints))
        joint = joints[name]
        kind = joint.get("type")
        origin = joint.find("origin")
        xyz = np.array([float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None
                                           else "0 0 0").split()])
        rpy = np.array([float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None
                                           else "0 0 0").split()])
        axis_tag = joint.find("axis")
        axis = np.array([float(v) for v in (axis_tag.get("xyz") if axis_tag is not None
                                            else "1 0 0").split()])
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
