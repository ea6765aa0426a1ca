"""Write the README's performance section from the benchmark JSON files (nothing typed by hand).

Usage: python benchmarks/report.py   (after the other benchmark scripts; rewrites the part of
README.md between the performance markers). The docs build puts :func:`section` into
docs/performance.md.
"""

from __future__ import annotations

import json
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
README = Path(__file__).resolve().parents[1] / "README.md"
START, END = "<!-- performance:start -->", "<!-- performance:end -->"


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
    return lines + [""] + [f"- {t}" for t in data.get("targets", [])] + [""]


def dlcc(data) -> list[str]:
    lines = ["A whole DLCC search to 0.01 kg against the straightforward one (scipy's CARE every "
             "step, plain bisection over 0-20 kg), measured in the same run (`benchmarks/dlcc.py`):",
             "", "| case | search | DLCC (kg) | simulations | wall (s) | speed-up |",
             "|---|---|---|---|---|---|"]
    for r in data["rows"]:
        lines.append(f"| {r['case']} | {r['search']} | {r['dlcc_kg']:.3f} | {r['simulations']} | "
                     f"{r['wall_s']:.1f} | {r['speedup_vs_straightforward']:.1f}x |")
    return lines + [""] + [f"- {t}" for t in data.get("targets", [])] + [""]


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
    return lines + [""] + [f"- {t}" for t in data.get("targets", [])] + [""]


def study(data) -> list[str]:
    lines = ["Studies with and without reusing what their points share, one worker, in the same "
             "run (`benchmarks/study.py`):", "",
             "| study | mode | points | simulations per point | wall (s) | outside simulations | "
             "speed-up |", "|---|---|---|---|---|---|---|"]
    for r in data["rows"]:
        lines.append(f"| {r['study']} | {r['mode']} | {r['points']} | "
                     f"{r['simulations_per_point']:.2f} | {r['wall_s']:.1f} | "
                     f"{r['outside_simulations']:.0%} | {r['speedup']:.2f}x |")
    return lines + [""] + [f"- {t}" for t in data.get("targets", [])] + [""]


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
    return lines + [""] + [f"- {t}" for t in data.get("targets", [])] + [""]


def paper(data) -> list[str]:
    lines = ["`dlcc paper all` on one process and on the default workers, in the same run "
             "(CPU: the command and its workers; `benchmarks/paper.py`):", "",
             "| mode | wall (s) | CPU (s) | cores used | 6R DLCC (kg) | mobile DLCC (kg) |",
             "|---|---|---|---|---|---|"]
    for r in data["rows"]:
        lines.append(f"| {r['mode']} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | "
                     f"{r['cores_used']:.2f} | {r['sixr_kg']:.3f} | {r['mobile_kg']:.3f} |")
    return lines + [""] + [f"- {t}" for t in data.get("targets", [])] + [""]


def optimize(data) -> list[str]:
    """The optimize benchmark's own targets (its script says what it measures)."""
    return (["`dlcc optimize` at its defaults (`benchmarks/optimize.py`):", ""]
            + [f"- {t}" for t in data.get("targets", [])] + [""])


def _threads(by_setting: dict) -> str:
    """The BLAS threading of the scripts, e.g. ``1 (controllers), OpenBLAS default (the rest)``."""
    if len(by_setting) == 1:
        return next(iter(by_setting))
    return ", ".join(f"{k} ({', '.join(v)})" for k, v in by_setting.items())


def section() -> str:
    """The performance section: the machine, then every benchmark's tables and targets."""
    parts, machine, threads = [], None, {}
    for name, render in (("controllers", controllers), ("simulation", simulation),
                         ("dlcc", dlcc), ("scaling", scaling), ("cli", cli), ("study", study),
                         ("sizing", sizing), ("paper", paper), ("optimize", optimize)):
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
    body = section()
    text = README.read_text()
    if START not in text or END not in text:
        raise SystemExit(f"README.md has no {START} ... {END} markers")
    before, rest = text.split(START)
    _, after = rest.split(END)
    README.write_text(before + START + "\n" + body + END + after)
    print(f"rewrote the performance section of {README}")


if __name__ == "__main__":
    main()
