"""The ``dlcc`` command."""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

from .errors import DlccError

EXIT_OK, EXIT_INPUT, EXIT_EXISTS = 0, 2, 3


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (DlccError, ValueError, FileNotFoundError) as exc:
        if args.debug:
            raise
        print(f"dlcc: {exc}", file=sys.stderr)
        return EXIT_INPUT


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dlcc", description="Dynamic load carrying capacity of "
                                     "manipulators under closed-loop SDRE control.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = parser.add_subparsers(required=True)

    paper = sub.add_parser("paper", help="reproduce the paper's cases (DLCC, figures, summaries)")
    paper.add_argument("case", choices=["sixr", "mobile", "all"])
    paper.add_argument("--out", type=Path, default=Path("out"), help="output folder (default out)")
    paper.add_argument("--controller", default="exact,series",
                       help="comma-separated: exact, series, lqr (default exact,series)")
    paper.add_argument("--dt", type=float, default=1e-3, help="integration step and control "
                       "period, s (default 1e-3)")
    paper.add_argument("--tol", type=float, default=0.01, help="search tolerance, kg")
    paper.add_argument("--force", action="store_true", help="replace an existing output folder")
    paper.add_argument("--json", action="store_true", help="print the summaries as JSON")
    paper.set_defaults(func=_paper)

    info = sub.add_parser("info", help="load a robot and print what the toolkit reads from it")
    info.add_argument("robot", help="URDF path, models/urdf name or example-robot-data name")
    info.add_argument("--frame", default="ee", help="payload frame (default ee)")
    info.set_defaults(func=_info)
    return parser


def _paper(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from . import paper

    cases = paper.CASES if args.case == "all" else (args.case,)
    kinds = tuple(k.strip() for k in args.controller.split(",") if k.strip())
    for name in cases:
        folder = args.out / name
        if folder.exists() and not args.force:
            print(f"dlcc: {folder} exists; use --force to replace it or --out elsewhere",
                  file=sys.stderr)
            return EXIT_EXISTS
    summaries = {}
    for name in cases:
        folder = args.out / name
        if folder.exists():
            shutil.rmtree(folder)
        print(f"{name}: searching the DLCC with {', '.join(kinds)} ...", file=sys.stderr)
        summary = paper.reproduce(name, args.out, kinds, dt=args.dt, control_period=args.dt,
                                  tol=args.tol, progress=_progress())
        summaries[name] = summary
        if not args.json:
            _print_summary(summary)
    if args.json:
        print(json.dumps(summaries, indent=2, default=float))
    return EXIT_OK


def _progress():
    if not sys.stderr.isatty():
        return None

    def show(trial):
        state = "holds" if trial.feasible else f"fails ({trial.check.binding})"
        print(f"  {trial.mass:9.4f} kg: {state}", file=sys.stderr)

    return show


def _print_summary(summary: dict) -> None:
    name, reported = summary["case"], summary["paper"]["dlcc_kg"]
    print(f"\n{name}: paper reports DLCC = {reported} kg")
    for kind, r in summary["results"].items():
        b = r["binding"]
        where = f" on {b['joint']}" if b["joint"] else ""
        print(f"  {kind:<7} DLCC = {r['dlcc_kg']:.3f} kg (+- {r['tol_kg']} kg), bound by "
              f"{b['constraint']}{where} at t = {b['time']:.2f} s, {r['simulations']} simulations; "
              f"open-loop bound {r['open_loop_bound_kg']['mass']:.3f} kg, largest error "
              f"{r['largest_error_m'] * 1e3:.2f} mm at {r['largest_error_time_s']:.2f} s")
    print(f"  figures: {len(summary['figures'])} files")


def _info(args) -> int:
    from .robot import load_robot

    robot = load_robot(args.robot, payload_frame=args.frame)
    print(robot.summary())
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
