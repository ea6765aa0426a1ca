"""The same measurements on two versions of the code in one run, taking turns: before, after and
the ratio after / before.

Usage: python benchmarks/before_after.py --base REV [--rows step,simulation,search,chart,paper,suite]
       [--rounds N] [--long-rounds N] [--grid G]   (writes benchmarks/results/before_after.json)

"before" is the git revision REV, checked out in a temporary worktree (``git worktree add
--detach``, removed at the end); "after" is this tree as it is (uncommitted edits included).
Every measurement runs in another interpreter with PYTHONPATH at that tree's src (dlcc_pin
checked to be imported from there), in that tree's folder, with that tree's example case: the
step and simulation rows in one worker process per version, kept running and asked for one
measurement at a time (no start-up between turns); the command rows as the command itself.
Base and new take turns for ``--rounds`` rounds (``--long-rounds`` for the chart, paper and suite
rows; which goes first alternates), and the best (least) time of each counts: this machine is
shared and the same run varies by 2x within minutes. The targets of issue 39 are judged at the
end (:func:`targets`).

Rows (default step,simulation,search):
- step: the 6R exact-SDRE control step (us, wall and CPU) and its Pinocchio calls timed bare
  (benchmarks/step.py's short form), and their ratios (issue 39's target <= 2.0x);
- simulation: one 6R exact-SDRE run and one mobile run (wall and CPU s, in process);
- search: `dlcc run examples/cases/ur5_line.toml --figures none` (wall and CPU s), its DLCC;
- chart: `dlcc chart examples/cases/ur5_line.toml --grid G --workers 1` (wall and CPU s,
  simulations and CPU s per point), its DLCCs; G = 3 by default (a 3 x 3 chart takes about
  35 s here on a loaded machine, a 7 x 7 about 3 minutes: --grid 7 for issue 39's row);
- paper: `dlcc paper all --figures none --tol 0.01` (wall and CPU s, its DLCCs; minutes: only when asked);
- suite: `python -m pytest -q` (wall and CPU s, passed / failed counts; only when asked).
CPU s is user + system of the command and its worker processes (getrusage of the children),
or of the measuring process (in-process rows): on a loaded machine it moves less than the wall,
but it counts OpenBLAS's helper threads too (they spin when idle; a CPU above the wall is theirs:
read the wall then). Cost here (5 rounds): step about 40 s, simulation 60 s, search 35 s, chart
about 6 min at --grid 3 (a 3 x 3 chart is about 35 s a run), paper and suite many minutes a run
(use --rounds 1 or 2).
A row with DLCCs says whether every DLCC of the new version is within the search tolerance of
the base's (the case's search tolerance where it says one, else 0.01 kg).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from common import table, write
from paper import dlccs as paper_dlccs  # benchmarks/paper.py: the DLCCs of a paper folder

ROOT = Path(__file__).resolve().parents[1]
CASE = "examples/cases/ur5_line.toml"
ROUNDS = 5
TOLERANCE = 0.01  # kg, the search's default tolerance
ROWS = ("step", "simulation", "search", "chart", "paper", "suite")
IN_PROCESS = ("step", "simulation")  # measured by a worker process per version, kept running


class Simulations:
    """One 6R and one mobile exact-SDRE run (2 kg) a call: their wall and CPU s (this
    process's: on a loaded machine it moves less than the wall)."""

    def __init__(self):
        from dlcc_pin.control.sdc import SDCModel
        from dlcc_pin.control.sdre import ControllerSpec, build_controller
        from dlcc_pin.paper import cases
        from dlcc_pin.sim.simulate import simulate

        self.simulate, self.runs = simulate, {}
        for name in ("sixr", "mobile"):
            spec = ControllerSpec(kind="exact")
            case = cases.case(name, controller=spec)
            plant = case.robot.with_payload(2.0)
            model = SDCModel(plant)
            controller = build_controller(spec, model, case.desired, *case.weights())
            self.runs[name] = (plant, controller, model, case.desired, case.sim, case.base,
                               case.contacts)

    def __call__(self) -> dict:
        out = {}
        for name, (plant, controller, model, desired, sim, base, contacts) in self.runs.items():
            start, cpu = time.perf_counter(), time.process_time()
            self.simulate(plant, controller, model, desired, sim, base=base, contacts=contacts)
            out[f"{name}_cpu_s"] = time.process_time() - cpu
            out[f"{name}_s"] = time.perf_counter() - start
        return out


def serve(row: str) -> None:
    """A worker: builds the row's probe, then prints one JSON line of measurements per line
    read."""
    if row == "step":
        import step  # benchmarks/step.py; imported here: it imports dlcc_pin, which the
        # harness process itself does not

        probe = step.Probe()
    else:
        probe = Simulations()
    for _ in sys.stdin:
        print(json.dumps(probe()), flush=True)


def environment(tree: Path) -> dict:
    return {**os.environ, "PYTHONPATH": str(tree / "src")}


def timed(command: list[str], tree: Path, check: bool = True) -> tuple[float, float, str]:
    """(wall s, CPU s of it and its children, stdout) of ``command`` run in ``tree``; a failed
    command raises unless ``check`` is False."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(command, cwd=tree, env=environment(tree), capture_output=True,
                          text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if check and done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} in {tree} failed ({done.returncode}):\n"
                           f"{done.stderr[-3000:]}")
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    return wall, cpu, done.stdout


def workers(row: str, trees: dict, rounds: int, folder: Path) -> dict:
    """{version: [measurements]}: one worker per version in a fresh interpreter on its tree
    (dlcc_pin checked to come from there), asked in turns, ``rounds`` times each."""
    script = Path(__file__).resolve().parent
    started = {}
    for version, tree in trees.items():
        code = (f"import sys; sys.path.insert(0, {str(script)!r}); import dlcc_pin, pathlib; "
                f"assert pathlib.Path(dlcc_pin.__file__).is_relative_to({str(tree / 'src')!r}), "
                f"dlcc_pin.__file__; import before_after; before_after.serve({row!r})")
        errors = open(folder / f"{version}.err", "w+")  # noqa: SIM115 (closed below)
        started[version] = (subprocess.Popen([sys.executable, "-c", code], cwd=tree,
                                             env=environment(tree), stdin=subprocess.PIPE,
                                             stdout=subprocess.PIPE, stderr=errors, text=True),
                            errors)
    runs = {version: [] for version in trees}
    try:
        for r in range(rounds):
            for version in turns(r):
                process, errors = started[version]
                process.stdin.write("\n")
                process.stdin.flush()
                line = process.stdout.readline()
                if not line:
                    errors.seek(0)
                    raise RuntimeError(f"the {version} worker of {row} failed:\n"
                                       f"{errors.read()[-3000:]}")
                runs[version].append(json.loads(line))
    finally:
        for process, errors in started.values():
            process.stdin.close()
            process.wait()
            errors.close()
    return runs


def turns(r: int) -> tuple[str, str]:
    """Who goes first in round r: alternately base and new."""
    return ("base", "new") if r % 2 == 0 else ("new", "base")


def dlcc(*args: str) -> list[str]:
    return [sys.executable, "-m", "dlcc_pin.cli", *args]


def search(tree: Path, out: Path) -> dict:
    wall, cpu, _ = timed(dlcc("run", CASE, "--figures", "none", "--out", str(out),
                              "--force"), tree)
    found = json.loads(next(out.rglob("dlcc.json")).read_text())
    return {"wall_s": wall, "cpu_s": cpu, "simulations": found.get("simulations"),
            "dlccs": {"ur5_line": found["dlcc_kg"]}, "tol_kg": found.get("tol_kg", TOLERANCE)}


def chart(tree: Path, out: Path, grid: int) -> dict:
    wall, cpu, _ = timed(dlcc("chart", CASE, "--grid", str(grid), "--out", str(out),
                              "--workers", "1"), tree)
    return chart_result(out, wall, cpu) | {"tol_kg": case_tol(tree)}


def case_tol(tree: Path) -> float:
    """The search tolerance (kg) of the tree's example case ([search] tol), else the default."""
    data = tomllib.loads((tree / CASE).read_text())
    return float(data.get("search", {}).get("tol", TOLERANCE))


def chart_result(out: Path, wall: float, cpu: float) -> dict:
    """The chart row of a `dlcc chart` output folder."""
    found = json.loads(next(out.rglob("chart.json")).read_text())
    values = [x for row in found["dlcc_kg"] for x in (row if isinstance(row, list) else [row])]
    points = len(values)
    return {"wall_s": wall, "cpu_s": cpu, "cpu_s_per_point": cpu / points,
            "simulations_per_point": found["simulations"] / points,
            "dlccs": {f"point {i}": v for i, v in enumerate(values)}}


def paper(tree: Path, out: Path) -> dict:
    # --tol: the reproduction's default, given (before df3e2e8 `dlcc paper` without it crashed)
    wall, cpu, _ = timed(dlcc("paper", "all", "--out", str(out), "--force", "--figures",
                              "none", "--tol", "0.01"), tree)
    found = {k: v for k, v in paper_dlccs(out).items() if "weight scale" not in k}
    return {"wall_s": wall, "cpu_s": cpu, "dlccs": found}


def suite(tree: Path, out: Path) -> dict:
    """The whole suite's wall and CPU s, and its counts (a failing test is counted, not fatal:
    the time is still the suite's)."""
    wall, cpu, text = timed([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"],
                            tree, check=False)
    counts = dict.fromkeys(("passed", "failed", "errors"), 0.0)
    for number, word in re.findall(r"(\d+) (passed|failed|errors?)\b", text.splitlines()[-1]
                                   if text.strip() else ""):
        counts["errors" if word.startswith("error") else word] = float(number)
    return {"wall_s": wall, "cpu_s": cpu, **counts}


def measure(row: str, tree: Path, grid: int) -> dict:
    """A command row's measurement on ``tree``, in a fresh output folder."""
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "out"
        if row == "chart":
            return chart(tree, out, grid)
        return {"search": search, "paper": paper, "suite": suite}[row](tree, out)


def best(runs: list[dict]) -> dict:
    """The least of each time over the rounds (s or us); the other entries of the last."""
    out = dict(runs[-1])
    for key in out:
        if key.endswith(("_s", "_us", "_per_point")) and key != "simulations_per_point":
            out[key] = min(r[key] for r in runs)
    if "step_us" in out:
        out["step_over_pinocchio"] = out["step_us"] / out["pinocchio_floor_us"]
        out["step_cpu_over_pinocchio"] = out["step_cpu_us"] / out["pinocchio_floor_us"]
    return out


def compare(row: str, base: dict, new: dict) -> tuple[list[dict], str | None]:
    lines = [{"row": row, "measure": key, "base": float(base[key]), "new": float(new[key]),
              "new_over_base": new[key] / base[key] if base[key] else float("nan")}
             for key in base if key not in ("dlccs", "tol_kg") and base[key] is not None]
    if "dlccs" not in base:
        return lines, None
    tol = base.get("tol_kg", TOLERANCE)
    gaps = {k: abs(new["dlccs"][k] - v) for k, v in base["dlccs"].items()
            if v is not None and new["dlccs"].get(k) is not None}
    missing = sorted(set(base["dlccs"]) ^ set(new["dlccs"]))
    if not gaps:
        return lines, f"{row}: no DLCC found in both versions"
    worst = max(gaps, key=gaps.get)
    verdict = (f"{row}: DLCCs {'agree' if gaps[worst] <= tol and not missing else 'DIFFER'}: "
               f"largest gap {gaps[worst]:.4g} kg ({worst}: {base['dlccs'][worst]:.4f} -> "
               f"{new['dlccs'][worst]:.4f} kg) over {len(gaps)}, tolerance {tol:g} kg"
               + (f"; only in one version: {', '.join(missing)}" if missing else ""))
    return lines, verdict


def worktree(rev: str, folder: Path) -> Path:
    tree = folder / "base"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), rev],
                   check=True, capture_output=True)
    return tree


def targets(lines: list[dict]) -> list[str]:
    """Issue 39's targets, from the rows measured: the step <= 2.0x its Pinocchio calls, `dlcc
    paper all` <= half the base's wall, a chart point <= 0.25x a lone run's CPU (the search row:
    `dlcc run` of the same case)."""
    got = {(r["row"], r["measure"]): r for r in lines}
    out = []
    if ("step", "step_over_pinocchio") in got:
        ratio = got["step", "step_over_pinocchio"]["new"]
        out.append(f"step: {ratio:.2f}x its Pinocchio calls timed bare (target <= 2.0x): "
                   f"{'met' if ratio <= 2.0 else 'not met'}")
    if ("paper", "wall_s") in got:
        ratio = got["paper", "wall_s"]["new_over_base"]
        out.append(f"dlcc paper all: {ratio:.2f}x the base's wall (target <= 0.5): "
                   f"{'met' if ratio <= 0.5 else 'not met'}")
    if ("chart", "cpu_s_per_point") in got and ("search", "cpu_s") in got:
        share = {v: got["chart", "cpu_s_per_point"][v] / got["search", "cpu_s"][v]
                 for v in ("base", "new")}
        out.append(f"chart point: {share['new']:.2f}x a lone run's CPU (base {share['base']:.2f}x; "
                   f"target <= 0.25): {'met' if share['new'] <= 0.25 else 'not met'}")
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", required=True, help="the git revision to compare against")
    parser.add_argument("--rows", default="step,simulation,search",
                        help=f"comma-separated, of {','.join(ROWS)}")
    parser.add_argument("--rounds", type=int, default=ROUNDS)
    parser.add_argument("--long-rounds", type=int, default=1,
                        help="rounds of the chart, paper and suite rows (minutes each)")
    parser.add_argument("--grid", type=int, default=3, help="the chart row's points per axis")
    args = parser.parse_args()
    rows = args.rows.split(",")
    unknown = sorted(set(rows) - set(ROWS))
    if unknown:
        parser.error(f"unknown rows {', '.join(unknown)}; choose of {', '.join(ROWS)}")
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", args.base], check=True,
                            capture_output=True, text=True).stdout.strip()
    lines, verdicts, walls, raw = [], [], {}, {}
    with tempfile.TemporaryDirectory() as folder:
        base_tree = worktree(commit, Path(folder))
        try:
            trees = {"base": base_tree, "new": ROOT}
            for row in rows:
                start = time.perf_counter()
                if row in IN_PROCESS:
                    runs = workers(row, trees, args.rounds, Path(folder))
                else:
                    runs = {"base": [], "new": []}
                    for r in range(args.rounds if row == "search" else args.long_rounds):
                        for version in turns(r):
                            runs[version].append(measure(row, trees[version], args.grid))
                walls[row], raw[row] = time.perf_counter() - start, runs
                got, verdict = compare(row, best(runs["base"]), best(runs["new"]))
                lines += got
                verdicts += [verdict] if verdict else []
                print(table(got, ["row", "measure", "base", "new", "new_over_base"]), flush=True)
                print(verdict or "", f"({walls[row]:.0f} s)", flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                            str(base_tree)], check=False, capture_output=True)
    print(table(lines, ["row", "measure", "base", "new", "new_over_base"]))
    found = targets(lines) + verdicts
    print("\n".join(found))
    payload = {"base": args.base, "base_commit": commit, "rounds": args.rounds,
               "long_rounds": args.long_rounds, "grid": args.grid, "rows": lines,
               "targets": found, "row_wall_s": walls, "runs": raw}
    print(f"wrote {write('before_after', payload)}")


if __name__ == "__main__":
    main()
