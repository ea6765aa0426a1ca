"""Studies with and without the reuse of what their points share, in one run.

Usage: python benchmarks/study.py   (writes benchmarks/results/study.json)

Two studies, each run twice in this process (one worker, so that the time inside simulations is
measured exactly): "today's behaviour" (every point solves its own motion and open-loop terms and
starts its search at its open-loop bound) and "reuse" (a worker keeps the motions and open-loop
terms its points share; second-wave points start from a first-wave neighbour's DLCC):
* the UR5 workspace map of examples/studies/ur5_workspace.toml (9 points, each its own motion);
* the UR5 line carrying a payload whose centre of mass moves 0 to 0.18 m along the tool axis
  (10 points, one motion).
Targets (issue 18): simulations per point <= 2.0 on average; time outside simulations <= 20 %
of the study's wall time.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from common import table, write

import dlcc_pin.capacity.bounds
import dlcc_pin.capacity.dlcc
import dlcc_pin.files.config
from dlcc_pin.files.study import Study, executor, read_study, run_study

ROOT = Path(__file__).resolve().parents[1]


def studies() -> dict[str, Study]:
    workspace = read_study(ROOT / "examples/studies/ur5_workspace.toml")
    com = Study(workspace.base, workspace.folder, {"payload.com": [[0.0, 0.0, 0.02 * i]
                                                                   for i in range(10)]}, "ur5_com")
    return {"ur5 workspace map (9 points)": workspace, "ur5 payload centre of mass (10)": com}


class SimulationClock:
    """Time spent inside dlcc.simulate (the closed-loop runs) while it is installed."""

    def __init__(self):
        self.spent, self.inner = 0.0, dlcc_pin.capacity.dlcc.simulate

    def __call__(self, *args, **kwargs):
        start = time.perf_counter()
        try:
            return self.inner(*args, **kwargs)
        finally:
            self.spent += time.perf_counter() - start


def measure(study: Study, reuse: bool) -> dict:
    dlcc_pin.files.config.MOTIONS.clear()
    dlcc_pin.capacity.bounds.TERMS.clear()
    dlcc_pin.files.config.MOTIONS_KEPT = dlcc_pin.capacity.bounds.TERMS_KEPT = 8 if reuse else 0
    clock = SimulationClock()
    dlcc_pin.capacity.dlcc.simulate = clock
    try:
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            rows = run_study(study, Path(out) / study.name, executor(workers=1), reuse=reuse)
            wall = time.perf_counter() - start
    finally:
        dlcc_pin.capacity.dlcc.simulate = clock.inner
    sims = sum(int(r["simulations"]) for r in rows if r["status"] == "ok")
    return {"mode": "reuse" if reuse else "today's behaviour", "points": len(rows),
            "failed": sum(r["status"] != "ok" for r in rows), "simulations_per_point":
            sims / len(rows), "wall_s": wall, "outside_simulations": 1 - clock.spent / wall,
            "dlcc_kg": [float(r["dlcc_kg"]) if r["status"] == "ok" else None for r in rows]}


def main():
    rows, targets = [], []
    for name, study in studies().items():
        for reuse in (False, True):
            rows.append({"study": name, **measure(study, reuse)})
        base, new = rows[-2], rows[-1]
        new["speedup"] = base["wall_s"] / new["wall_s"]
        base["speedup"] = 1.0
        gap = max(abs(a - b) for a, b in zip(base["dlcc_kg"], new["dlcc_kg"]) if a and b)
        targets += [f"{name}: {new['simulations_per_point']:.2f} simulations per point (target "
                    f"<= 2.0): {'met' if new['simulations_per_point'] <= 2.0 else 'not met'}",
                    f"{name}: {new['outside_simulations']:.0%} of the wall time outside "
                    f"simulations (target <= 20 %): "
                    f"{'met' if new['outside_simulations'] <= 0.2 else 'not met'}; "
                    f"{new['speedup']:.2f}x today's behaviour; DLCCs within {gap:.3f} kg of it"]
    print(table(rows, ["study", "mode", "points", "failed", "simulations_per_point", "wall_s",
                       "outside_simulations", "speedup"]))
    print("\n".join(targets))
    print(f"wrote {write('study', {'rows': rows, 'targets': targets})}")


if __name__ == "__main__":
    main()
