"""Payload against cycle time: the DLCC of the same path at other durations, and the shortest
duration that carries a given payload.

The DLCC per duration runs through the study engine (:mod:`dlcc_pin.files.study_run`: resumable, local
processes or Dask) with the task's timing scaled (:meth:`files.spec.CaseSpec.with_values`: every
segment time, and a prescribed base's, times the same factor; durations on the control period's
grid).

The shortest duration for a payload is :mod:`shortest`'s search.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..capacity.timescale import TimeScaling
from ..errors import DlccError, SearchError
from ..files import case_build
from ..files.spec import CaseSpec
from ..files.study import Status, Study
from ..files.study_run import run_study
from ..progress import SILENT, Progress
from ..provenance import provenance
from .durations import snap
from .figures import payload_duration, write_result
from .shortest import ShortestDuration, shortest_duration
from .timing import optimal_timing

AXIS = "task.duration"


@dataclass(frozen=True)
class DurationStudy(Study):
    """A study over the task's duration: the axis ``task.duration`` (s) scales the whole timing
    of the path (every segment, and a prescribed base's path) to each value."""

    def label(self, axis: str) -> str:
        return f"{axis} (s; the path's whole timing scaled to it)" if axis == AXIS else axis

    def case_spec(self, point: dict) -> CaseSpec:
        return self.base.with_values(duration=float(point[AXIS]), where=f"pareto point {point}")


# ============================================================================ the analysis


@dataclass
class ParetoResult:
    """Payload against duration along one path: the DLCC at each duration (rows), the
    closed-form open-loop curve, the case file's own point and the shortest duration of a
    payload (or None)."""

    case: str
    duration: float  # the case file's own duration (s)
    rows: list  # per duration: duration_s, scale, dlcc_kg, binding, joint, time_s, ...
    curve: dict  # the open-loop payload bound: durations_s, mass_kg, binding
    shortest: ShortestDuration | None
    simulations: int
    wall_s: float
    payload: dict = field(default_factory=dict)  # the payload's shape
    provenance: dict = field(default_factory=dict)
    table: str = ""  # the study table's results.csv
    dwell: float = 0.0  # s at rest after the motion in the thermal duty cycle (not scaled)
    optimal: object = None  # timing.OptimalTiming with --timing optimal

    @property
    def own(self) -> dict | None:
        """The row of the case file's own duration."""
        return next((r for r in self.rows if abs(r["duration_s"] - self.duration) < 1e-9), None)

    def as_dict(self) -> dict:
        return {"case": self.case, "duration_s": self.duration, "dwell_s": self.dwell,
                "payload": self.payload,
                "durations": self.rows, "own": self.own, "open_loop_curve": self.curve,
                "shortest": self.shortest.as_dict() if self.shortest else None,
                "optimal_timing": "timing.json" if self.optimal is not None else None,
                "simulations": self.simulations, "wall_s": self.wall_s, "table": self.table,
                "provenance": self.provenance}

    def summary(self) -> str:
        lines = [f"{self.case}: payload against duration, {len(self.rows)} durations, "
                 f"{self.simulations} simulations, {self.wall_s:.0f} s"]
        for r in self.rows:
            mark = "  <- the case file" if r is self.own else ""
            if r["status"] != Status.OK:
                lines.append(f"  {r['duration_s']:8.3f} s (x {r['scale']:.3g}): {r['status']}")
                continue
            where = f" on {r['joint']}" if r["joint"] else ""
            lines.append(f"  {r['duration_s']:8.3f} s (x {r['scale']:.3g}): DLCC "
                         f"{r['dlcc_kg']:.3f} kg, {r['binding']}{where} (open loop "
                         f"{r['open_loop_bound_kg']:.3f} kg; {r['simulations']} simulations)"
                         + mark)
        if self.shortest is not None and self.optimal is None:
            lines.append("  " + self.shortest.summary())
        if self.optimal is not None:
            lines.append("  " + self.optimal.summary())
        return "\n".join(lines)

    def save(self, folder: str | Path) -> list[Path]:
        """``pareto.json`` and ``figures/pareto.png`` in ``folder`` (and with the time-optimal
        timing, what :meth:`timing.OptimalTiming.save` writes)."""
        written = write_result(folder, "pareto", self.as_dict(), self.plot)
        return written + (self.optimal.save(folder) if self.optimal is not None else [])

    def plot(self, what: str = "pareto", *, ax=None):
        """``pareto``: payload against duration (:func:`figures.payload_duration`)."""
        if what != "pareto":
            raise ValueError(f"ParetoResult.plot draws 'pareto', not {what!r}")
        return payload_duration(self, ax=ax)


def default_durations(scaling: TimeScaling, step: float, count: int = 10) -> list[float]:
    """``count`` durations: from just above the empty arm's open-loop shortest (closed form) up
    to the case's own, evenly spaced in log, then 1.4 and 2 times the case's own."""
    T0 = scaling.T0
    fastest = scaling.duration_bound(0.0).duration
    lo = max(1.1 * fastest, 0.05 * T0, 10 * step) if math.isfinite(fastest) else T0
    below = np.geomspace(lo, T0, count - 2) if lo < T0 else [T0]
    return sorted({snap(T, step) for T in (*below, 1.4 * T0, 2 * T0)})


TIMINGS = ("uniform", "optimal")


def pareto(spec: CaseSpec, table: str | Path, durations: list[float],
           payload: float | None = None, tol_time: float | None = None, pool=None,
           keep_failed: bool = False, progress: Progress = SILENT,
           timing: str = "uniform", long: bool = False) -> ParetoResult:
    """Payload against duration for the case ``spec``: the DLCC at each of ``durations`` (s;
    snapped to the control period) through a study whose table lives in ``table``, the
    closed-form open-loop curve, and with ``payload`` the shortest duration that carries it
    (tolerance ``tol_time`` s, default 0.01 s). ``timing``: ``uniform`` scales the case's own
    law; ``optimal`` also finds the time-optimal law's shortest closed-loop time
    (:func:`timing.optimal_timing`, default tolerance 1 % of its open-loop time). ``progress``:
    the study's work events over the durations and the stages of
    :func:`shortest.shortest_duration`; ``long``: past the study's work budget is meant."""
    began = time.perf_counter()
    case = spec.build().case
    case_build.check_moves(case, spec.source or spec.folder)
    T0, step = spec.duration, case.sim.control_period
    scaling = TimeScaling(case)
    if timing not in TIMINGS:
        raise DlccError(f"unknown timing {timing!r}; choose one of {', '.join(TIMINGS)}")
    if timing == "optimal" and payload is None:
        raise DlccError("`timing` optimal needs `payload`: the time-optimal law is for one "
                        "payload (kg)")
    if payload is not None and tol_time is not None and not (
            math.isfinite(tol_time) and tol_time >= step - 1e-12):
        raise SearchError(f"the duration tolerance must be at least the control period "
                          f"({step:g} s: durations lie on its grid), got {tol_time}")
    values = sorted({snap(float(T), step) for T in durations} | {T0})
    if values[0] <= 0:
        raise DlccError("durations must be positive")
    study = DurationStudy(spec, {AXIS: values}, name=f"{spec.name}_pareto")
    # each duration's search starts from its own open-loop bound: along this axis the DLCC of a
    # neighbouring duration is a worse first guess than that (the study engine's reuse hint)
    rows = run_study(study, table, pool, keep_failed=keep_failed, progress=progress,
                     reuse=False, long=long)
    out = []
    for T, row in zip(values, rows):
        bound = scaling.mass_bound(T)
        out.append({"duration_s": T, "scale": T / T0, "dlcc_kg": _number(row["dlcc_kg"]),
                    "binding": row["binding"], "joint": row["joint"],
                    "time_s": _number(row["time_s"]), "open_loop_kg": _number(row["open_loop_kg"]),
                    "open_loop_bound_kg": bound.mass, "open_loop_binding": bound.binding.as_dict(),
                    "simulations": int(row["simulations"] or 0), "status": row["status"]})
    lo, hi = min(values) * 0.8, max(values) * 1.1
    fastest = scaling.duration_bound(0.0).duration
    if math.isfinite(fastest):
        lo = max(min(lo, fastest * 0.98), fastest * 0.9)
    grid = np.geomspace(lo, hi, 240)
    bounds = [scaling.mass_bound(T) for T in grid]
    curve = {"durations_s": grid.tolist(), "mass_kg": [b.mass for b in bounds],
             "binding": [f"{b.binding.constraint} on {b.binding.joint}" if b.binding.joint
                         else b.binding.constraint for b in bounds]}
    shortest = optimal = None
    if timing == "optimal":
        optimal = optimal_timing(spec, payload, tol_time, progress=progress)
        shortest = optimal.uniform
    elif payload is not None:
        shortest = shortest_duration(spec, payload, tol_time if tol_time is not None else 0.01,
                                     progress=progress)
    sims = sum(r["simulations"] for r in out) + (shortest.simulations if shortest else 0) + (
        optimal.closed.simulations if optimal is not None and optimal.closed else 0)
    return ParetoResult(spec.name, T0, out, curve, shortest, sims,
                        time.perf_counter() - began, dict(spec.data.get("payload", {})),
                        provenance(case.robot), str(Path(table) / "results.csv"), case.dwell,
                        optimal)


def _number(value) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan
