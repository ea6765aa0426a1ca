"""The maker-style static rated payload: the worst case over the reachable workspace.

Held at rest, the joint torque is affine in the payload mass m (a point mass, or any payload
scaled by its mass, at the payload frame): tau(q, m) = g(q) + m tau_1(q), with tau_1 the gravity
torque of 1 kg of the payload (Pinocchio's joint-torque regressor times its dynamic parameters,
:func:`bounds.payload_regressor`). At each pose the largest m with |tau_i| <= limit_i on every
joint is a closed-form minimum over joints; the rating is the smallest of those over the poses
within the joint limits: thousands sampled, the worst refined locally (the binding joint's
closed-form capacity minimized inside the limits). The arm is mounted upright (the model's gravity).

The torque basis says which limit: ``peak`` the motors' torque at rest (a URDF's ``effort``,
a peak torque for every maker checked), ``continuous`` the continuous (rated) torques.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy.optimize import minimize

from ..errors import MotorDataError, WorkTooLarge
from ..model.payload import Payload
from ..model.robot import Robot
from .bounds import payload_parameters, payload_regressor

Basis = Literal["peak", "continuous"]
BASES = ("peak", "continuous")
SAMPLES = 4000  # poses sampled uniformly within the joint limits
MAX_SAMPLES = 10**6  # a million poses: about 10 s of gravity terms and 50 MB of angles
REFINED = 8  # the worst samples refined locally
REBINDS = 4  # refinements of one start while the binding joint changes
FREE_RANGE = (-np.pi, np.pi)  # rad: the range sampled for a joint without position limits


@dataclass(frozen=True)
class StaticRating:
    """The static rated payload over the workspace, and where it binds.

    Attributes:
        mass: rated payload (kg): the smallest per-pose capacity found, refined.
        basis: ``peak`` or ``continuous``: the torque limits used.
        payload_frame: the frame that carries the payload.
        com: the payload's centre of mass in the payload frame (m).
        pose: the worst pose, controlled joint name -> angle (rad, or m for a prismatic joint).
        binding_joint: the joint at its limit there.
        sampled_min: the smallest capacity among the samples (kg), before refinement.
        p5, median: 5th percentile and median of the capacity over the samples (kg).
        samples: the number of poses sampled.
        angles, capacity: the sampled poses (samples, nc) and each one's capacity (kg), not
            recorded by :meth:`as_dict`.
    """

    mass: float
    basis: Basis
    payload_frame: str
    com: tuple[float, float, float]
    pose: dict[str, float]
    binding_joint: str
    sampled_min: float
    p5: float
    median: float
    samples: int
    angles: np.ndarray = field(default=None, repr=False, compare=False)
    capacity: np.ndarray = field(default=None, repr=False, compare=False)

    def as_dict(self) -> dict:
        return {"mass": self.mass, "basis": self.basis, "payload_frame": self.payload_frame,
                "com": list(self.com), "pose": dict(self.pose),
                "binding_joint": self.binding_joint, "sampled_min": self.sampled_min,
                "p5": self.p5, "median": self.median, "samples": self.samples}


@dataclass(frozen=True)
class LoadDiagram:
    """Rated payload (kg) against the centre-of-mass offset: ``mass[i, j]`` at ``axial[i]`` m
    along the payload frame's z axis (the flange axis) and ``radial[j]`` m along its x axis."""

    axial: tuple[float, ...]
    radial: tuple[float, ...]
    mass: np.ndarray
    basis: Basis

    def as_dict(self) -> dict:
        return {"axial": list(self.axial), "radial": list(self.radial),
                "mass": self.mass.tolist(), "basis": self.basis}


def torque_limits(robot: Robot, basis: Basis = "peak",
                  continuous: Mapping[str, float] | None = None) -> np.ndarray:
    """Per controlled joint, the torque (N m) the rating holds on ``basis``: ``peak`` the
    motors' torque at rest (a URDF's effort); ``continuous`` the ``continuous`` table
    ``{joint: N m}``, else the motors' ``rated_torque``."""
    if basis not in BASES:
        raise MotorDataError(f"torque basis '{basis}' is not one of {', '.join(BASES)}")
    if basis == "peak":
        return np.asarray(robot.motors.torque_scale, float)
    rated = np.asarray(robot.motors.rated_torque, float)
    if continuous is not None:
        unknown = sorted(set(continuous) - set(robot.controlled))
        if unknown:
            raise MotorDataError(f"continuous torque given for '{unknown[0]}', not a controlled "
                                 f"joint; controlled joints are: {', '.join(robot.controlled)}")
        rated = np.array([float(continuous.get(n, r)) for n, r in zip(robot.controlled, rated)])
    missing = [n for n, r in zip(robot.controlled, rated) if not (np.isfinite(r) and r > 0)]
    if missing:
        raise MotorDataError(f"the continuous basis needs a continuous torque (> 0 N m) on every "
                             f"controlled joint; none for {', '.join(missing)}: give rated_torque "
                             "in [robot.motors] or choose the peak basis")
    return rated


def joint_ranges(robot: Robot) -> np.ndarray:
    """(nc, 2) the position range of each controlled joint (FREE_RANGE where it has none)."""
    limited = {name: (lo, hi) for name, _, lo, hi in robot.position_limits()}
    return np.array([limited.get(name, FREE_RANGE) for name in robot.controlled], float)


def check_samples(count: int) -> None:
    """Refuse more than MAX_SAMPLES poses."""
    if count > MAX_SAMPLES:
        raise WorkTooLarge(f"`samples` {count} poses is more than {MAX_SAMPLES:,}: the rating's "
                           "worst pose is found by refining the worst samples, not by more of "
                           f"them; give at most {MAX_SAMPLES:,}")


def sample_angles(robot: Robot, count: int, seed: int = 0) -> np.ndarray:
    """(count, nc) controlled-joint values: the neutral pose (for most arms stretched out or
    upright), then uniform within the joint ranges (:func:`check_samples`)."""
    check_samples(count)
    ranges = joint_ranges(robot)
    rng = np.random.default_rng(seed)
    drawn = rng.uniform(ranges[:, 0], ranges[:, 1], size=(max(count - 1, 0), len(ranges)))
    neutral = np.clip(robot.neutral()[_q_index(robot)], ranges[:, 0], ranges[:, 1])
    return np.vstack([neutral, drawn])


def _q_index(robot: Robot) -> np.ndarray:
    return np.array([robot.model.idx_qs[robot.model.getJointId(n)] for n in robot.controlled])


def per_pose(tau0: np.ndarray, tau1: np.ndarray, limit: np.ndarray):
    """(capacity kg (K,), binding joint index (K,)): per pose the largest m >= 0 with
    |tau0 + m tau1| <= limit on every joint (0 where already over without payload)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        each = np.where(tau1 > 0, (limit - tau0) / tau1,
                        np.where(tau1 < 0, (-limit - tau0) / tau1, np.inf))
    each = np.where(np.abs(tau0) > limit, 0.0, np.maximum(each, 0.0))
    joint = np.argmin(each, axis=1)
    return each[np.arange(len(each)), joint], joint


class _Held:
    """The gravity terms of a robot at rest: g(q) and the payload regressor, at given angles."""

    def __init__(self, robot: Robot):
        self.robot = robot

    def terms(self, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        qs = np.array([self.robot.configuration(a) for a in angles])
        zeros = np.zeros((len(qs), self.robot.model.nv))
        return payload_regressor(self.robot, qs, zeros, zeros)


def held_torque(robot: Robot, angles: np.ndarray, payload: Payload) -> np.ndarray:
    """(nc,) the controlled joints' torque (N m) holding ``payload`` (its mass included) at
    rest at ``angles``."""
    tau0, Y = _Held(robot).terms(np.asarray(angles, float)[None])
    return tau0[0] + Y[0] @ payload_parameters(robot, payload)


def _refine(held: _Held, start: np.ndarray, params: np.ndarray, limit: np.ndarray,
            ranges: np.ndarray) -> tuple[float, np.ndarray]:
    """A local minimum of the per-pose capacity from ``start``: the capacity is the smallest of
    one smooth function per joint, so the binding joint's is minimized (L-BFGS-B inside
    ``ranges``), again while the binding joint changes; (capacity kg, angles)."""

    def capacity(x):
        tau0, Y = held.terms(np.clip(x, ranges[:, 0], ranges[:, 1])[None])
        cap, joint = per_pose(tau0, Y @ params, limit)
        return float(cap[0]), int(joint[0])

    def joint_capacity(x, j):
        tau0, Y = held.terms(np.clip(x, ranges[:, 0], ranges[:, 1])[None])
        tau1 = Y @ params
        return float(per_pose(tau0[:, [j]], tau1[:, [j]], limit[[j]])[0][0])

    best, joint = capacity(start)
    x = start
    for _ in range(REBINDS):
        found = minimize(joint_capacity, x, args=(joint,), method="L-BFGS-B", bounds=ranges,
                         options={"ftol": 1e-15, "gtol": 1e-10, "maxiter": 200})
        mass, now = capacity(found.x)
        if not mass < best:
            break
        best, x = mass, np.clip(found.x, ranges[:, 0], ranges[:, 1])
        if now == joint:
            break
        joint = now
    return best, x


def _rate(held: _Held, angles, tau0, Y, payload: Payload, limit, basis, refined: int,
          seeds=()) -> StaticRating:
    """The rating from the samples' gravity terms: the worst ``refined`` samples, and ``seeds``
    (angles), refined."""
    robot, ranges = held.robot, joint_ranges(held.robot)
    params = payload_parameters(robot, payload)
    cap, _ = per_pose(tau0, Y @ params, limit)
    best_mass, best_x = float(cap.min()), angles[int(np.argmin(cap))]
    starts = [angles[k] for k in np.argsort(cap)[:refined]] + list(seeds if refined else ())
    for start in starts:
        mass, x = _refine(held, start, params, limit, ranges)
        if mass < best_mass:
            best_mass, best_x = mass, x
    t0, Yb = held.terms(best_x[None])
    _, joint = per_pose(t0, Yb @ params, limit)
    return StaticRating(best_mass, basis, robot.payload_frame, tuple(map(float, payload.com)),
                        dict(zip(robot.controlled, map(float, best_x))),
                        robot.controlled[int(joint[0])], float(cap.min()),
                        float(np.percentile(cap, 5)), float(np.median(cap)), len(cap),
                        angles, cap)


def worst_poses(found: StaticRating, count: int, spacing: float) -> list[np.ndarray]:
    """Up to ``count`` distinct bad poses (angles): the refined worst, then the worst samples
    each at least ``spacing`` (rad, Euclidean over the controlled joints) from those taken."""
    taken = [np.array(list(found.pose.values()))]
    for k in np.argsort(found.capacity):
        if len(taken) >= count:
            break
        if min(np.linalg.norm(found.angles[k] - t) for t in taken) >= spacing:
            taken.append(found.angles[k])
    return taken[:count]


def static_rating(robot: Robot, payload: Payload | None = None, *, basis: Basis = "peak",
                  continuous: Mapping[str, float] | None = None, samples: int = SAMPLES,
                  refined: int = REFINED, seed: int = 0,
                  angles: np.ndarray | None = None) -> StaticRating:
    """The static rated payload of ``robot`` (:class:`StaticRating`).

    Args:
        payload: its shape and centre of mass (its mass is what is rated); a point mass at the
            payload frame by default.
        basis, continuous: the torque limits (:func:`torque_limits`).
        samples, seed: poses sampled (:func:`sample_angles`); ``angles`` (K, nc) instead.
        refined: how many of the worst samples are refined locally (0: sampling alone).
    """
    limit = torque_limits(robot, basis, continuous)
    held = _Held(robot)
    angles = sample_angles(robot, samples, seed) if angles is None else np.asarray(angles, float)
    tau0, Y = held.terms(angles)
    return _rate(held, angles, tau0, Y, payload or Payload(1.0), limit, basis, refined)


def load_diagram(robot: Robot, axial: Sequence[float] = (0.0, 0.05, 0.1, 0.15, 0.2),
                 radial: Sequence[float] = (0.0, 0.05, 0.1), *, basis: Basis = "peak",
                 continuous: Mapping[str, float] | None = None, samples: int = SAMPLES,
                 refined: int = REFINED, seed: int = 0) -> LoadDiagram:
    """The rated payload of a point mass offset ``axial`` m along the payload frame's z axis and
    ``radial`` m along its x axis (every pair; the samples' gravity terms computed once, and
    each pair's refinement also started from the worst poses of its neighbours before it)."""
    limit = torque_limits(robot, basis, continuous)
    held = _Held(robot)
    angles = sample_angles(robot, samples, seed)
    tau0, Y = held.terms(angles)
    mass, worst = np.empty((len(axial), len(radial))), {}
    for i, a in enumerate(axial):  # each offset's refinement also starts from its neighbours'
        for j, r in enumerate(radial):
            seeds = [worst[k] for k in ((i - 1, j), (i, j - 1)) if k in worst]
            found = _rate(held, angles, tau0, Y, Payload(1.0, (float(r), 0.0, float(a))), limit,
                          basis, refined, seeds)
            mass[i, j] = found.mass
            worst[i, j] = np.array(list(found.pose.values()))
    return LoadDiagram(tuple(map(float, axial)), tuple(map(float, radial)), mass, basis)
