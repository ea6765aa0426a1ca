"""`dlcc optimize` at its defaults, before and after (issue 29: about a minute on a 1 s, 6-joint
motion; issue 28: never a written motion that carries less than the case's own).

Usage: python benchmarks/optimize.py [--baseline REV] [--cases a,b]
       (default REV: where this branch left main; writes benchmarks/results/optimize.json)

Each case runs `dlcc optimize CASE --out TMP` in a fresh interpreter, once with the code of REV
(its src/ from `git archive`, first on PYTHONPATH) and once with this tree, one right after the
other (the machine is shared: the ratio is what counts). The motion each writes (optimized.toml)
is rerun with `dlcc run` of this tree, and its DLCC set against the case's own motion's.
Cases: the Puma 560 (the paper's DC motors) and the iiwa-like arm of tests/arms.py on a 1 s
line, the iiwa at 0.8 s, and the UR5 line of examples/cases at its 3 s and at 1 s; with
`--cases 0.4` the hard one, the UR5 line's end points in 0.4 s with inverse-dynamics feedforward
(speed limits binding over long stretches: an hour or more on this machine).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

from common import table, write

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from arms import write_cases  # noqa: E402

TARGET_S = 60.0  # issue 29: about a minute on a 1 s, 6-joint motion


HARD = "ur5_line 0.4 s, inverse dynamics"  # an hour or more: only when --cases names it


def cases(folder: Path) -> dict:
    """name: (case file, extra options)."""
    written = write_cases(folder)
    ur5 = ROOT / "examples" / "cases" / "ur5_line.toml"
    ur5_id = folder / "ur5_line_id.toml"  # its robot "ur5" loads from any folder
    ur5_id.write_text(ur5.read_text().replace('feedforward = "gravity"',
                                              'feedforward = "inverse_dynamics"'))
    return {"puma_line 1 s": (written["puma_line"], []),
            "iiwa_line 1 s": (written["iiwa_line"], []),
            "iiwa_line 0.8 s": (written["iiwa_line"], ["--duration", "0.8"]),
            "ur5_line 3 s": (ur5, []),
            "ur5_line 1 s": (ur5, ["--duration", "1.0"]),
            HARD: (ur5_id, ["--duration", "0.4"])}


def baseline_tree(rev: str, folder: Path) -> Path:
    """The src/ folder of ``rev`` unpacked in ``folder``."""
    archive = folder / "baseline.tar"
    subprocess.run(["git", "-C", str(ROOT), "archive", "-o", str(archive), rev, "src"], check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(folder / "baseline", filter="data")
    return folder / "baseline" / "src"


def dlcc(args: list, pythonpath: Path | None = None) -> tuple[float, subprocess.CompletedProcess]:
    env = dict(os.environ)
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    began = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "dlcc_pin.cli", *args], env=env,
                          capture_output=True, text=True)
    return time.perf_counter() - began, done


def one(label: str, case: Path, extra: list, out: Path, pythonpath: Path | None) -> dict:
    wall, done = dlcc(["optimize", str(case), "--out", str(out), *extra], pythonpath)
    if done.returncode != 0:
        return {"version": label, "wall_s": wall, "error": done.stderr.strip()[-400:]}
    folder = next(out.glob("*_optimized"))
    record = json.loads((folder / "optimize.json").read_text())
    closed = record["closed_loop"]
    written_kg = closed.get("chosen_kg", closed.get("optimized_kg"))
    _, rerun = dlcc(["run", str(folder / "optimized.toml"), "--out", str(out / "rerun"),
                     "--figures", "none"])
    rerun_kg = json.loads(next((out / "rerun").glob("*/dlcc.json")).read_text())["dlcc_kg"] \
        if rerun.returncode == 0 else float("nan")
    solver = record["solver"]
    return {"version": label, "wall_s": wall, "slsqp_s": solver["wall_s"],
            "iterations": solver["iterations"] + solver.get("least_effort", {}).get("iterations", 0),
            "own_kg": closed["own_kg"], "written_kg": written_kg, "rerun_kg": rerun_kg,
            "chosen": record["chosen"], "reserve": solver.get("reserve", 0.0),
            "phases_s": record["wall_s"]}


def main():
    rev = sys.argv[sys.argv.index("--baseline") + 1] if "--baseline" in sys.argv else \
        subprocess.run(["git", "-C", str(ROOT), "merge-base", "HEAD", "main"], check=True,
                       capture_output=True, text=True).stdout.strip()[:10]
    pick = sys.argv[sys.argv.index("--cases") + 1].split(",") if "--cases" in sys.argv else None
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        before = baseline_tree(rev, tmp)
        for name, (case, extra) in cases(tmp / "cases").items():
            if (pick and not any(p in name for p in pick)) or (not pick and name == HARD):
                continue
            pair = {}
            for label, path in ((f"before ({rev})", before), ("after", None)):
                out = tmp / "out" / name.replace(" ", "_") / label.split()[0]
                pair[label] = one(label, case, extra, out, path)
                print(name, json.dumps(pair[label]), flush=True)
            b, a = pair[f"before ({rev})"], pair["after"]
            rows.append({"case": name, "before_s": b["wall_s"], "after_s": a["wall_s"],
                         "speed_up": b["wall_s"] / a["wall_s"],
                         "own_kg": a.get("own_kg", float("nan")),
                         "before_written_kg": b.get("written_kg", float("nan")),
                         "after_written_kg": a.get("written_kg", float("nan")),
                         "after_rerun_kg": a.get("rerun_kg", float("nan")),
                         "after_chosen": a.get("chosen", a.get("error", "")),
                         "never_less": a.get("written_kg", -1) >= a.get("own_kg", 0) - 1e-12,
                         "runs": pair})
    six = [r for r in rows if r["case"] in ("puma_line 1 s", "ur5_line 1 s")]
    targets = [f"dlcc optimize on a 1 s, 6-joint motion within {TARGET_S:g} s: "
               + ", ".join(f"{r['case']} {r['after_s']:.0f} s "
                           f"({'met' if r['after_s'] <= TARGET_S else 'not met'})" for r in six),
               "the written motion carries at least the case's own DLCC: " + ", ".join(
                   f"{r['case']} {'met' if r['never_less'] else 'not met'}" for r in rows)]
    print(table(rows, ["case", "before_s", "after_s", "speed_up", "own_kg", "before_written_kg",
                       "after_written_kg", "after_rerun_kg", "after_chosen"]))
    print("\n".join(targets))
    write("optimize", {"baseline": rev, "rows": rows, "targets": targets})


if __name__ == "__main__":
    main()
