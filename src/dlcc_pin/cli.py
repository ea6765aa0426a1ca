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
    _output_options(paper)
    paper.add_argument("--controller", default="exact,series",
                       help="comma-separated: exact, series, lqr (default exact,series)")
    paper.add_argument("--dt", type=float, default=1e-3, help="integration step and control "
                       "period, s (default 1e-3)")
    paper.add_argument("--tol", type=float, default=0.01, help="search tolerance, kg")
    paper.set_defaults(func=_paper)

    run = sub.add_parser("run", help="DLCC of any robot and task described by a case file")
    run.add_argument("case", type=Path, help="a TOML case file (see examples/cases/)")
    _output_options(run)
    run.add_argument("--controller", choices=["exact", "series", "lqr"], help="override")
    run.add_argument("--order", type=int, help="series order (override)")
    run.add_argument("--expansion", choices=["trajectory", "split"],
                     help="series: about the desired trajectory, or the paper's split (override)")
    run.add_argument("--tol", type=float, help="search tolerance, kg (override)")
    run.add_argument("--payload-max", type=float, help="largest payload tried, kg (override)")
    run.set_defaults(func=_run)

    study = sub.add_parser("study", help="many DLCCs over a grid of case variations (resumable)")
    study.add_argument("study", type=Path, help="a TOML study file (see examples/studies/)")
    study.add_argument("--out", type=Path, default=Path("out"), help="output folder (default out)")
    study.add_argument("--workers", type=int, help="local processes (default: all cores; 1: serial)")
    study.add_argument("--scheduler", help="a Dask scheduler address, e.g. tcp://host:8786")
    study.set_defaults(func=_study)

    size = sub.add_parser("size", help="smallest stall-torque scale that carries a payload")
    size.add_argument("case", type=Path, help="a TOML case file")
    size.add_argument("--payload", type=float, required=True, help="target payload, kg")
    size.add_argument("--joints", help="comma-separated joints to scale (default: all)")
    size.set_defaults(func=_size)

    robots = sub.add_parser("robots", help="list the example-robot-data robots usable by name")
    robots.set_defaults(func=_robots)

    plot = sub.add_parser("plot", help="redraw the figures of a saved result folder")
    plot.add_argument("result", type=Path, help="a folder written by `dlcc run`")
    plot.set_defaults(func=_plot)

    play = sub.add_parser("play", help="write a self-contained HTML playback of a saved result")
    play.add_argument("result", type=Path, help="a folder written by `dlcc run`")
    play.add_argument("--fps", type=int, default=25, help="frames per second (default 25)")
    play.add_argument("--live", action="store_true",
                      help="also serve it on a live meshcat server until Ctrl-C")
    play.set_defaults(func=_play)

    info = sub.add_parser("info", help="load a robot and print what the toolkit reads from it")
    info.add_argument("robot", help="URDF path, models/urdf name or example-robot-data name")
    info.add_argument("--frame", default="ee", help="payload frame (default ee)")
    info.set_defaults(func=_info)
    return parser


def _output_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder (default out)")
    parser.add_argument("--force", action="store_true", help="replace an existing result folder")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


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
        zmp = r["open_loop_zmp_bound_kg"]
        bounds = f"open-loop bounds: torque {r['open_loop_bound_kg']['mass']:.3f} kg" + (
            f", ZMP {zmp['mass']:.3f} kg" if zmp else "")
        print(f"  {kind:<7} DLCC = {r['dlcc_kg']:.3f} kg (+- {r['tol_kg']} kg), bound by "
              f"{b['constraint']}{where} at t = {b['time']:.2f} s, {r['simulations']} simulations; "
              f"{bounds}; largest error {r['largest_error_m'] * 1e3:.2f} mm at "
              f"{r['largest_error_time_s']:.2f} s")
    print(f"  figures: {len(summary['figures'])} files")


def _run(args) -> int:
    from . import config
    from .dlcc import search

    overrides = {}
    if args.controller:
        overrides.setdefault("controller", {})["kind"] = args.controller
    for key in ("order", "expansion"):
        if getattr(args, key) is not None:
            overrides.setdefault("controller", {})[key] = getattr(args, key)
    if args.tol is not None:
        overrides.setdefault("search", {})["tol"] = args.tol
    if args.payload_max is not None:
        overrides.setdefault("search", {})["max_mass"] = args.payload_max
    case_file = config.read(args.case, overrides)
    folder = args.out / case_file.case.name
    if folder.exists() and not args.force:
        print(f"dlcc: {folder} exists; use --force to replace it or --out elsewhere",
              file=sys.stderr)
        return EXIT_EXISTS
    with _progress_bar() as progress:
        result = search(case_file.case, tol=case_file.tol, max_mass=case_file.max_mass,
                        progress=progress)
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    shutil.copyfile(args.case, folder / "case.toml")
    (folder / "overrides.json").write_text(json.dumps(overrides, indent=2))
    result.save(folder / "dlcc.json")
    if result.at_dlcc is not None and result.at_dlcc.result is not None:
        result.at_dlcc.result.save(folder / "run")
        _figures(folder, case_file.case.robot.with_payload(case_file.case.payload(result.dlcc)),
                 case_file.case.delta)
    if args.json:
        print(json.dumps(result.as_dict(), indent=2, default=float))
    else:
        b = result.binding
        where = f" on {b['joint']}" if b["joint"] else ""
        print(f"{case_file.case.name}: DLCC = {result.dlcc:.3f} kg (+- {result.tol} kg), bound by "
              f"{b['constraint']}{where} at t = {b['time']:.3f} s; open-loop bound "
              f"{result.open_loop.mass:.3f} kg, static {result.static.mass:.3f} kg; "
              f"{result.simulations} simulations -> {folder}")
        if b["reason"]:
            print(f"  infeasible even without payload: {b['reason']}")
    return EXIT_OK


class _progress_bar:
    """A tqdm counter of simulations on a terminal; nothing otherwise."""

    def __enter__(self):
        from tqdm import tqdm

        self.bar = tqdm(desc="simulations", unit="run", disable=not sys.stderr.isatty(),
                        leave=False)
        return self.update

    def update(self, trial):
        self.bar.set_postfix_str(f"{trial.mass:.3f} kg {'ok' if trial.feasible else 'fails'}")
        self.bar.update()

    def __exit__(self, *exc):
        self.bar.close()


def _saved(folder: Path):
    """Robot (with the payload at its DLCC), delta and the run saved in a result folder."""
    from . import config
    from .simulate import SimResult

    if not (folder / "case.toml").exists() or not (folder / "run.npz").exists():
        raise FileNotFoundError(f"{folder} is not a result folder written by `dlcc run` "
                                "(no case.toml or run.npz)")
    data = config.load_toml(folder / "case.toml")
    robot = config.robot_from(data, folder)
    record = json.loads((folder / "dlcc.json").read_text())
    payload = config.payload_of(data, record["dlcc_kg"])
    return robot.with_payload(payload), data["constraints"]["delta"], SimResult.load(folder / "run")


def _figures(folder: Path, robot, delta: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from .plots import run_figures
    from .simulate import SimResult

    run_figures(SimResult.load(folder / "run"), robot, delta, folder / "figures")


def _plot(args) -> int:
    robot, delta, _ = _saved(args.result)
    _figures(args.result, robot, delta)
    print(f"figures in {args.result / 'figures'}")
    return EXIT_OK


def _play(args) -> int:
    from .viz import playback_html, serve

    robot, _, run = _saved(args.result)
    path = playback_html(robot, run, args.result / "playback.html", fps=args.fps)
    print(f"wrote {path} (open it in a browser)")
    if args.live:
        serve(robot, run, fps=args.fps)
    return EXIT_OK


def _study(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from .plots import study_figures
    from .study import close, executor, read_study, run_study

    study = read_study(args.study)
    folder = args.out / study.name
    folder.mkdir(parents=True, exist_ok=True)
    table = folder / "results.csv"
    pool = executor(args.workers, args.scheduler)
    try:
        rows = run_study(study, table, pool, progress=sys.stderr.isatty())
    finally:
        close(pool)
    points = study.base["task"].get("points") or [study.base["task"].get("upper_left")]
    start = points[0] if study.base["task"].get("kind") != "joint" else None
    study_figures(rows, study.axes, folder / "figures", start)
    failed = [r for r in rows if r["status"] != "ok"]
    print(f"{study.name}: {len(rows)} cases in {table}" + (f", {len(failed)} failed (see the "
                                                          "status column)" if failed else ""))
    return EXIT_OK


def _size(args) -> int:
    from . import config
    from .study import size_motors

    data = config.load_toml(args.case)
    joints = args.joints.split(",") if args.joints else None
    result = size_motors(data, args.case.parent, args.payload, joints)
    print(f"stall torques x {result['scale']:.4f} carry {args.payload} kg "
          f"({result['simulations']} simulations):")
    for name, (u_s, w_s) in result["motors"].items():
        print(f"  {name:<24} {u_s:9.3f} N m  (no-load {w_s:g} rad/s)")
    return EXIT_OK


def _robots(args) -> int:
    import example_robot_data as erd

    for name in sorted(erd.ROBOTS):
        loader = erd.ROBOTS[name]
        kind = "URDF" if str(getattr(loader, "urdf_filename", "")).endswith(".urdf") else "other"
        flyer = " (free flyer in example-robot-data; loaded here with a fixed base)" if getattr(
            loader, "free_flyer", False) else ""
        print(f"{name:<28} {kind}{flyer}")
    return EXIT_OK


def _info(args) -> int:
    from .robot import load_robot

    robot = load_robot(args.robot, payload_frame=args.frame)
    print(robot.summary())
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
