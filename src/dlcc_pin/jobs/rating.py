"""``dlcc rating``: the maker-style rated payload of a robot or a case file, as a result folder.

A robot (a URDF path, a shipped or example-robot-data name) is set up as ``dlcc init`` sets it up
(:func:`files.scaffold.scaffold`: payload frame, locked joints, motors), and that case is
written in the folder as ``case.toml``; a case file gives its own robot, motors, payload frame
and payload shape (copied in as ``case.toml``). The folder holds ``rating.json``,
``figures/rating.png`` and ``report.html``.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import matplotlib

from .. import atomic
from ..analyses.rating import CYCLE_POSES, Rated, rate
from ..capacity.rating import SAMPLES, Basis
from ..errors import RobotFileError
from ..files import case_read, case_schema, results, scaffold
from ..files.spec import CaseSpec
from ..model.catalogue import recognized
from ..progress import SILENT, Progress
from ..provenance import dumps
from ..report import rating as report


def is_case(source: str | Path) -> bool:
    """A case file (``.toml``), not a robot."""
    return Path(str(source)).suffix == ".toml"


def rate_source(source: str | Path, out: str | Path, basis: Basis = "peak", *,
                frame: str | None = None, samples: int = SAMPLES, cycles: int = CYCLE_POSES,
                force: bool = False, progress: Progress = SILENT
                ) -> tuple[Rated, dict | None, Path]:
    """The rating of ``source`` (a robot or a case file, ``frame``: its payload frame instead),
    written atomically to ``out/<name>_rating``. Returns (Rated, the maker's rating beside it or
    None, the folder)."""
    matplotlib.use("Agg")
    if is_case(source):
        path = Path(source)
        data = case_read.load_toml(path)
        if frame:
            data["robot"]["payload_frame"] = frame
        name, inputs, text = data.get("name", "case"), case_read.inputs(path), None
    else:
        plan = scaffold.scaffold(str(source), frame=frame)
        if plan.fill_in:
            raise RobotFileError(f"{source} lacks what a rating needs: {'; '.join(plan.fill_in)}"
                                 f" (`dlcc init {source}` writes a case to fill in)")
        name, inputs, path = plan.name, plan.reads, None
    with results.ResultWriter(out, f"{name}_rating", force, kind="rating",
                              inputs=inputs) as writer:
        written = writer.folder / "case.toml"
        if path is None:
            text = plan.text(f"dlcc rating {source}", written)
            atomic.write_text(written, text)
            data = case_schema.checked(case_read.tomllib.loads(text), written)
            where = writer.folder
        else:
            shutil.copyfile(path, written)
            where = path.resolve().parent
        rated = rate(CaseSpec(data, where, path or written), basis=basis, samples=samples,
                     cycles=cycles, progress=progress)
        maker = rated.maker(recognized(data["robot"]["urdf"] if path is not None else source))
        record = {**rated.as_dict(), "maker": maker}
        atomic.write_text(writer.folder / "rating.json", dumps(record))
        png = report.figure(record, rated.static.capacity, writer.folder / "figures" / "rating.png")
        atomic.write_text(writer.folder / "report.html", report.page(record, png))
        writer.commit()
    return rated, maker, writer.target

