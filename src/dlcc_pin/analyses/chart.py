"""Load charts: the DLCC over a grid of the payload's centre-of-mass offsets in the payload frame,
as robot datasheets draw their payload diagrams (capacity against the axial and radial offset of
the centre of mass from the flange), but under closed-loop control along the case's motion.

Each grid point is the case with ``[payload] com`` moved to that offset (the other coordinate
kept from the case file). A payload with a shape (box, cylinder, sphere) or a given inertia keeps
it about its centre of mass, so a larger offset also adds m d^2 to the inertia about the flange.
The grid runs through the study engine (:mod:`dlcc_pin.files.study_run`: resumable JSON-lines table,
results.csv, local processes or Dask); each point's search starts from the open-loop
(closed-form) bound and its nearest finished neighbour's DLCC.

The default grid: the axial offset (along the payload frame's z) from 0 to E and the radial one
(along x) from -E to E, E a fifth of the robot's reach rounded up to a round number (the reach:
the lengths of the links from the first controlled joint to the payload frame, summed), 11
points each.
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import DlccError
from ..files.spec import CaseSpec
from ..files.study import Status, Study
from ..files.study_run import run_study
from ..progress import SILENT, Progress
from ..provenance import provenance
from .figures import load_chart, write_result

REACH_FRACTION = 0.2
GRID = 11
MAX_GRID = 101


def axis_key(letter: str) -> str:
    return f"payload.com_{letter}"


def reach(robot) -> float:
    """The length of the chain from the first controlled joint to the payload frame (m): the
    joint-to-joint distances summed, with the frame's offset from its joint."""
    model = robot.model
    frame = model.frames[robot.frame_id]
    chain = list(model.supports[frame.parentJoint])[1:]
    controlled = {model.getJointId(name) for name in robot.controlled}
    first = next((i for i, j in enumerate(chain) if j in controlled), 0)
    length = sum(float(np.linalg.norm(model.jointPlacements[j].translation))
                 for j in chain[first + 1:])
    return length + float(np.linalg.norm(frame.placement.translation))


def round_up(x: float) -> float:
    """The smallest of 1, 2, 2.5, 5 x 10^k at or above ``x`` > 0."""
    k = math.floor(math.log10(x))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if m * 10**k >= x * (1 - 1e-12):
            return m * 10**k
    return 10.0 ** (k + 1)


def default_range(letter: str, extent: float) -> tuple[float, float]:
    """Axial (z) offsets from the flange outwards, the others on both sides."""
    return (0.0, extent) if letter == "z" else (-extent, extent)


def grid_values(lo: float, hi: float, count: int) -> list[float]:
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise DlccError(f"`ranges`: an offset range needs lo < hi (m), got {lo}:{hi}")
    if not 2 <= count <= MAX_GRID:
        raise DlccError(f"`grid` must be 2 to {MAX_GRID} points per axis, got {count}")
    return [round(float(v), 9) + 0.0 for v in np.linspace(lo, hi, count)]


@dataclass(frozen=True)
class ComStudy(Study):
    """A study whose axes ``payload.com_x``, ``payload.com_y``, ``payload.com_z`` (m) set one
    coordinate of the payload's centre of mass in the payload frame."""

    what = "chart point"

    def label(self, axis: str) -> str:
        return f"{axis} (m, payload frame)" if axis.startswith("payload.com_") else axis

    def case_spec(self, point: dict) -> CaseSpec:
        base = self.base.data
        old = base.get("search", {}).get("payload_com")  # the older spelling
        com = [float(c) for c in base.get("payload", {}).get(
            "com", old if old is not None else (0, 0, 0))]
        for axis, value in point.items():
            com["xyz".index(axis[-1])] = float(value)
        return self.base.with_values({"payload.com": com, "search.payload_com": None},
                                     where=f"{self.what} {point}")


@dataclass
class ChartResult:
    """The DLCC over a grid of centre-of-mass offsets.

    ``axes``: (up, across) payload-frame letters; ``values``: their offsets (m); ``rows``: per
    grid point (up-major), the study row (dlcc_kg, binding, joint, time_s, open_loop_kg,
    simulations, status, ...); ``com``: the case file's own centre of mass.
    """

    case: str
    axes: tuple[str, str]
    values: tuple[list, list]
    rows: list
    com: list
    payload: dict
    sizing: dict
    simulations: int
    wall_s: float  # this call (a resumed chart computes only its missing points)
    provenance: dict = field(default_factory=dict)
    table: str = ""
    frame: dict = field(default_factory=dict)  # each payload-frame axis in the world at t = 0

    def grid(self, column: str) -> np.ndarray:
        """A numeric column of the rows as a (len(up), len(across)) array (NaN where missing)."""
        shape = (len(self.values[0]), len(self.values[1]))
        out = np.full(shape, np.nan)
        for n, row in enumerate(self.rows):
            with contextlib.suppress(TypeError, ValueError, KeyError):  # '' of a failed point
                out.flat[n] = float(row[column])
        return out

    @property
    def dlcc(self) -> np.ndarray:
        return self.grid("dlcc_kg")

    def bindings(self) -> np.ndarray:
        """What binds at each grid point: 'torque on <joint>', 'tracking', ... ('' if failed)."""
        labels = [binding_label(r) if r.get("status") == Status.OK else "" for r in self.rows]
        return np.array(labels, dtype=object).reshape(len(self.values[0]), len(self.values[1]))

    def extremes(self) -> dict:
        d = self.dlcc
        if np.isnan(d).all():
            return {}
        out = {}
        for name, k in (("smallest", np.nanargmin(d)), ("largest", np.nanargmax(d))):
            i, j = np.unravel_index(k, d.shape)
            out[name] = {"dlcc_kg": float(d[i, j]), self.axes[0] + "_m": self.values[0][i],
                         self.axes[1] + "_m": self.values[1][j],
                         "binding": self.bindings()[i, j]}
        return out

    def at_origin(self) -> float | None:
        """The DLCC with the centre of mass at the payload frame's origin, if on the grid."""
        try:
            i, j = self.values[0].index(0.0), self.values[1].index(0.0)
        except ValueError:
            return None
        other = [c for n, c in enumerate(self.com) if "xyz"[n] not in self.axes]
        return float(self.dlcc[i, j]) if not any(other) else None

    def as_dict(self) -> dict:
        bindings = self.bindings()
        counts: dict = {}
        for b in bindings.flat:
            if b:
                counts[b] = counts.get(b, 0) + 1
        failed = [{"point": {self.axes[0]: self.values[0][n // len(self.values[1])],
                             self.axes[1]: self.values[1][n % len(self.values[1])]},
                   "status": r.get("status")} for n, r in enumerate(self.rows)
                  if r.get("status") != Status.OK]
        return {"case": self.case, "axes": {"up": self.axes[0], "across": self.axes[1]},
                "offsets_m": {self.axes[0]: self.values[0], self.axes[1]: self.values[1]},
                "case_com_m": self.com, "payload": self.payload, "grid_sizing": self.sizing,
                "payload_frame_axes_in_world_at_start": self.frame,
                "dlcc_kg": self.dlcc.tolist(), "open_loop_kg": self.grid("open_loop_kg").tolist(),
                "binding": bindings.tolist(), "binding_points": counts,
                "extremes": self.extremes(), "at_origin_kg": self.at_origin(), "failed": failed,
                "simulations": self.simulations, "search_s": self.search_s(),
                "wall_s": self.wall_s, "table": self.table, "provenance": self.provenance}

    def search_s(self) -> float:
        """The searches' own time summed over the grid (s), whenever they ran."""
        return float(np.nansum(self.grid("wall_s")))

    def summary(self) -> str:
        d = self.dlcc
        shape = f"{len(self.values[0])} x {len(self.values[1])}"
        if np.isnan(d).all():
            return f"{self.case}: load chart {shape}: every point failed (see the status column)"
        counts: dict = {}
        for b in self.bindings().flat:
            if b:
                counts[b] = counts.get(b, 0) + 1
        origin = self.at_origin()
        bound = ", ".join(f"{b} ({n})" for b, n in sorted(counts.items(), key=lambda x: -x[1]))
        failed = int(np.isnan(d).sum())
        warning = (f"{failed} of {d.size} points FAILED (their status column says why; the range "
                   "below is over the others); " if failed else "")
        return (f"{self.case}: {warning}load chart over the payload frame's {self.axes[0]} (up) and "
                f"{self.axes[1]} (across) offsets, {shape} points: {np.nanmin(d):.3f} to "
                f"{np.nanmax(d):.3f} kg" + (f" ({origin:.3f} kg at the origin)"
                                            if origin is not None else "")
                + f"; bound by {bound}; {self.simulations} simulations ({self.search_s():.0f} s "
                f"of searches), {self.wall_s:.0f} s wall")

    def save(self, folder: str | Path) -> list[Path]:
        """``chart.json`` and ``figures/chart.png`` in ``folder``."""
        return write_result(folder, "chart", self.as_dict(), self.plot)

    def plot(self, what: str = "chart", *, ax=None):
        """``chart``: the load chart (:func:`figures.load_chart`)."""
        if what != "chart":
            raise ValueError(f"ChartResult.plot draws 'chart', not {what!r}")
        return load_chart(self, ax=ax)


def binding_label(row: dict) -> str:
    joint = row.get("joint") or ""
    return f"{row.get('binding')} on {joint}" if joint else str(row.get("binding"))


def chart(spec: CaseSpec, table: str | Path, axes: tuple[str, str], values: tuple[list, list],
          pool=None, keep_failed: bool = False, progress: Progress = SILENT,
          sizing: dict | None = None, long: bool = False) -> ChartResult:
    """The load chart of the case ``spec`` over the payload-frame ``axes`` (up, across) at
    ``values`` (m), its study table in ``table`` (``progress``: the study's work events;
    ``long``: past the study's work budget is meant)."""
    began = time.perf_counter()
    keys = [axis_key(a) for a in axes]
    study = ComStudy(spec, {keys[0]: list(values[0]), keys[1]: list(values[1])},
                     name=f"{spec.name}_chart")
    rows = run_study(study, table, pool, keep_failed=keep_failed, progress=progress, long=long)
    case = spec.build().case
    sims = sum(int(r["simulations"]) for r in rows if str(r.get("simulations", "")).isdigit())
    start = case.desired.rotation[0]
    frame = {a: [round(float(c), 6) for c in start[:, "xyz".index(a)]] for a in "xyz"}
    return ChartResult(spec.name, tuple(axes), (list(values[0]), list(values[1])),
                       rows, list(case.payload_com), dict(spec.data.get("payload", {})), sizing or {},
                       sims, time.perf_counter() - began, provenance(case.robot),
                       str(Path(table) / "results.csv"), frame)
