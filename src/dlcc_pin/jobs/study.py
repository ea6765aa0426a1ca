"""``dlcc study``: a study file's table and figures."""

from __future__ import annotations

from pathlib import Path

import matplotlib

from .. import atomic
from ..files import results
from ..files.study import read_study
from ..files.study_run import run_study
from ..parallel import executor
from ..progress import SILENT, Progress
from ..report.plots import study_figures


def study(study_path: str | Path, out: str | Path, workers: int | None = None,
          scheduler: str | None = None, keep_failed: bool = False,
          progress: Progress = SILENT, long: bool = False):
    """A study file's table and figures in ``out/<study name>`` (resumable: a rerun continues
    the table); ``progress``: the work events over the cases; ``long``: past the study's work
    budget is meant. Returns (rows, folder)."""
    matplotlib.use("Agg")
    s = read_study(study_path)
    folder = Path(out) / s.name
    results.check_out(out)
    with executor(workers, scheduler) as pool:
        rows = run_study(s, folder, pool, keep_failed=keep_failed, progress=progress, long=long)
    task = s.base.data["task"]
    points = task.get("points") or [task.get("upper_left")]
    start = points[0] if task.get("kind") != "joint" else None
    study_figures(rows, s.points(), s.axes, atomic.own_folder(folder / "figures"), start)
    return rows, folder
