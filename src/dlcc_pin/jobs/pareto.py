"""``dlcc pareto``: payload against duration along a case's path, a resumable study."""

from __future__ import annotations

import math
from pathlib import Path

from ..analyses.pareto import ParetoResult, default_durations, pareto
from ..capacity.timescale import TimeScaling
from ..errors import DlccError
from ..parallel import executor
from ..progress import SILENT, Progress
from .folder import study_folder


def pareto_case(case_path: str | Path, out: str | Path, scales: list[float] | None = None,
                payload: float | None = None, tol_time: float | None = None,
                workers: int | None = None, scheduler: str | None = None,
                keep_failed: bool = False, progress: Progress = SILENT,
                timing: str = "uniform", long: bool = False) -> tuple[ParetoResult, Path]:
    """A case file's payload against duration in ``out/<name>_pareto`` (the study table
    results.csv, pareto.json, figures/pareto.png; with ``timing="optimal"`` also timing.json,
    figures/timing_*.png and shortest.toml). ``scales``: factors on the case's duration
    (default: from the closed form, :func:`pareto.default_durations`); ``payload``: also find
    its shortest duration (kg; tolerance ``tol_time`` s); ``progress``: the study's work events
    over the durations and the searches' stages; ``long``: past the study's work budget is
    meant. Returns (the result, its folder)."""
    job, folder = study_folder(case_path, out, "_pareto")
    if scales is not None:
        bad = [s for s in scales if not (math.isfinite(s) and s > 0)]
        if bad or not scales:
            raise DlccError(f"`scales`: the time scales must be positive numbers, got {scales}")
        durations = [s * job.spec.duration for s in scales]
    else:
        case = job.case_file.case
        durations = default_durations(TimeScaling(case), case.sim.control_period)
    with executor(workers, scheduler) as pool:
        result = pareto(job.spec, folder, durations, payload, tol_time, pool, keep_failed,
                        progress, timing, long)
    result.save(folder)
    return result, folder
