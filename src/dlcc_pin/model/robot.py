"""Load and validate a robot (URDF), read its motors, attach a payload on a copy.

Pinocchio supplies every dynamic quantity; this module only names them and guards the input.
"""

from __future__ import annotations

import hashlib
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Literal

import numpy as np
import pinocchio as pin

from ..errors import (
    FrameNotFound,
    InertiaError,
    JointLimitError,
    JointNotFound,
    RobotFileError,
    TaskError,
)
from . import frames
from . import urdf as urdf_file
from .motors import EnvelopeKind, Motors, MotorSpec
from .payload import Payload

InertiaCheck = Literal["error", "warn"]

GRAVITY = 9.81  # m/s^2, Pinocchio's default gravity magnitude


@dataclass(frozen=True)
class Robot:
    """A validated robot: Pinocchio model, which joints are controlled, motors, payload frame.

    Build one with :func:`load_robot`. The model is never changed in place: :meth:`with_payload`
    returns a new Robot with a copy of the model. Methods that evaluate the model take an optional
    ``data`` (a ``pin.Data`` of this model) for loops; without one they make their own.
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

    def __post_init__(self):
        if self.unloaded_model is None:
            object.__setattr__(self, "unloaded_model", self.model)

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

    def friction_smoothing(self, dt: float) -> np.ndarray:
        """The friction's smoothing speed per controlled joint (rad/s) for RK4 steps of ``dt`` s
        (:meth:`motors.Motors.friction_smoothing`, with M's diagonal at the neutral pose)."""
        inertia = np.diag(self.mass_matrix(self.neutral()))[self.ic]
        return self.motors.friction_smoothing(inertia, dt)

    # ------------------------------------------------------------------------- payload
    def with_payload(self, payload: Payload | float) -> Robot:
        """A new Robot carrying ``payload`` (kg or :class:`Payload`) at the payload frame."""
        if not isinstance(payload, Payload):
            payload = Payload(float(payload))
        model = pin.Model(self.unloaded_model)
        frame = model.frames[self.frame_id]
        model.inertias[frame.parentJoint] += frame.placement.act(payload.spatial_inertia())
        return replace(self, model=model, payload=payload)

    def without_payload(self) -> Robot:
        """The same robot with no payload."""
        return replace(self, model=self.unloaded_model, payload=None)

    # ------------------------------------------------------------------------ dynamics
    def _q(self, q, v=None):
        """q (and v) as arrays of this model's sizes, or a TaskError saying which sizes."""
        q = np.asarray(q, float)
        if q.shape != (self.model.nq,) or (v is not None and np.shape(v) != (self.model.nv,)):
            raise TaskError(f"{self.name} takes q of {self.model.nq} and v of {self.model.nv} "
                            f"values, got {q.shape} and {np.shape(v) if v is not None else '-'}")
        return q

    def mass_matrix(self, q: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
        """M(q), symmetric (kg, kg m, kg m^2)."""
        return pin.crba(self.model, data or self.model.createData(), self._q(q)).copy()

    def coriolis(self, q: np.ndarray, v: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
        """C(q, v) with dM/dt - 2C skew-symmetric."""
        return pin.computeCoriolisMatrix(self.model, data or self.model.createData(),
                                         self._q(q, v), v).copy()

    def gravity(self, q: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
        """g(q), generalized gravity (N, N m)."""
        return pin.computeGeneralizedGravity(self.model, data or self.model.createData(),
                                             self._q(q)).copy()

    def nonlinear_effects(self, q: np.ndarray, v: np.ndarray,
                          data: pin.Data | None = None) -> np.ndarray:
        """C(q, v) v + g(q)."""
        return pin.nonLinearEffects(self.model, data or self.model.createData(), self._q(q, v),
                                    v).copy()

    def inverse_dynamics(self, q, v, a, data: pin.Data | None = None) -> np.ndarray:
        """tau = M(q) a + C(q, v) v + g(q) (RNEA)."""
        return pin.rnea(self.model, data or self.model.createData(), self._q(q, v), v, a).copy()

    def frame_pose(self, q: np.ndarray, frame: str | None = None,
                   data: pin.Data | None = None) -> pin.SE3:
        """World placement of a frame (the payload frame by default)."""
        fid, data = self._frame(frame), data or self.model.createData()
        pin.framesForwardKinematics(self.model, data, self._q(q))
        return pin.SE3(data.oMf[fid])

    def frame_jacobian(self, q: np.ndarray, frame: str | None = None,
                       data: pin.Data | None = None) -> np.ndarray:
        """6 x nv Jacobian [linear; angular] at the frame origin, in world-aligned axes."""
        fid = self._frame(frame)
        J = pin.computeFrameJacobian(self.model, data or self.model.createData(), self._q(q), fid,
                                     pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return np.reshape(J, (6, self.model.nv)).copy()  # a 1-dof model comes back flat

    def body_placements(self, q: np.ndarray, data: pin.Data | None = None) -> list[pin.SE3]:
        """World placement of every joint body (index 0 is the universe)."""
        data = data or self.model.createData()
        pin.forwardKinematics(self.model, data, self._q(q))
        return [pin.SE3(m) for m in data.oMi]

    def position_limits(self) -> list[tuple[str, int, float, float]]:
        """(joint, q index, lower, upper) of every controlled joint with a position range."""
        return position_limits(self.model, self.controlled)

    def _frame(self, frame: str | None) -> int:
        return self.frame_id if frame is None else frame_index(self.model, frame)

    def neutral(self) -> np.ndarray:
        return pin.neutral(self.model)

    def configuration(self, angles, q: np.ndarray | None = None) -> np.ndarray:
        """q with the controlled joints at ``angles`` (one value per controlled joint: rad or m).

        Continuous joints (two q entries each) are filled from their angle.
        """
        angles = np.asarray(angles, float)
        if angles.shape != (len(self.ic),) or not np.isfinite(angles).all():
            raise TaskError(f"{len(self.ic)} finite controlled-joint values expected (one per "
                            f"joint: {', '.join(self.controlled)}), got {angles.tolist()}")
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
        for name, kind, torque, speed in zip(self.motors.names, self.motors.kinds,
                                             self.motors.torque_scale, self.motors.speed_limit):
            lines.append(f"  controlled {name:<12} {kind:<9} {torque:8.2f} N m at rest, "
                         f"speed limit {speed:8.2f} rad/s")
        lines += [f"  prescribed {name}" for name in self.prescribed]
        return "\n".join(lines)


def position_limits(model: pin.Model, joints: Sequence[str]) -> list[tuple[str, int, float, float]]:
    """(joint, q index, lower, upper) of each named joint with a position range (continuous
    joints have none)."""
    out = []
    for name in joints:
        j = model.getJointId(name)
        if model.nqs[j] == model.nvs[j]:
            i = model.idx_qs[j]
            out.append((name, i, float(model.lowerPositionLimit[i]),
                        float(model.upperPositionLimit[i])))
    return out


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
    payload_frame: str | None = None,
    package_dirs: Sequence[str | Path] | None = None,
    xacro_args: Mapping[str, str | bool | int | float] | None = None,
    motors: Mapping[str, tuple[float, float] | MotorSpec] | None = None,
    prescribed: Sequence[str] = (),
    locked_joints: Mapping[str, float] | None = None,
    joint_limits: Mapping[str, tuple[float, float]] | None = None,
    envelope: EnvelopeKind | None = None,
    inertia_check: InertiaCheck = "error",
) -> Robot:
    """Load and validate a robot.

    Args:
        source: a URDF path, a URDF string, the name of a URDF shipped with the package
            (``sixr``, ``mobile_2link``) or an ``example-robot-data`` name (``ur5``, ``panda``, ...).
        payload_frame: frame that carries the load; None picks it as ``dlcc info`` and ``dlcc
            init`` do (:func:`frames.payload_frame`: a tool frame, never a finger), says why in
            ``source["payload_frame"]``, and warns unless it is a :data:`frames.TOOL_FRAMES` one.
        package_dirs: folders that ROS packages are found in (a xacro's ``$(find pkg)``, the
            ``package://`` paths of meshes): :mod:`packages` says how, with the folders beside
            and above the file and ROS_PACKAGE_PATH.
        xacro_args: ``{name: value}`` for a ``.xacro`` source's ``<xacro:arg>`` s.
        motors: ``{joint: spec}`` overriding what the URDF says: a :class:`motors.MotorSpec`, a
            table of its fields, or ``(stall_torque N m, no_load_speed rad/s)`` for a DC line.
        prescribed: joints that follow a prescribed motion (a wheeled base) rather than motors.
        locked_joints: ``{joint: position}`` made fixed at that position (fingers of a hand).
        joint_limits: ``{joint: (lower, upper)}`` position limits that replace the URDF's.
        envelope: the envelope of motors read from the URDF: ``box`` (what ``<limit effort
            velocity>`` means) by default, ``dc`` for the paper's robots shipped with the package
            (their limits are Table 3's stall torques and no-load speeds).
        inertia_check: ``error`` refuses a link inertia that no rigid body has; ``warn`` keeps
            it, names it in a warning and in ``source["warnings"]`` (published models that break
            the triangle inequality by round-off, e.g. RTB's Puma 560).

    Raises:
        RobotFileError, UnsupportedJoint, InertiaError, JointLimitError, MotorDataError,
        FrameNotFound, JointNotFound.
    """
    twice = sorted({n for n in prescribed if list(prescribed).count(n) > 1})
    if twice:
        raise TaskError(f"joint '{twice[0]}' is listed twice in prescribed; list each once")
    for name, position in (locked_joints or {}).items():
        if isinstance(position, bool) or not isinstance(position, int | float) or not np.isfinite(
                position):
            raise JointLimitError(f"joint '{name}': locked position must be a finite number, got "
                                  f"{position!r}")
    original, path, dirs = urdf_file.read_source(source, package_dirs, xacro_args)
    root = urdf_file.parse(original, path)
    urdf_file.check_numbers(root)
    notes = [f"joint '{name}' is fixed: its <mimic> tag is ignored"
             for name in urdf_file.drop_fixed_mimics(root)]
    if locked_joints:
        urdf_file.lock(root, locked_joints)
    text = ET.tostring(root, encoding="unicode") if locked_joints or notes else original
    notes += urdf_file.check_structure(root, inertia_check)
    parser = []
    try:
        with urdf_file.captured_stderr(parser):
            model = pin.buildModelFromXML(text)
    except (ValueError, RuntimeError) as exc:
        said = "; ".join(parser) or str(exc)
        raise RobotFileError(f"{path or 'URDF string'}: Pinocchio's URDF parser refuses it: "
                             f"{said}") from None
    read = sum(inertia.mass for inertia in model.inertias)
    given = urdf_file.masses(root)
    if abs(read - given) > 1e-9 * max(1.0, given):
        raise RobotFileError(f"{path or 'URDF string'}: Pinocchio's URDF parser read {read:.6g} kg "
                             f"of the {given:.6g} kg of mass the file gives"
                             + (f" ({'; '.join(parser)})" if parser else "")
                             + "; fix the <inertial> it could not read")
    notes += [f"the URDF parser says: {line}" for line in parser]
    for note in notes:
        warnings.warn(f"{path or 'URDF'}: {note}", RobotFileWarning, stacklevel=2)
    for name, limits in (joint_limits or {}).items():
        _set_limits(model, name, limits)
    joint_names = list(model.names)[1:]
    if not joint_names:
        raise RobotFileError(f"{path or 'URDF string'} has no moving joint: nothing to control")
    for name in prescribed:
        if name not in joint_names:
            raise JointNotFound(name, joint_names)
    controlled = tuple(n for n in joint_names if n not in prescribed)
    payload_frame, frame_note = _payload_frame(urdf_file.parse(original, path), payload_frame,
                                               path)
    if model.frames[frame_index(model, payload_frame)].parentJoint == 0:
        raise FrameNotFound(payload_frame, [f.name for f in model.frames if f.parentJoint > 0],
                            "is fixed to the world and carries nothing; choose a frame on a "
                            "moving link")
    _check_moving_mass(model, urdf_file.child_links(root))
    urdf_file.check_position_limits(position_limits(model, controlled))
    source_info = {
        "name": "<string>" if path is None else str(source),
        "path": str(path) if path else "<string>",
        "sha256": hashlib.sha256(original.encode()).hexdigest(),
        "package_dirs": [str(d) for d in dirs],
        "xacro_args": dict(xacro_args or {}),
        "locked_joints": dict(locked_joints or {}),
        "joint_limits": {k: list(v) for k, v in (joint_limits or {}).items()},
        "warnings": notes,
        "payload_frame": frame_note,
        "inertia_check": inertia_check,
    }
    shipped = path is not None and path.parent == urdf_file.models_dir().resolve()
    _rotor_parameters(model, source, path)
    table = _motors(model, controlled, motors or {}, envelope or ("dc" if shipped else "box"))
    source_info["motors_given"] = [n for n, given in (motors or {}).items()
                                   if _limits_given(given, n)]  # the user's limits, not the file's
    for name, armature in zip(table.names, table.armature):
        model.armature[model.idx_vs[model.getJointId(name)]] = armature
    return Robot(model, root.get("name", "robot"), text, payload_frame, controlled,
                 tuple(prescribed), table, source_info)


def _payload_frame(root: ET.Element, given: str | None, path: Path | None) -> tuple[str, str]:
    """(the payload frame, how it was chosen): ``given``, else picked from the URDF as written
    (:mod:`frames`; a warning when the pick is not a tool frame)."""
    if given is not None:
        return given, "given"
    name, why = frames.payload_frame(root)
    if name.rsplit("/", 1)[-1] not in frames.TOOL_FRAMES:
        warnings.warn(f"{path or 'URDF'}: no payload_frame given: '{name}' carries the load "
                      f"({why})", RobotFileWarning, stacklevel=3)
    return name, f"not given: {why}"


class RobotFileWarning(UserWarning):
    """Something in a robot file that was kept or ignored rather than refused."""


def _rotor_parameters(model: pin.Model, source, path: Path | None) -> None:
    """example-robot-data's SRDF rotor inertia and gear ratio (model.rotorInertia,
    model.rotorGearRatio), when the robot ships them."""
    import example_robot_data as erd

    name = str(source)
    if path is None or name not in erd.ROBOTS:
        return
    srdf = urdf_file.example_robot_files(name)[2]
    if srdf is not None and srdf.exists() and "rotor_params" in srdf.read_text():
        pin.loadRotorParameters(model, str(srdf), False)


def _check_moving_mass(model: pin.Model, children: Mapping[str, str]) -> None:
    """Every moving joint must move some mass, or M(q) is singular."""
    subtree_mass = np.array([inertia.mass for inertia in model.inertias])
    for j in range(model.njoints - 1, 0, -1):
        subtree_mass[model.parents[j]] += subtree_mass[j]
    for j in range(1, model.njoints):
        if not subtree_mass[j] > 0:
            link = children.get(model.names[j], "?")
            raise InertiaError(
                f"joint '{model.names[j]}' moves no mass: link '{link}' and everything beyond it "
                "have no <inertial>, so M(q) is singular; add an <inertial> to that link, or lock "
                f"the joint ([robot] locked_joints = {{ {model.names[j]} = 0.0 }})")


def _motors(model: pin.Model, controlled, table: Mapping, envelope: EnvelopeKind) -> Motors:
    """Each controlled joint's motor: ``table``'s spec (or a ``envelope`` spec), its missing
    fields taken from the URDF and SRDF values of that joint."""
    joint_names = list(model.names)[1:]
    for name in table:
        if name not in joint_names:
            raise JointNotFound(name, joint_names)
    specs = {}
    for name in controlled:
        iv = model.idx_vs[model.getJointId(name)]
        file = {"effort": float(model.upperEffortLimit[iv]),
                "velocity": float(model.upperVelocityLimit[iv]),
                "viscous_friction": float(model.damping[iv]),
                "coulomb_friction": float(model.friction[iv]),
                "rotor_inertia": float(model.rotorInertia[iv]),
                "gear_ratio": float(model.rotorGearRatio[iv])}
        if file["gear_ratio"] <= 0:  # an SRDF's gear_ratio 0: no drivetrain (N^2 J_m = 0 too)
            file |= {"gear_ratio": 1.0, "rotor_inertia": 0.0}
        given = table.get(name)
        spec = MotorSpec(envelope) if given is None else MotorSpec.of(given, name)
        specs[name] = spec.filled(file)
    return Motors.of(specs)


LIMIT_FIELDS = ("stall_torque", "no_load_speed", "effort", "velocity", "peak_torque",
                "rated_speed", "rated_torque", "speed_limit")  # a MotorSpec's torque, speed


def _limits_given(given, name: str) -> bool:
    """A motor given with its own torque or speed limit (not only friction or a rotor)."""
    spec = MotorSpec.of(given, name)
    return any(getattr(spec, k) is not None for k in LIMIT_FIELDS)


def _set_limits(model: pin.Model, name: str, limits) -> None:
    names = list(model.names)[1:]
    if name not in names:
        raise JointNotFound(name, names)
    try:
        lower, upper = (float(x) for x in limits)
    except (TypeError, ValueError):
        raise JointLimitError(f"joint '{name}': joint_limits must be (lower, upper), got "
                              f"{limits!r}") from None
    j = model.getJointId(name)
    if model.nqs[j] != model.nvs[j]:
        raise JointLimitError(f"joint '{name}' is continuous and has no position range; make it "
                              "revolute in the URDF to limit it")
    iq = model.idx_qs[j]
    model.lowerPositionLimit[iq], model.upperPositionLimit[iq] = lower, upper
