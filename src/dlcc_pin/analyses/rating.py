"""The maker-style rated payload of an arm: static over the workspace, then a test cycle.

1. Static (:func:`capacity.rating.static_rating`): the worst case held at rest over the poses
   within the joint limits, sampled and refined, in closed form.
2. Dynamic: at the static worst pose and the next CYCLE_POSES - 1 worst distinct ones (samples
   at least CYCLE_SPACING rad apart), one standard short motion in the spirit of ISO 9283's
   test cycles, judged in closed loop by the DLCC search (:func:`capacity.search.search`) of the
   case with its task replaced by the cycle. The cycle: every controlled joint moves by
   :func:`files.scaffold.joint_move_size` (the size of ``dlcc init``'s joint
   move) and arrives at the worst pose, from the side that makes its braking add to the gravity
   torque it holds there, rest to rest on the case's timing law (quintic by default), timed so
   that the fastest joint peaks at SPEED_SHARE of its speed limit, then the case's hold at the
   worst pose. The rest of the speed is the feedback's. The controller is the case's, with the
   inverse-dynamics feedforward whatever the case chose (an SDRE or LQR law): with a gravity
   feedforward the other joints' braking spins a tool-turning joint, which a joint task leaves
   almost unweighted (no orientation is held), past its speed limit with no payload at all
   (the UR5's wrist 3): a tuning's failure, not the arm's. A move this short at that
   speed is the hardest braking at the pose where gravity already binds. The dynamic rated
   payload is the smallest DLCC over the cycles.
3. The load diagram (:func:`capacity.rating.load_diagram`): the static rated payload against
   the centre-of-mass offset along the flange axis and radially, up to DIAGRAM_SHARE of the
   reach.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from ..capacity import rating
from ..capacity.search import search
from ..errors import DlccError
from ..files.case_schema import DEFAULT_HOLD
from ..files.scaffold import JOINT_MOVE_MAX, JOINT_MOVE_SHARE, joint_move_size
from ..files.spec import CaseSpec
from ..model.survey import chain_reach
from ..progress import SILENT, Progress
from ..provenance import provenance

log = logging.getLogger(__name__)

CYCLE_POSES = 3  # the static worst pose and the next worst distinct ones
CYCLE_SPACING = 1.0  # rad: distinct poses differ by this much (Euclidean over the joints)
CYCLE_MARGIN = 0.05  # rad: the cycle's end pose this far inside every joint range
QUINTIC_PEAK = 1.875  # the peak speed of a quintic rest-to-rest move: 1.875 x distance / time
CYCLE_FEEDFORWARD = "inverse_dynamics"  # the nominal model's torque along the cycle (below)
MODEL_LAWS = ("exact", "series", "lqr")  # the laws that take a feedforward setting
SPEED_SHARE = 0.3  # of the speed limit at the peak; the rest is the feedback's (below)
PEAK_KEYS = {"envelope", "stall_torque", "effort", "peak_torque", "gear_ratio", "efficiency",
             "side"}  # the [robot.motors.<joint>] keys that change the torque at rest
DIAGRAM_AXIAL, DIAGRAM_RADIAL = 5, 3  # offsets in the load diagram, from 0
DIAGRAM_SHARE = 0.25  # of the reach: the largest offset in the load diagram
DIAGRAM_SAMPLES, DIAGRAM_REFINED = 1000, 1  # each offset is also refined from its neighbours' worst


@dataclass(frozen=True)
class Cycle:
    """One test cycle and its DLCC.

    Attributes:
        pose: the worst pose it ends at (joint name -> rad).
        start: where it starts (joint name -> rad).
        duration: the move's time (s), before the hold.
        static: the static capacity at ``pose`` (kg).
        dlcc: the cycle's DLCC (kg); nan when the case could not be built or searched.
        binding: the constraint that binds at the DLCC, and its joint.
        binding_joint: that joint ("" when the constraint has none).
        simulations: closed-loop runs the search took.
        error: why there is no DLCC ("" when there is one).
    """

    pose: dict
    start: dict
    duration: float
    static: float
    dlcc: float = float("nan")
    binding: str = ""
    binding_joint: str = ""
    simulations: int = 0
    error: str = ""

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class Rated:
    """The rating of one arm (see the module docstring)."""

    robot: str
    static: rating.StaticRating
    cycles: list[Cycle]
    diagram: rating.LoadDiagram
    basis_source: str  # what the basis's torques are, in words
    provenance: dict = field(default_factory=dict)

    @property
    def dynamic(self) -> Cycle | None:
        """The cycle with the smallest DLCC (None when none has one)."""
        done = [c for c in self.cycles if np.isfinite(c.dlcc)]
        return min(done, key=lambda c: c.dlcc) if done else None

    def summary(self, maker: dict | None = None) -> str:
        """The printed lines: static and dynamic rated payload, where each binds, the maker's."""
        s, worst = self.static, self.dynamic
        pose = ", ".join(f"{n} {a:.3f}" for n, a in s.pose.items())
        lines = [f"rated payload {s.mass:.3f} kg static ({s.basis} basis: {self.basis_source})"
                 + (f", {worst.dlcc:.3f} kg on the test cycle" if worst else
                    ", no test cycle ran: see rating.json"),
                 f"static: binding {s.binding_joint} at {pose} (rad); over {s.samples} poses "
                 f"the 5th percentile is {s.p5:.3f} kg, the median {s.median:.3f} kg"]
        if worst:
            lines.append(f"test cycle: binding {worst.binding} (of {len(self.cycles)} cycles, "
                         f"{worst.duration:g} s moves)")
        if maker:
            lines.append(f"maker's rating {maker['rated_payload_kg']:g} kg ({maker['model']}): "
                         f"static / maker {maker['static_ratio']:.2f}"
                         + (f", test cycle / maker {maker['dynamic_ratio']:.2f}"
                            if maker.get("dynamic_ratio") is not None else ""))
        return "\n".join(lines)

    def maker(self, sheet) -> dict | None:
        """The catalogue's rating beside this one (``sheet``: a catalogue.RobotSheet), with the
        ratios; None without a rated payload."""
        if sheet is None or sheet.rated_payload_kg is None:
            return None
        kg, worst = float(sheet.rated_payload_kg.value), self.dynamic
        return {"key": sheet.key, "model": sheet.model, "rated_payload_kg": kg,
                "source": sheet.rated_payload_kg.source,
                "rating": sheet.rating.value if sheet.rating else None,
                "static_ratio": self.static.mass / kg,
                "dynamic_ratio": worst.dlcc / kg if worst else None}

    def as_dict(self) -> dict:
        worst = self.dynamic
        return {"robot": self.robot, "rated_payload_kg": self.static.mass,
                "basis": self.static.basis, "basis_source": self.basis_source,
                "payload_frame": self.static.payload_frame, "worst_pose": self.static.pose,
                "binding_joint": self.static.binding_joint, "p5_kg": self.static.p5,
                "median_kg": self.static.median, "static": self.static.as_dict(),
                "dynamic_kg": worst.dlcc if worst else None,
                "dynamic_binding": (f"{worst.binding}" if worst else None),
                "cycles": [c.as_dict() for c in self.cycles],
                "cycle_rule": cycle_rule(), "load_diagram": self.diagram.as_dict(),
                "provenance": self.provenance}


def cycle_rule() -> str:
    """The test cycle in words (recorded with every rating)."""
    return (f"at each of the {CYCLE_POSES} worst distinct poses, every controlled joint moves "
            f"min({JOINT_MOVE_SHARE:g} x its range, {JOINT_MOVE_MAX:g} rad) into the pose, braking "
            f"with its gravity torque, rest to rest, timed so the fastest joint peaks at "
            f"{SPEED_SHARE:.0%} of its speed limit, then the case's hold there")


def basis_source(spec: CaseSpec, basis: str) -> str:
    """What the torques of ``basis`` are for the case ``spec``, in words."""
    if basis == "continuous":
        return "the motors' rated_torque"
    given = sorted(j for j, table in spec.data["robot"].get("motors", {}).items()
                   if set(table) & PEAK_KEYS)
    return "URDF effort" if not given else f"URDF effort, [robot.motors] on {', '.join(given)}"


def inside(robot, pose: np.ndarray) -> np.ndarray:
    """``pose`` (angles) at least CYCLE_MARGIN inside every joint range: a joint whose range
    spans a full turn or more taken to the same angle nearest the range's middle (gravity is the
    same), then clipped, so that the tracking's overshoot is not a position violation."""
    ranges = rating.joint_ranges(robot)
    middle = ranges.mean(axis=1)
    turn = ranges[:, 1] - ranges[:, 0] >= 2 * np.pi
    wrapped = np.where(turn, pose - 2 * np.pi * np.round((pose - middle) / (2 * np.pi)), pose)
    margin = np.minimum(CYCLE_MARGIN, 0.25 * (ranges[:, 1] - ranges[:, 0]))
    return np.clip(wrapped, ranges[:, 0] + margin, ranges[:, 1] - margin)


def cycle_task(robot, pose: np.ndarray, mass: float, payload, hold: float) -> dict:
    """The ``[task]`` of the test cycle ending at ``pose`` (angles) for ``mass`` kg of
    ``payload``: a joint task, as the module docstring says."""
    ranges = rating.joint_ranges(robot)
    size = joint_move_size(ranges)
    held = rating.held_torque(robot, pose, payload.with_mass(mass))
    side = np.where(held >= 0, 1.0, -1.0)  # braking towards +side adds to a torque of that sign
    start = pose + side * size
    outside = (start < ranges[:, 0]) | (start > ranges[:, 1])
    start = np.clip(np.where(outside, pose - side * size, start), ranges[:, 0], ranges[:, 1])
    speed = np.asarray(robot.motors.speed_limit, float)
    duration = float(np.max(QUINTIC_PEAK * np.abs(start - pose) / (SPEED_SHARE * speed)))
    duration = max(round(duration, 3), 0.05)
    return {"kind": "joint", "points": [start.tolist(), pose.tolist()],
            "durations": [duration], "hold": hold}


def cycle_controller(controller: dict) -> dict:
    """The case's ``[controller]`` for the cycle: an SDRE or LQR law with CYCLE_FEEDFORWARD
    whatever the case chose (the cycle is a standard test of the arm and its motors, not of a
    tuning); the classical laws carry their own feedforward."""
    if controller.get("kind", "exact") not in MODEL_LAWS:
        return dict(controller)
    return {**controller, "feedforward": CYCLE_FEEDFORWARD}


def run_cycle(spec: CaseSpec, pose: np.ndarray, static: float,
              progress: Progress = SILENT) -> Cycle:
    """The DLCC of the case with its task replaced by the cycle into ``pose`` (angles), where
    the static capacity is ``static`` kg."""
    case_file = spec.build()
    robot, s = case_file.case.robot, case_file.search
    task = cycle_task(robot, pose, static, case_file.case.payload(1.0),
                      spec.data["task"].get("hold", DEFAULT_HOLD))
    names = robot.controlled
    cycle = Cycle(dict(zip(names, map(float, pose))),
                  dict(zip(names, map(float, task["points"][0]))), task["durations"][0], static)
    try:
        cycle_spec = spec.with_sections(
            {"task": task, "controller": cycle_controller(spec.data.get("controller", {}))})
        found = search(cycle_spec.build().case, s.tol, s.max_mass, s.max_simulations, progress=progress)
    except DlccError as exc:
        log.warning("test cycle at %s: %s", cycle.pose, exc)
        return Cycle(**{**cycle.as_dict(), "error": str(exc)})
    return Cycle(**{**cycle.as_dict(), "dlcc": float(found.dlcc), "binding": str(found.binding),
                    "binding_joint": found.binding.joint, "simulations": found.simulations})


def rate(spec: CaseSpec, *, basis: rating.Basis = "peak", samples: int = rating.SAMPLES,
         cycles: int = CYCLE_POSES, progress: Progress = SILENT) -> Rated:
    """The rating of the case ``spec`` (its robot, motors, payload frame and payload shape; its
    task only for its hold and timing)."""
    case_file = spec.build()
    robot, payload = case_file.case.robot, case_file.case.payload(1.0)
    rating.check_samples(samples)  # both refused before any part starts
    rating.torque_limits(robot, basis)
    progress.stage("static rating")
    static = rating.static_rating(robot, payload, basis=basis, samples=samples)
    progress.stage("load diagram")
    reach = chain_reach(robot)[1]
    top = round(DIAGRAM_SHARE * reach, 3)
    diagram = rating.load_diagram(
        robot, np.linspace(0, top, DIAGRAM_AXIAL).round(4),
        np.linspace(0, top / 2, DIAGRAM_RADIAL).round(4), basis=basis,
        samples=min(samples, DIAGRAM_SAMPLES), refined=DIAGRAM_REFINED)
    done = []
    for n, worst in enumerate(rating.worst_poses(static, cycles, CYCLE_SPACING)):
        progress.stage(f"test cycle {n + 1}")
        pose = inside(robot, worst)
        at = float(rating.static_rating(robot, payload, basis=basis, angles=pose[None],
                                        refined=0).mass)
        done.append(run_cycle(spec, pose, at, progress))
    return Rated(robot.name, static, done, diagram, basis_source(spec, basis),
                 provenance(robot))
