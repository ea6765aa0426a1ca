"""Regenerate every figure the docs show, from the commands the docs give.

Usage: python docs/figures.py [--keep WORK_DIR]
Runs each command below into a work folder (a temporary one, or WORK_DIR kept afterwards) at the
documented settings and copies the figures it names into docs/figures/. It takes about as long
as the commands themselves (`dlcc paper all` is most of it: a few minutes on 2 cores).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "docs" / "figures"

# (command, {figure in the command's output folder: name in docs/figures/})
COMMANDS = [
    (["dlcc", "paper", "all", "--out", "{work}"],
     {"sixr/figures/weight_fit.png": "paper_sixr_weight_fit.png",
      "sixr/figures/fig21_tracking_error.png": "paper_sixr_tracking_error.png",
      "mobile/figures/weight_fit.png": "paper_mobile_weight_fit.png",
      "mobile/figures/fig08_zmp.png": "paper_mobile_zmp.png"}),
    (["dlcc", "chart", "examples/cases/ur5_line.toml", "--out", "{work}", "--workers", "2"],
     {"ur5_line_chart/figures/chart.png": "ur5_line_chart.png"}),
    (["dlcc", "pareto", "examples/cases/ur5_line.toml", "--out", "{work}", "--workers", "2",
      "--payload", "10"],
     {"ur5_line_pareto/figures/pareto.png": "ur5_line_pareto.png"}),
    (["dlcc", "pareto", "examples/cases/ur5_line.toml", "--out", "{work}", "--payload", "10",
      "--timing", "optimal", "--scales", "1"],
     {"ur5_line_pareto/figures/timing_speed.png": "ur5_line_timing_speed.png",
      "ur5_line_pareto/figures/timing_torque.png": "ur5_line_timing_torque.png"}),
]


def main(argv: list[str]) -> None:
    keep = Path(argv[argv.index("--keep") + 1]) if "--keep" in argv else None
    work = keep or Path(tempfile.mkdtemp(prefix="dlcc-figures-"))
    FIGURES.mkdir(exist_ok=True)
    try:
        for command, figures in COMMANDS:
            argv = [a.format(work=work) for a in command]
            print("$", " ".join(argv), flush=True)
            subprocess.run(argv, cwd=ROOT, check=True)
            for made, name in figures.items():
                shutil.copyfile(work / made, FIGURES / name)
                print(f"  docs/figures/{name}")
    finally:
        if keep is None:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main(sys.argv[1:])
