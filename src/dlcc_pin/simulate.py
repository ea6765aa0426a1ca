"""Closed-loop simulation: the full Pinocchio plant (payload attached) under a sampled controller.

The controller runs every ``control_period`` with zero-order hold; the plant is integrated by
fixed-step RK4 (step ``dt``). A prescribed base follows its motion: its accelerations (sampled at
dt/2) drive the RK4 stages, its positions and velocities are its samples after every step, and
the controlled joints obey  M_cc qdd_c = tau_c - [M_cb a_b + h_c(q, v)].
"""

from __future__ import annotations

import json
import math
import platform
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path

import numpy as np
import pinocchio as pin

from .base import BaseMotion
from .errors import ControllerError, SimulationDiverged, TaskError
from .ik import DesiredTrajectory
from .linalg import index, joint_block, spd_solve
from .robot import Robot, frame_index
from .sdc import SDCModel
from .sdre import Controller
from .zmp import along, margins, support_polygons


@dataclass(frozen=True)
class SimSettings:
    """Integration step and control period (s); ``saturate`` clips torques to the envelope."""

    dt: float = 1e-3
    control_period: float = 1e-3
    saturate: bool = False
    max_joint_error: float = np.pi  # rad: larger is divergence
    max_speed_factor: float = 10.0  # a joint faster than this times its no-load speed is runaway
    max_mode_period: float = 1.0  # refuse |lambda|_max * control_period above this

    def __post_init__(self):
        if not (self.dt > 0 and self.control_period > 0):
            raise TaskError(f"dt {self.dt} s and control period {self.control_period} s must be > 0")
        _ = self.substeps

    @property
    def substeps(self) -> int:
        n = int(round(self.control_period / self.dt))
        if n < 1 or abs(n * self.dt - self.control_period) > 1e-12:
            raise TaskError(f"control period {self.control_period} s must be a whole number of "
                            f"integration steps {self.dt} s")
        return n


@dataclass
class SimResult:
    """Every signal at the control instants, and what produced them.

    Arrays: t (K,), q (K, nq), v, a (K, nv), tau, tau_ff, lower, upper (K, nc), x, x_des (K, 3),
    error (K,) (eq. 23, m), zmp (K, 2) and zmp_margin (K,) when contacts were given.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    tau_ff: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    x: np.ndarray
    x_des: np.ndarray
    error: np.ndarray
    zmp: np.ndarray | None = None
    zmp_margin: np.ndarray | None = None
    support: np.ndarray | None = None
    status: str = "completed"
    info: dict = field(default_factory=dict)

    ARRAYS = ("t", "q", "v", "a", "tau", "tau_ff", "lower", "upper", "x", "x_des", "error", "zmp",
              "zmp_margin", "support")

    def save(self, stem: str | Path) -> tuple[Path, Path]:
        """Write ``stem.npz`` (signals) and ``stem.json`` (status and settings)."""
        stem = Path(stem)
        arrays = {k: getattr(self, k) for k in self.ARRAYS if getattr(self, k) is not None}
        np.savez_compressed(stem.with_suffix(".npz"), **arrays)
        stem.with_suffix(".json").write_text(json.dumps({"status": self.status, "info": self.info},
                                                        indent=2, default=jsonable))
        return stem.with_suffix(".npz"), stem.with_suffix(".json")

    @classmethod
    def load(cls, stem: str | Path) -> SimResult:
        stem = Path(stem)
        with np.load(stem.with_suffix(".npz")) as z:
            arrays = {k: z[k] for k in z.files}
        meta = json.loads(stem.with_suffix(".json").read_text())
        return cls(**arrays, status=meta["status"], info=meta["info"])


def jsonable(obj):
    """json.dumps default for numpy arrays and scalars."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot store {type(obj).__name__} in JSON")


def provenance(robot: Robot) -> dict:
    """What produced a result: robot file hash, payload, package versions."""
    import scipy

    from . import __version__

    return {
        "robot": robot.name,
        "urdf_sha256": robot.source["sha256"],
        "urdf_path": robot.source["path"],
        "payload": asdict(robot.payload) if robot.payload else None,
        "versions": {"dlcc_pin": __version__, "pinocchio": pin.__version__,
                     "numpy": np.__version__, "scipy": scipy.__version__,
                     "python": platform.python_version()},
    }


class Plant:
    """The robot as it moves: RK4 on every joint, the prescribed ones driven by ``base``.

    Sample i of ``base`` is at time i dt / 2: its accelerations drive the RK4 stages, and its
    positions and velocities replace the integrated ones after every step.
    """

    def __init__(self, robot: Robot, dt: float, base: BaseMotion | None = None):
        self.model, self.data = robot.model, robot.model.createData()
        self.ic, self.ip = index(robot.ic), index(robot.ip)
        self.fixed = len(robot.ip) == 0
        self.dt = dt
        self.block = joint_block(robot.ic)
        if self.fixed:
            return
        if base is None:
            raise TaskError(f"'{robot.name}' has prescribed joints: give their motion (base)")
        self.base_q, self.base_v = base.q, base.v
        self.base_a = np.zeros((len(base.t), self.model.nv))  # controlled entries stay zero
        self.base_a[:, self.ip] = base.a

    def acceleration(self, q, v, tau_c, i: int) -> np.ndarray:
        """Full acceleration (nv,) at base sample i: the base's given, the controlled computed."""
        if self.fixed:
            return pin.aba(self.model, self.data, q, v, tau_c)
        a = self.base_a[i]
        bias = pin.rnea(self.model, self.data, q, v, a)[self.ic]  # M_cb a_b + h_c
        M = pin.crba(self.model, self.data, q)[self.block]
        out = a.copy()
        out[self.ic] = spd_solve(M, tau_c - bias)
        return out

    def step(self, q, v, tau_c, i: int, a1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) one RK4 step dt after base sample i, from the acceleration a1 at (q, v)."""
        model, h = self.model, self.dt
        half, sixth = 0.5 * h, h / 6
        q2, v2 = pin.integrate(model, q, half * v), v + half * a1
        a2 = self.acceleration(q2, v2, tau_c, i + 1)
        q3, v3 = pin.integrate(model, q, half * v2), v + half * a2
        a3 = self.acceleration(q3, v3, tau_c, i + 1)
        q4, v4 = pin.integrate(model, q, h * v3), v + h * a3
        a4 = self.acceleration(q4, v4, tau_c, i + 2)
        q_new = pin.integrate(model, q, sixth * (v + v4 + 2 * (v2 + v3)))
        v_new = v + sixth * (a1 + a4 + 2 * (a2 + a3))
        if not self.fixed:
            q_new[self.ip], v_new[self.ip] = self.base_q[i + 2], self.base_v[i + 2]
        return q_new, v_new


def simulate(plant_robot: Robot, controller: Controller, model: SDCModel,
             desired: DesiredTrajectory, settings: SimSettings = SimSettings(),
             base: BaseMotion | None = None, contacts: list[str] | None = None,
             monitor=None, monitor_every: int = 100) -> SimResult:
    """Run the closed loop along ``desired`` (sampled at the control period).

    Args:
        plant_robot: the robot as it is (with its payload).
        controller, model: the controller and the SDC model it uses (its own robot model).
        desired: desired motion at the control instants.
        base: prescribed base motion at dt/2 (required when the robot has prescribed joints).
        contacts: frame names of the floor contacts, for the ZMP and its margin.
        monitor: optional ``monitor(rows) -> str | None``, called with the rows (a SimResult,
            with the ZMP when contacts are given) recorded since its last call, every
            ``monitor_every`` control steps and at the end; a string stops the run there (its text
            becomes the status). The result is these rows joined.

    Raises:
        SimulationDiverged: NaN, or a joint error above ``settings.max_joint_error``.
    """
    nsub = settings.substeps
    _check_grids(desired, settings, plant_robot, base, nsub)
    plant = Plant(plant_robot, settings.dt, base)
    motors, ic = plant_robot.motors, plant.ic
    K = len(desired.t)
    nq, nv, nc = plant.model.nq, plant.model.nv, len(plant_robot.ic)
    rec = {"q": np.empty((K, nq)), "v": np.empty((K, nv)), "a": np.empty((K, nv)),
           "x": np.empty((K, 3)), "tau": np.empty((K, nc)), "tau_ff": np.empty((K, nc))}
    q, v = desired.q[0].copy(), desired.v[0].copy()
    fid = plant_robot.frame_id
    status, n, checked, chunks = "completed", K, 0, []

    def chunk(start: int, stop: int) -> SimResult:  # rows start..stop-1, ZMP included, kept
        rows = _rows(rec, desired, motors, ic, start, stop)
        if contacts:
            add_zmp(rows, plant_robot, contacts)
        chunks.append(rows)
        return rows

    _check_rate(controller, model, desired, settings)
    controller.check_grid(desired.t)
    speed_limit = (settings.max_speed_factor * motors.no_load_speed).tolist()
    rec["tau_ff"][:] = [model.feedforward(*d) for d in zip(desired.q, desired.v, desired.a)]
    for k in range(K):
        qd, vd, ad = desired.q[k], desired.v[k], desired.a[k]
        e = model.error(q, v, qd, vd)
        _check_divergence(e, v[ic], model.nc, motors, speed_limit, settings, desired.t[k])
        tau = rec["tau_ff"][k] + controller.feedback(k, e, partial(model.matrices, q, v, qd, vd, ad))
        if settings.saturate:
            tau = np.clip(tau, *motors.bounds(v[ic]))
        step = 2 * k * nsub
        acc = plant.acceleration(q, v, tau, step)
        pin.forwardKinematics(plant.model, plant.data, q)
        x = pin.updateFramePlacement(plant.model, plant.data, fid).translation
        rec["q"][k], rec["v"][k], rec["a"][k], rec["x"][k] = q, v, acc, x
        rec["tau"][k] = tau
        if monitor is not None and (k + 1 - checked == monitor_every or k == K - 1):
            reason, checked = monitor(chunk(checked, k + 1)), k + 1
            if reason:
                status, n = f"stopped: {reason}", k + 1
                break
        if k == K - 1:
            break
        for sub in range(nsub):  # the first stage of the first step is the recorded acc
            a1 = acc if sub == 0 else plant.acceleration(q, v, tau, step + 2 * sub)
            q, v = plant.step(q, v, tau, step + 2 * sub, a1)
    if checked < n:
        chunk(checked, n)
    result = _joined(chunks)
    result.status = status
    result.info = {"settings": asdict(settings), "controller": controller.settings(),
                   "feedforward": model.feedforward_kind,
                   "controller_knows_payload": model.robot.payload == plant_robot.payload,
                   "fallbacks": controller.fallbacks, "provenance": provenance(plant_robot)}
    return result


def _rows(rec: dict, desired: DesiredTrajectory, motors, ic, start: int, stop: int) -> SimResult:
    """The records of control steps start..stop-1 as a SimResult, with their torque envelope
    (at the recorded speeds) and tracking error."""
    x, x_des, v = rec["x"][start:stop], desired.x_task[start:stop].copy(), rec["v"][start:stop]
    lower, upper = motors.bounds(v[:, ic])
    return SimResult(desired.t[start:stop].copy(), rec["q"][start:stop], v, rec["a"][start:stop],
                     rec["tau"][start:stop], rec["tau_ff"][start:stop], lower, upper, x, x_des,
                     np.linalg.norm(x - x_des, axis=1))


def _joined(parts: list[SimResult]) -> SimResult:
    """One SimResult of consecutive parts; an optional array is kept when every part has it with
    one shape per row."""
    arrays = {}
    for name in SimResult.ARRAYS:
        values = [getattr(part, name) for part in parts]
        kept = all(v is not None for v in values) and len({v.shape[1:] for v in values}) == 1
        arrays[name] = np.concatenate(values) if kept else None
    return SimResult(**arrays)


def _check_divergence(e, speed, nc, motors, speed_limit: list, settings: SimSettings,
                      t: float) -> None:
    """Raise SimulationDiverged on a NaN or too large joint error, or a runaway joint speed.

    The test that passes runs on Python floats: at a few entries numpy's reductions cost ~1 us
    each, more than the whole test.
    """
    err = e.tolist()
    if (max(map(abs, err[:nc])) <= settings.max_joint_error and math.isfinite(sum(err))
            and all(abs(s) <= limit for s, limit in zip(speed.tolist(), speed_limit))):
        return
    worst = np.abs(e[:nc]).max()
    if not (worst <= settings.max_joint_error and np.isfinite(e).all()):
        raise SimulationDiverged(t, f"joint error {worst:.3g} rad (NaN or beyond max_joint_error)")
    j = int(np.argmax(np.abs(speed) / speed_limit))
    raise SimulationDiverged(t, f"joint '{motors.names[j]}' runs away at {speed[j]:.3g} rad/s "
                             f"({settings.max_speed_factor:g} x its no-load speed)")


def _check_grids(desired, settings, robot, base, nsub):
    step = desired.t[1] - desired.t[0]
    if abs(step - settings.control_period) > 1e-9:
        raise TaskError(f"the desired trajectory is sampled every {step} s; the control period is "
                        f"{settings.control_period} s: sample it at the control period")
    if len(robot.ip):
        need = 2 * (len(desired.t) - 1) * nsub + 1
        if base is None or len(base.t) != need:
            raise TaskError(f"a robot with a prescribed base needs its motion at dt/2 "
                            f"({need} samples); got {0 if base is None else len(base.t)}")


def _check_rate(controller: Controller, model: SDCModel, desired, settings: SimSettings) -> None:
    """A zero-order hold cannot follow modes much faster than 1 / control_period: say so."""
    A, B = model.matrices(desired.q[0], desired.v[0], desired.q[0], desired.v[0], desired.a[0])
    fastest = controller.fastest_mode(A, B)
    if fastest * settings.control_period > settings.max_mode_period:
        limit = settings.max_mode_period / fastest
        raise ControllerError(
            f"the closed loop's fastest mode, |lambda| = {fastest:.0f} rad/s, is too fast for a "
            f"control period of {settings.control_period * 1e3:g} ms; use a period <= "
            f"{limit * 1e3:.2g} ms or soften the gains (larger R / r_scale)")


def add_zmp(result: SimResult, robot: Robot, contacts: list[str]) -> None:
    """Fill result.zmp, zmp_margin and support from its q, v, a on ``robot`` (contact frames)."""
    model, data = robot.model, robot.model.createData()
    ids = [frame_index(model, name) for name in contacts]
    numerators, verticals, points = along(model, data, result.q, result.v, result.a, ids)
    result.zmp = numerators / verticals[:, None]
    polys = support_polygons(points)
    result.zmp_margin = margins(result.zmp, polys)
    same_shape = isinstance(polys, np.ndarray) or len({len(p) for p in polys}) == 1
    result.support = np.asarray(polys) if same_shape else None
