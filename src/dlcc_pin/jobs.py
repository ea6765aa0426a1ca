"""The work behind each ``dlcc`` command: a case file into a result folder, a study into its
table, a result folder into figures or a playback page."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from . import config, results


def run_case(case_path: str | Path, out: str | Path, overrides: dict | None = None,
             force: bool = False, progress=None):
    """DLCC of a case file, written atomically to ``out/<name>`` (case file, overrides, robot,
    record, the run at the DLCC, figures). The output folder is checked before anything runs.

    Returns (DLCCResult, the result folder).
    """
    from .dlcc import search

    case_path = Path(case_path)
    data = config.load_toml(case_path)  # the name, checked, before the output folder is made
    name = (overrides or {}).get("name", data.get("name", "case"))
    with results.ResultWriter(out, name, force) as writer:
        case_file = config.read(case_path, overrides)
        case = case_file.case
        s = case_file.search
        result = search(case, s.tol, s.max_mass, s.max_simulations, progress=progress,
                        sensitivities=s.sensitivities)
        shutil.copyfile(case_path, writer.folder / "case.toml")
        (writer.folder / "overrides.json").write_text(json.dumps(overrides or {}, indent=2))
        results.write_run(writer.folder, case.robot, result, case.delta)
        if result.at_dlcc is not None and result.at_dlcc.result is not None:
            figures(writer.folder / "figures", results.read(writer.folder, writing=True))
        return result, writer.commit()


def figures(out: Path, saved) -> list[Path]:
    """The run figures of a saved result into ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    from .plots import run_figures

    return run_figures(saved.run, saved.robot, saved.delta, out)


def replot(folder: str | Path) -> Path:
    """Redraw the figures of a result folder (replaced whole)."""
    saved = results.read(folder)
    if saved.run is None:
        raise results.ResultFolderError(f"{saved.folder} has no run to plot (no payload was "
                                        "feasible)")
    return results.replace_folder(saved.folder / "figures", lambda work: figures(work, saved))


def replay(folder: str | Path, fps: int = 25, live: bool = False) -> Path:
    """Write ``playback.html`` (a self-contained meshcat page) of a result folder; with ``live``
    also serve it until Ctrl-C."""
    from .viz import playback_html, serve

    saved = results.read(folder)
    if saved.run is None:
        raise results.ResultFolderError(f"{saved.folder} has no run to play")
    page = saved.folder / "playback.html"
    html = playback_html(saved.robot, saved.run, fps=fps)
    results.write_text(page, html)
    if live:
        serve(saved.robot, saved.run, fps=fps)
    return page


def study(study_path: str | Path, out: str | Path, workers: int | None = None,
          scheduler: str | None = None, keep_failed: bool = False, progress: bool = False):
    """A study file's table and figures in ``out/<study name>``; returns (rows, folder)."""
    import matplotlib

    matplotlib.use("Agg")
    from .plots import study_figures
    from .study import executor, read_study, run_study

    s = read_study(study_path)
    folder = Path(out) / s.name
    results.check_out(out)
    with executor(workers, scheduler) as pool:
        rows = run_study(s, folder, pool, keep_failed=keep_failed, progress=progress)
    task = s.base["task"]
    points = task.get("points") or [task.get("upper_left")]
    start = points[0] if task.get("kind") != "joint" else None
    study_figures(rows, s.points(), s.axes, folder / "figures", start)
    return rows, folder
