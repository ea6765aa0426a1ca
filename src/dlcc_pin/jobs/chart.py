"""``dlcc chart``: a case file's load chart, a resumable study of the payload's centre of mass."""

from __future__ import annotations

from pathlib import Path

from ..analyses.chart import (
    GRID,
    REACH_FRACTION,
    ChartResult,
    chart,
    default_range,
    grid_values,
    reach,
    round_up,
)
from ..errors import DlccError
from ..files import case_build
from ..parallel import executor
from ..progress import SILENT, Progress
from .folder import study_folder


def chart_case(case_path: str | Path, out: str | Path, axes: tuple[str, str] = ("z", "x"),
               grid: int | None = None, ranges: list[tuple[float, float]] | None = None,
               workers: int | None = None, scheduler: str | None = None,
               keep_failed: bool = False, progress: Progress = SILENT,
               long: bool = False) -> tuple[ChartResult, Path]:
    """A case file's load chart in ``out/<name>_chart`` (the study table results.csv and
    rows.jsonl, chart.json, figures/chart.png). ``axes``: the payload-frame axes drawn up and
    across (x, y, z); ``grid``: points per axis; ``ranges``: (lo, hi) in m per axis (up,
    across; one pair for both), default from the robot's reach (:mod:`analyses.chart`);
    ``progress``: the study's work events over the points; ``long``: past the study's work
    budget is meant. Returns (the chart, its folder)."""
    job, folder = study_folder(case_path, out, "_chart")
    spec = job.spec
    length = reach(case_build.robot_from(spec.data, spec.folder, spec.source))
    extent = round_up(REACH_FRACTION * length) if length > 0 else 0.1
    sizing = {"reach_m": length, "fraction": REACH_FRACTION, "extent_m": extent,
              "grid": grid or GRID, "ranges_given": ranges is not None}
    if ranges is None:
        ranges = [default_range(a, extent) for a in axes]
    elif len(ranges) == 1:
        ranges = [ranges[0], ranges[0]]
    if len(ranges) != 2:
        raise DlccError(f"`ranges`: give one lo:hi for both axes or one per axis, got "
                        f"{len(ranges)}")
    values = tuple(grid_values(lo, hi, grid or GRID) for lo, hi in ranges)
    with executor(workers, scheduler) as pool:
        result = chart(spec, folder, axes, values, pool, keep_failed, progress, sizing, long)
    result.save(folder)
    return result, folder
