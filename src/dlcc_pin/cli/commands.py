"""One handler per ``dlcc`` subcommand: the parsed flags into one job's values, the job, what
it prints; each returns the exit code. The jobs (and what they load: Pinocchio, scipy,
matplotlib) are imported inside the handlers, so that ``dlcc --help`` and a bad flag answer at
once (start-up time)."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import DlccError, TaskError
from . import values
from .progress import Printed

EXIT_OK, EXIT_INPUT, EXIT_EXISTS, EXIT_FILL_IN, EXIT_INTERRUPTED = 0, 2, 3, 4, 130
"""The exit codes (:mod:`dlcc_pin.cli`); EXIT_FILL_IN: `dlcc init` wrote a case to fill in (the
robot file lacks motor or inertia data)."""


def _print_json(obj) -> None:
    """``obj`` as valid JSON on stdout (numpy values converted, inf and nan as strings, as in
    the records)."""
    from ..provenance import dumps  # here: start-up time

    print(dumps(obj))


def paper(args) -> int:
    from ..paper.cases import CASES  # here: start-up time (as every job below)
    from ..paper.reproduce import reproduce_all, summary_text

    cases = CASES if args.case == "all" else (args.case,)
    kinds = tuple(k.strip() for k in args.controller.split(",") if k.strip())
    unknown = [k for k in kinds if k not in ("exact", "series", "lqr")]
    if not kinds or unknown:
        raise DlccError(f"--controller {args.controller!r}: give one or more of exact, series, "
                        "lqr, separated by commas")
    tol = {} if args.tol is None else {"tol": args.tol}  # else reproduce_all's default
    summaries = reproduce_all(cases, args.out, kinds, args.force, dt=args.dt,
                              control_period=args.dt, progress=Printed(),
                              variants=not args.no_variants, figures=args.figures,
                              workers=args.workers, **tol)
    if args.json:
        _print_json(summaries)
    else:
        print("\n\n".join(summary_text(s) for s in summaries.values()))
    return EXIT_OK


def run(args) -> int:
    from ..jobs.run import run_case  # here: start-up time

    overrides, flags = values.run_overrides(args)

    def verdict(result, folder):  # the moment the search ends; the folder is written next
        if not args.json:
            print(f"{result.summary()} -> {folder}", flush=True)

    result, folder = run_case(args.case, args.out, overrides, args.force, Printed(),
                              figures=args.figures, announce=verdict, flags=flags)
    if args.json:
        _print_json(result.as_dict())
    elif args.figures != "none":
        print(f"  report: {folder / 'report.html'}")
    return EXIT_OK


def study(args) -> int:
    from ..jobs.study import study  # here: start-up time

    rows, folder = study(args.study, args.out, args.workers, args.scheduler, args.keep_failed,
                         Printed(), args.long)
    failed = [r for r in rows if r["status"] != "ok"]
    print(f"{folder.name}: {len(rows)} cases in {folder / 'results.csv'}" + (
        f", {len(failed)} failed (see the status column)" if failed else ""))
    return EXIT_OK


def chart(args) -> int:
    from ..jobs.chart import chart_case  # here: start-up time

    axes, ranges = values.parse_axes(args.axes), values.parse_ranges(args.range)
    result, folder = chart_case(args.case, args.out, axes, args.grid, ranges, args.workers,
                                args.scheduler, args.keep_failed, Printed(), args.long)
    print(f"{result.summary()} -> {folder}")
    return EXIT_OK


def pareto(args) -> int:
    from ..jobs.pareto import pareto_case  # here: start-up time

    scales = values.parse_scales(args.scales, args.range)
    result, folder = pareto_case(args.case, args.out, scales, args.payload, args.tol_time,
                                 args.workers, args.scheduler, args.keep_failed, Printed(),
                                 timing=args.timing, long=args.long)
    print(f"{result.summary()}\n-> {folder}")
    return EXIT_OK


def size(args) -> int:
    from ..jobs.size import size_case  # here: start-up time
    from ..model.motors import ENVELOPE_FIELDS

    record, folder = size_case(args.case, args.out, args.payload,
                               values.parse_joints(args.joints), args.force, Printed())
    if args.json:
        _print_json(record)
        return EXIT_OK
    b = record["binding"]
    where = f" on {b['joint']}" if b["joint"] else ""
    print(f"torque limits x {record['scale']:.4f} of {', '.join(record['joints'])} carry "
          f"{args.payload} kg ({record['simulations']} simulations; aimed at x "
          f"{record['aim']['guess']:.4f}, binding at the target: "
          f"{', '.join(record['aim']['binding'])}) -> {folder}")
    print(f"  at that size: bound by {b['constraint']}{where} at t = {b['time']:.3f} s, margin "
          f"{b['margin']:.3g}" + ("" if record["feasible"] else " (the whole run fails: the "
                                  "factor is within the bisection's tolerance of the limit)"))
    print(f"  weights: {record['weights']}")
    for name, spec in record["motors"].items():
        keys = (*ENVELOPE_FIELDS[spec["envelope"]], "rated_torque")
        fields = ", ".join(f"{k} {spec[k]:.4g}" for k in keys if spec.get(k) is not None)
        print(f"  {name:<24} {spec['envelope']}: {fields}" + ("" if name in record["joints"]
                                                            else " (not scaled)"))
    return EXIT_OK


def optimize(args) -> int:
    from ..jobs.optimize import optimize_case  # here: start-up time

    result, folder = optimize_case(args.case, args.out, args.force, args.intervals, args.samples,
                                   args.tol, args.max_iter, args.duration, args.reserve,
                                   Printed(), args.figures)
    if args.json:
        _print_json(result.as_dict())
    else:
        print(f"{result.summary()}\n-> {folder}")
    return EXIT_OK


def compare(args) -> int:
    from ..analyses.compare import KINDS  # here: start-up time
    from ..jobs.compare import compare_case

    kinds = values.parse_kinds(args.controllers, KINDS)
    overrides = {"controller": {"feedforward": args.feedforward}} if args.feedforward else {}
    if args.tol is not None:
        overrides["search"] = {"tol": args.tol}
    comparison, folder = compare_case(args.case, args.out, kinds, args.force, args.tune,
                                      overrides, Printed())
    if args.json:
        _print_json(comparison.as_dict())
    else:
        print(f"{comparison.table()}\n-> {folder}")
    return EXIT_OK


def robust(args) -> int:
    values.percentages(args)
    from ..analyses.robust import Uncertainty  # here: start-up time
    from ..jobs.robust import robust_case

    box = Uncertainty(args.payload / 100, args.links / 100, args.friction / 100, args.samples,
                      args.seed)
    outcome, folder = robust_case(args.case, args.out, box, args.force, args.workers,
                                  args.scheduler, args.tol)
    if args.json:
        _print_json(outcome.as_dict())
    else:
        print(f"{outcome.summary()}\n-> {folder}")
    return EXIT_OK


def rating(args) -> int:
    from ..jobs.rating import rate_source  # here: start-up time

    rated, maker, folder = rate_source(args.robot, args.out, args.basis, frame=args.frame,
                                       samples=args.samples, force=args.force,
                                       progress=Printed())
    if args.json:
        _print_json({**rated.as_dict(), "maker": maker})
    else:
        print(f"{rated.summary(maker)}\n-> {folder}")
    return EXIT_OK


def robots(args) -> int:
    import example_robot_data as erd  # here: start-up time

    from ..model.urdf import aliased

    for name in sorted(erd.ROBOTS):
        loader = erd.ROBOTS[name]
        kind = "URDF" if str(getattr(loader, "urdf_filename", "")).endswith(".urdf") else "other"
        flyer = " (free flyer in example-robot-data; loaded here with a fixed base)" if getattr(
            loader, "free_flyer", False) else ""
        alias = aliased(name)
        same = f" (loads {loader.urdf_filename}, the same robot as '{alias}')" if alias else ""
        print(f"{name:<28} {kind}{flyer}{same}")
    return EXIT_OK


def plot(args) -> int:
    from ..jobs.saved import replot  # here: start-up time

    print(f"figures in {replot(args.result, args.figures)}")
    return EXIT_OK


def report(args) -> int:
    from ..jobs.saved import report  # here: start-up time

    print(f"wrote {report(args.result, not args.no_playback, args.fps)} (open it in a browser)")
    return EXIT_OK


def play(args) -> int:
    from ..jobs.saved import replay  # here: start-up time

    print(f"wrote {replay(args.result, args.fps, args.live)} (open it in a browser)")
    return EXIT_OK


def init(args) -> int:
    from ..files.scaffold import scaffold, write  # here: start-up time

    move = values.parse_move(args.move)
    plan = scaffold(args.robot, frame=args.frame, move=move, duration=args.duration,
                    orientation=args.orientation, xacro_args=values.xacro_args(args.xacro_args),
                    datasheet=args.datasheet)
    path = write(plan, args.out,
                 "dlcc init " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["init"] else
                 f"dlcc init {args.robot}", args.force)
    for line in plan.said():
        print(line)
    if plan.fill_in:
        print(f"wrote {path} for {plan.robot.name}, a case to fill in: "
              f"{'; '.join(plan.fill_in)}")
        print(f"  fill it in (the NOTEs on top of {path}), then: dlcc run {path}")
        return EXIT_FILL_IN
    print(f"wrote {path} for {plan.robot.name}: {len(plan.robot.controlled)} controlled joints, "
          f"payload frame '{plan.robot.payload_frame}'"
          + (f", locked {', '.join(plan.locked)}" if plan.locked else "")
          + f"; a {plan.kind} task of {plan.duration:g} s ({plan.move_why})")
    print(f"  run it: dlcc run {path}")
    return EXIT_OK


def info(args) -> int:
    from ..files import case_build, case_read  # here: start-up time
    from ..model.survey import describe

    q = values.parse_q(args.q)
    source, options, frame, label = args.robot, {}, args.frame, "--q"
    given = values.xacro_args(args.xacro_args)
    path = Path(args.robot)
    if path.suffix == ".toml":
        data = case_read.load_toml(path)
        options = dict(data["robot"])
        urdf = options.pop("urdf")
        found = case_build.urdf_file(urdf, path.parent)
        source = str(found) if found is not None else urdf
        if "package_dirs" in options:
            options["package_dirs"] = [path.parent / d for d in options["package_dirs"]]
        frame = frame or options.pop("payload_frame", None)
        options.pop("payload_frame", None)
        seed = data.get("task", {}).get("seed")
        if q is None and seed is not None:
            q, label = seed, "task.seed"
    if given:
        options["xacro_args"] = {**options.get("xacro_args", {}), **given}
    try:
        print(describe(source, payload_frame=frame, q=q, q_label=label,
                       datasheet=args.datasheet, **options))
    except TaskError as exc:  # the values do not fit the robot's joints
        if q is None:
            raise
        raise TaskError(f"{label} {q}: {exc}") from None
    return EXIT_OK
