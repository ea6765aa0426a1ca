"""The performance tables from the benchmark JSON files (nothing typed by hand).

Usage: python benchmarks/report.py   (after the other benchmark scripts; prints the tables as
Markdown). The docs build puts :func:`section` into docs/performance.md, so the page is always
the tables of the JSON files in benchmarks/results/.
"""

from __future__ import annotations

import json
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def load(name):
    path = RESULTS / f"{name}.json"
    return json.loads(path.read_text()) if path.exists() else None


def controllers(data) -> list[str]:
    lines = ["Time per control step on the same states (400 consecutive 1 ms steps, 2 kg payload, "
             "a ~1 mrad tracking error): the feedback law alone (given the SDC matrices for the "
             "controllers that read them) and the whole control step from the measured state "
             "(error, feedforward, SDC matrices when read, feedback); ratios to scipy's "
             "`solve_continuous_are` per step and to the frozen LQR; the largest gain error "
             "against the exact SDRE gain (`benchmarks/controllers.py`):", ""]
    for case, block in data.items():
        if case in ("machine", "targets"):
            continue
        lines += [f"*{case}* (n = {block['n']} states)", "",
                  "| controller | feedback (us) | vs scipy | control step (us) | vs frozen LQR | "
                  "gain error |", "|---|---|---|---|---|---|"]
        for r in block["rows"]:
            lines.append(f"| {r['controller']} | {r['feedback_us']:.1f} | "
                         f"{r['feedback_vs_scipy']:.1f}x | {r['step_us']:.1f} | "
                         f"{r['step_vs_lqr']:.2f}x | {r['gain_error']:.2g} |")
        lines.append("")
    return lines + [f"- {t}" for t in data.get("targets", [])] + [""]


def simulation(data) -> list[str]:
    lines = ["Closed-loop steps per second and where a step's time goes "
             "(`benchmarks/simulation.py`):", "",
             "| case | controller | steps/s | Pinocchio | controller | integrator | other "
             "| step / Pinocchio |",
             "|---|---|---|---|---|---|---|---|"]
    for r in data["rows"]:
        lines.append(f"| {r['case']} | {r['controller']} | {r['steps_per_s']:.0f} | "
                     f"{r['pinocchio_frac']:.0%} | {r['controller_frac']:.0%} | "
                     f"{r['integrator_frac']:.0%} | {r['other_frac']:.0%} | "
                     f"{r['step_vs_pinocchio']:.2f}x |")
    return lines + targets(data)


def step(data) -> list[str]:
    lines = ["Where a 6R exact-SDRE control step goes, part by part: each part whole beside its "
             "floor, the Pinocchio and LAPACK/BLAS calls it makes timed bare at the same arguments "
             "(`benchmarks/step.py`):", "",
             "| part | per step | whole (us) | floor (us) | whole / floor | share |",
             "|---|---|---|---|---|---|"]
    for r in data["parts"]:
        known = r["floor_us"] > 0  # False for NaN: a part with no bare floor
        floor = f"{r['floor_us']:.2f}" if known else "-"
        ratio = f"{r['whole_over_floor']:.2f}x" if known else "-"
        lines.append(f"| {r['part']} | {r['per_step']:g} | {r['whole_us']:.2f} | {floor} | "
                     f"{ratio} | {r['share']:.0%} |")
    return lines + ["", f"- {data['target']}", ""]


def before_after(data) -> list[str]:
    lines = [f"This round's code against {data['base']} ({data['base_commit'][:7]}), in turns, "
             f"the best of {data['rounds']} rounds each (the chart, paper and suite rows: "
             f"{data.get('long_rounds', data['rounds'])}; `benchmarks/before_after.py`):", "",
             "| row | measure | before | after | after / before |", "|---|---|---|---|---|"]
    for r in data["rows"]:
        lines.append(f"| {r['row']} | {r['measure']} | {r['base']:.4g} | {r['new']:.4g} | "
                     f"{r['new_over_base']:.2f} |")
    return lines + targets(data)


def blas(data) -> list[str]:
    lines = ["Two 6R simulations in two processes at once on the 2 cores, with OpenBLAS at its "
             "default threads and at the one thread `dlcc` sets (`benchmarks/threads.py`):", "",
             "| setting | best pair (s) | mean pair (s) | mean vs default |", "|---|---|---|---|"]
    for r in data["rows"]:
        lines.append(f"| {r['setting']} | {r['best_s']:.2f} | {r['mean_s']:.2f} | "
                     f"{r['mean_vs_default']:.2f}x |")
    return lines + [""]


def dlcc(data) -> list[str]:
    lines = ["A whole DLCC search to 0.01 kg against the straightforward one (scipy's CARE every "
             "step, plain bisection over 0-20 kg), measured in the same run (`benchmarks/dlcc.py`):",
             "", "| case | search | DLCC (kg) | simulations | wall (s) | speed-up |",
             "|---|---|---|---|---|---|"]
    for r in data["rows"]:
        lines.append(f"| {r['case']} | {r['search']} | {r['dlcc_kg']:.3f} | {r['simulations']} | "
                     f"{r['wall_s']:.1f} | {r['speedup_vs_straightforward']:.1f}x |")
    return lines + targets(data)


def scaling(data) -> list[str]:
    lines = ["Per-step cost against the number of joints (`benchmarks/scaling.py`):", "",
             "| robot | states | scipy CARE (us) | exact SDRE (us) | exact speed-up | series (us) | "
             "split series (us) | series build per anchor (ms) |", "|---|---|---|---|---|---|---|---|"]
    for r in data["rows"]:
        lines.append(f"| {r['robot']} | {r['states']} | {r['scipy_care_us']:.0f} | "
                     f"{r['exact_us']:.0f} | {r['exact_speedup']:.1f}x | {r['series_us']:.1f} | "
                     f"{r['split_series_us']:.0f} | {r['series_build_ms_per_anchor']:.2f} |")
    return lines + [""]


def cli(data) -> list[str]:
    lines = ["Where a command's time goes, against the search it exists to run (fresh interpreter "
             "each; the verdict: when the DLCC line came out; figures: the report and its "
             "figures; `benchmarks/cli.py`):", "",
             "| command | wall (s) | verdict (s) | search (s) | simulations | robot | desired "
             "motion | bounds | figures | writing | imports and other | target (s) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in data["rows"]:
        verdict = f"{r['verdict_s']:.2f}" if r.get("verdict_s") is not None else "-"
        name = r["command"] + (" (earlier run)" if r.get("earlier_run") else "")
        lines.append(f"| {name} | {r['wall_s']:.2f} | {verdict} | {r['search_s']:.2f} | "
                     f"{r['simulations']} | {r['robot_s']:.2f} | {r['desired motion_s']:.2f} | "
                     f"{r['bounds_s']:.2f} | {r['figures_s']:.2f} | {r['writing_s']:.2f} | "
                     f"{r['imports_and_other_s']:.2f} | {r['target_s']:.2f} |")
    return lines + targets(data)


def study(data) -> list[str]:
    lines = ["Studies at scale (`benchmarks/study.py`). The coordinator with instant points (a "
             "row made at once in place of a search: what is left is its own work), in this "
             "process and on a Dask LocalCluster; *client* is the coordinating thread's CPU, "
             "*process* all of that process's (a LocalCluster's scheduler runs in it):", "",
             "| run | points | points/s | client (ms/point) | client share of the wall time | "
             "process (ms/point) |", "|---|---|---|---|---|---|"]
    for r in data["scale"]:
        lines.append(f"| {r['run']} | {r['points']} | {r['points_per_s']:.0f} | "
                     f"{r['client_ms_per_point']:.2f} | {r['client_share']:.0%} | "
                     f"{r['process_ms_per_point']:.2f} |")
    lines += ["", "The 7 x 7 UR5 load chart of `examples/cases/ur5_line.toml` in one process, its "
              "points sharing what they can (desired motions, open-loop terms, controllers whose "
              "model carries no trial payload, first-wave hints) or each a lone search, against "
              "lone `dlcc run --figures none` runs of the same case (fresh interpreters):", "",
              "| chart | mode | simulations per point | CPU per point (s) | of a lone run | "
              "lone run CPU (s) | largest DLCC change (kg) |", "|---|---|---|---|---|---|---|"]
    for r in data["charts"]:
        lines.append(f"| {r['chart']} | {r['mode']} | {r['simulations_per_point']:.2f} | "
                     f"{r['cpu_s_per_point']:.2f} | {r['of_lone_run']:.2f}x | "
                     f"{r['lone_run_cpu_s']:.2f} | {r['gap_kg']:.4f} |")
    lines += ["", *projection(data), ""]
    return lines + [f"- {t}" for t in data.get("targets", [])] + [""]


def projection(data, points: int = 10_000) -> list[str]:
    """How long ``points`` UR5 chart points take on N cores: the points' CPU shared out, or the
    coordinating process's own cost per point on Dask, whichever is longer."""
    cpu = next(r for r in data["charts"] if r["mode"] == "points share what they can")
    dask = max((r for r in data["scale"] if r["run"].startswith("Dask")),
               key=lambda r: r["process_ms_per_point"])
    client = points * dask["process_ms_per_point"] / 1e3
    lines = [f"From these: {points:,} points of that chart on N cores take about {points:,} x "
             f"{cpu['cpu_s_per_point']:.2f} s / N of computing, and the coordinating process "
             f"needs at least {client:.0f} s of its own ({dask['process_ms_per_point']:.1f} ms per "
             "point with a LocalCluster's scheduler beside it, the slower Dask row above), "
             "whichever is longer:", "",
             "| cores | 10,000 points | bound by |", "|---|---|---|"]
    for cores in (2, 8, 64, 256, 1024):
        compute = points * cpu["cpu_s_per_point"] / cores
        took = max(compute, client)
        lines.append(f"| {cores}{' (this machine)' if cores == 2 else ''} | {_duration(took)} | "
                     f"{'the points' if compute >= client else 'the coordinator'} |")
    return lines


def _duration(seconds: float) -> str:
    if seconds >= 3600:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.0f} s"


def sizing(data) -> list[str]:
    lines = ["What each run of `dlcc size` costs against its first (the aim, a whole run at the "
             "target payload), with the case rebuilt for every trial size (as before) and "
             "resized in place, in the same run (`benchmarks/sizing.py`):", "",
             "| case | mode | factor | runs | first run (s) | largest later run (s) | ratio | "
             "wall (s) |", "|---|---|---|---|---|---|---|---|"]
    for r in data["rows"]:
        lines.append(f"| {r['case']} | {r['mode']} | {r['scale']:.4f} | {r['runs']} | "
                     f"{r['first_s']:.2f} | {r['largest_later_s']:.2f} | {r['ratio']:.2f}x | "
                     f"{r['wall_s']:.1f} |")
    return lines + targets(data)


def paper(data) -> list[str]:
    lines = ["`dlcc paper all` on one process and on the default workers, in the same run "
             "(CPU: the command and its workers; `benchmarks/paper.py`):", "",
             "| mode | wall (s) | CPU (s) | cores used | 6R DLCC (kg) | mobile DLCC (kg) |",
             "|---|---|---|---|---|---|"]
    for r in data["rows"]:
        lines.append(f"| {r['mode']} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | "
                     f"{r['cores_used']:.2f} | {r['sixr_kg']:.3f} | {r['mobile_kg']:.3f} |")
    return lines + targets(data)


def optimize(data) -> list[str]:
    lines = ["`dlcc optimize CASE` at its defaults, this tree against "
             f"{data['baseline']} (its base on main) one right after the other; the written "
             "motion (optimized.toml) rerun with `dlcc run` (`benchmarks/optimize.py`):", "",
             "| case | before (s) | after (s) | speed-up | own motion (kg) | written before (kg) | "
             "written after (kg) | rerun (kg) | written |", "|---|---|---|---|---|---|---|---|---|"]
    for r in data["rows"]:
        lines.append(f"| {r['case']} | {r['before_s']:.0f} | {r['after_s']:.0f} | "
                     f"{r['speed_up']:.2f}x | {r['own_kg']:.3f} | {r['before_written_kg']:.3f} | "
                     f"{r['after_written_kg']:.3f} | {r['after_rerun_kg']:.3f} | "
                     f"{r['after_chosen']} |")
    return lines + targets(data)


def topp(data) -> list[str]:
    lines = ["The time-optimal timing along the UR5 line with 10 kg: this project's TOPP-RA "
             "against the toppra package on the same 401 gridpoints; each law's own shortest "
             "duration with perfect tracking on the case's 1 ms grid checks it "
             "(`benchmarks/topp.py`):", "",
             "| envelope | solver | TOPP time (s) | its law on the time grid (s) | wall (s) |",
             "|---|---|---|---|---|"]
    for r in data["toppra"]:
        if "topp_s" in r:
            lines.append(f"| {r['envelope']} | {r['solver']} | {r['topp_s']:.4f} | "
                         f"{r['law_on_grid_s']:.4f} | {r['wall_s']:.3f} |")
    lines += ["", "`dlcc pareto CASE --payload M --timing optimal`, then `dlcc run` of the written "
              "shortest.toml and of the same timing 3 % faster:", "",
              "| case | M (kg) | TOPP-RA open loop (s) | closed loop (s) | fails at (s) | uniform "
              "scaling, closed loop (s) | time-optimal / uniform | share of the open-loop speed "
              "kept | dlcc run at it (kg) | 3 % faster (kg) |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for r in data["closed_loop"]:
        lines.append(f"| {r['case']} | {r['payload_kg']:g} | {r['topp_open_loop_s']:.3f} | "
                     f"{r['closed_loop_s']:.3f} | {r['fails_below_s']:.3f} | "
                     f"{r['uniform_s']:.3f} | {r['ratio']:.3f} | {r['kept']:.0%} | "
                     f"{r['run_at_kg']:.3f} | {r['run_3pct_faster_kg']:.3f} |")
    return lines + targets(data)


def targets(data) -> list[str]:
    """A benchmark's met / not met lines, as a list after its table."""
    return [""] + [f"- {t}" for t in data.get("targets", [])] + [""]


def _threads(by_setting: dict) -> str:
    """The BLAS threading of the scripts, e.g. ``1 (controllers), OpenBLAS default (the rest)``."""
    if len(by_setting) == 1:
        return next(iter(by_setting))
    return ", ".join(f"{k} ({', '.join(v)})" for k, v in by_setting.items())


def section() -> str:
    """The performance section: the machine, then every benchmark's tables and targets."""
    parts, machine, threads = [], None, {}
    for name, render in (("before_after", before_after), ("step", step),
                         ("controllers", controllers), ("simulation", simulation),
                         ("threads", blas), ("dlcc", dlcc), ("scaling", scaling), ("cli", cli),
                         ("study", study),
                         ("sizing", sizing), ("paper", paper), ("optimize", optimize),
                         ("topp", topp)):
        data = load(name)
        if data:
            machine = machine or data["machine"]
            threads.setdefault(data["machine"].get("blas_threads", "not recorded"), []).append(name)
            parts += render(data)
    if not parts:
        raise SystemExit("no benchmark results yet: run the benchmark scripts first")
    m = machine
    head = [f"Measured on {m['processor']}, {m['cores']} cores, Python {m['python']}, "
            f"numpy {m['numpy']}, scipy {m['scipy']}, Pinocchio {m['pinocchio']}, BLAS threads: "
            f"{_threads(threads)} (a shared machine: compare the ratios, not the absolute times).",
            ""]
    return "\n".join(head + parts)


def main():
    print(section())


if __name__ == "__main__":
    main()
