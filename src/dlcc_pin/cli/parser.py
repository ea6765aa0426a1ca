"""The ``dlcc`` command's parser: every subcommand's flags, the option groups several share
(argparse parents, each declared once), and each subcommand's parameter -> flag table
(``flags``: what a job's error names `parameter` the user gave as which flag)."""

from __future__ import annotations

import argparse
import math
import re
import sys
from pathlib import Path

from . import commands
from .commands import EXIT_INPUT

FIGURES_HELP = ("basic: report.html, its figures drawn in the page from the run's data (`dlcc "
                "plot` writes them as PNG); all: also every figure as PNG in figures/, the arm at "
                "eight instants among them; none: no report (fastest; `dlcc plot` / `dlcc report` "
                "make them later) (default basic)")
SAVED_HELP = "a folder written by `dlcc run` or `dlcc paper`"
RENAMED = {"chart": {"ranges": "range"}, "pareto": {"scale_range": "range"}}
"""A job's parameter given by a flag of another name: {command: {parameter: destination}}."""


class _Parser(argparse.ArgumentParser):
    """argparse with its errors as the one line every other failure gets (exit 2), and a value
    that starts with a minus and a digit (``--range -0.1:0.1``, ``--q -1.57,0``) read as a value,
    not an option, as Python 3.13's argparse does."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"-\.?\d")

    def error(self, message):
        where = self.prog.removeprefix("dlcc").strip()
        print(f"dlcc: {where + ': ' if where else ''}{message} (see {self.prog} --help)",
              file=sys.stderr)
        raise SystemExit(EXIT_INPUT)


# ====================================================================== the values' types


def _whole_number(minimum: int):
    """An argparse type: a whole number >= ``minimum``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a whole number >= {minimum}, got "
                                             f"{text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value
    return parse


_positive_int, _seed = _whole_number(1), _whole_number(0)


def _positive(text: str) -> float:
    """An argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def _share(text: str) -> float:
    """An argparse type: a number in [0, 1)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number in [0, 1), got {text!r}") from None
    if not 0 <= value < 1:
        raise argparse.ArgumentTypeError(f"must be a number in [0, 1), got {text}")
    return value


def _folder(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("must name a folder, got an empty string")
    return Path(text)


def _text(text: str) -> str:
    if not text.strip():
        raise argparse.ArgumentTypeError("must not be empty")
    return text


# =================================================== option groups several commands share


def _group() -> argparse.ArgumentParser:
    return argparse.ArgumentParser(add_help=False)


def _case(text: str = "a TOML case file") -> argparse.ArgumentParser:
    group = _group()
    group.add_argument("case", type=Path, help=text)
    return group


def _out(text: str = "output folder (default out)") -> argparse.ArgumentParser:
    group = _group()
    group.add_argument("--out", type=_folder, default=Path("out"), help=text)
    return group


def _force() -> argparse.ArgumentParser:
    group = _group()
    group.add_argument("--force", action="store_true",
                       help="replace an existing result folder (only one this tool wrote)")
    return group


def _output() -> argparse.ArgumentParser:
    """--out, --force, --json, --figures: a command that writes one result folder."""
    group = _group()
    group.add_argument("--out", type=_folder, default=Path("out"),
                       help="output folder (default out)")
    group.add_argument("--force", action="store_true",
                       help="replace an existing result folder (only one this tool wrote)")
    group.add_argument("--json", action="store_true", help="print the result as JSON")
    group.add_argument("--figures", choices=["none", "basic", "all"], default="basic",
                       help=FIGURES_HELP)
    return group


def _workers(default: str = "all cores") -> argparse.ArgumentParser:
    group = _group()
    group.add_argument("--workers", type=_positive_int,
                       help=f"local processes (default: {default}; 1: serial)")
    return group


def _scheduler(example: bool = False) -> argparse.ArgumentParser:
    group = _group()
    group.add_argument("--scheduler", type=_text, help="a Dask scheduler address" + (
        ", e.g. tcp://host:8786" if example else ""))
    return group


def _pool(what: str = "points", example: bool = False) -> argparse.ArgumentParser:
    """--workers, --scheduler, --keep-failed, --long: a command that runs a study (``what``: its
    points)."""
    group = argparse.ArgumentParser(add_help=False, parents=[_workers(), _scheduler(example)])
    group.add_argument("--keep-failed", action="store_true",
                       help=f"do not retry the {what} that failed before")
    group.add_argument("--long", action="store_true", help=f"run {what} past the study's work "
                       "budget (their steps x simulations; search.long = true in the case)")
    return group


def _tol(text: str = "search tolerance, kg (override)") -> argparse.ArgumentParser:
    group = _group()
    group.add_argument("--tol", type=_positive, help=text)
    return group


def _xacro_arg(text: str) -> tuple[str, str]:
    """An argparse type: ``name:=value`` (xacro's own spelling), as (name, value)."""
    name, sep, value = text.partition(":=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"give name:=value (xacro's spelling), got {text!r}")
    return name.strip(), value


def _xacro() -> argparse.ArgumentParser:
    """--xacro-arg (repeatable): a .xacro robot's arguments."""
    group = _group()
    group.add_argument("--xacro-arg", action="append", type=_xacro_arg, dest="xacro_args",
                       metavar="NAME:=VALUE", help="a value for the xacro's <xacro:arg> NAME "
                       "(repeatable; over the case file's robot.xacro_args)")
    return group


def _datasheet() -> argparse.ArgumentParser:
    group = _group()
    group.add_argument("--datasheet", metavar="KEY", help="the catalogued robot it is (see "
                       "src/dlcc_pin/model/datasheets.toml; default: recognized by its "
                       "example-robot-data name)")
    return group


def _saved() -> argparse.ArgumentParser:
    group = _group()
    group.add_argument("result", type=Path, help=SAVED_HELP)
    return group


# ============================================================================= the parser


def build() -> argparse.ArgumentParser:
    """The ``dlcc`` parser (docs/commands.md is generated from it)."""
    parser = _Parser(prog="dlcc", description="Dynamic load carrying capacity of manipulators "
                     "under closed-loop SDRE control.")
    parser.add_argument("--debug", action="store_true",
                        help="show tracebacks and the library's log")
    sub = parser.add_subparsers(required=True)
    for add in (_paper, _run, _study, _chart, _pareto, _size, _optimize, _compare, _robust,
                _rating, _robots, _plot, _report, _play, _init, _info):
        command = add(sub)
        renamed = RENAMED.get(command.prog.split()[-1], {})
        command.set_defaults(flags=flag_table(command, renamed))
    return parser


def flag_table(command: argparse.ArgumentParser, renamed: dict) -> dict:
    """{a job's parameter: the flag that gives it}: each option's destination, and the
    parameters ``renamed`` (parameter: destination) that a job calls otherwise."""
    table = {a.dest: a.option_strings[-1] for a in command._actions
             if a.option_strings and a.dest != "help"}
    return table | {parameter: table[dest] for parameter, dest in renamed.items()}


def _paper(sub):
    own = _group()
    own.add_argument("case", choices=["sixr", "mobile", "all"])
    own.add_argument("--controller", default="exact,series",
                     help="comma-separated: exact, series, lqr (default exact,series); the "
                     "first one fits the weight scale and runs the variants")
    own.add_argument("--no-variants", action="store_true",
                     help="skip the variants (feedforward, the mobile perimeter timing)")
    own.add_argument("--dt", type=_positive, default=1e-3, help="integration step and control "
                     "period, s (default 1e-3)")
    paper = sub.add_parser("paper", parents=[_output(), own, _tol("search tolerance, kg"),
                                             _workers("one per core, at most 2")],
                           help="reproduce the paper's cases as written (eq. 20 without "
                           "feedforward, the weight scale fitted to the paper's DLCC), its "
                           "predictions, figures and variants")
    paper.set_defaults(func=commands.paper)
    return paper


def _run(sub):
    controller = _group()
    controller.add_argument("--controller", help="override controller.kind: exact, series, lqr, "
                            "computed_torque, pd_gravity")
    controller.add_argument("--order", type=_seed, help="series order (override)")
    controller.add_argument("--expansion", choices=["trajectory", "split"], help="series: about "
                            "the desired trajectory, or the paper's split (override)")
    run = sub.add_parser("run", parents=[_case("a TOML case file (see examples/cases/)"),
                                         _output(), controller, _tol(), _xacro()],
                         help="DLCC of any robot and task described by a case file")
    run.add_argument("--payload-max", type=_positive, help="largest payload tried, kg (override)")
    run.add_argument("--long", action="store_true", help="run a search past the work budget "
                     "(steps x simulations; search.long = true)")
    run.add_argument("--sensitivities", action="store_true", help="also the sensitivities that "
                     "need closed-loop runs (search.sensitivities = \"full\": 4 more runs)")
    run.set_defaults(func=commands.run)
    return run


def _study(sub):
    study = sub.add_parser("study", parents=[_out(), _pool("points", example=True)],
                           help="many DLCCs over a grid of case variations (resumable)")
    study.add_argument("study", type=Path, help="a TOML study file (see examples/studies/)")
    study.set_defaults(func=commands.study)
    return study


def _chart(sub):
    own = _group()
    own.add_argument("--axes", default="axial,radial", help="two payload-frame axes, the first "
                     "drawn up: axial (z), radial (x), x, y, z (default axial,radial)")
    own.add_argument("--grid", type=_positive_int, help="points per axis (default 11)")
    own.add_argument("--range", help="offsets in m, lo:hi for both axes or lo:hi,lo:hi (up, "
                     "across); default from the robot's reach")
    chart = sub.add_parser("chart", parents=[_case(), _out(), own, _pool("points")],
                           help="load chart: the DLCC over a grid of the payload's "
                           "centre-of-mass offsets (resumable)")
    chart.set_defaults(func=commands.chart)
    return chart


def _pareto(sub):
    own = _group()
    own.add_argument("--scales", help="factors on the case's duration, e.g. 0.5,0.75,1,1.5 "
                     "(default: from the closed-form bound up to 2)")
    own.add_argument("--range", help="lo:hi:n factors instead of --scales")
    own.add_argument("--payload", type=_positive, help="also find the shortest duration for "
                     "this payload, kg")
    own.add_argument("--tol-time", type=_positive,
                     help="duration tolerance of that search, s (default 0.01; with --timing "
                     "optimal 1 %% of the open-loop optimum)")
    own.add_argument("--timing", choices=("uniform", "optimal"), default="uniform",
                     help="uniform: scale the case's own timing law; optimal: also the "
                     "time-optimal law along the path for --payload, verified in closed "
                     "loop (writes shortest.toml)")
    pareto = sub.add_parser("pareto", parents=[_case(), _out(), own, _pool("durations")],
                            help="payload against duration along the same path, and the "
                            "shortest duration for a payload")
    pareto.set_defaults(func=commands.pareto)
    return pareto


def _size(sub):
    own = _group()
    own.add_argument("--payload", type=_positive, required=True, help="target payload, kg")
    own.add_argument("--joints", help="comma-separated joints to scale (default: all), or "
                     "'binding': those that bind at the target payload")
    size = sub.add_parser("size", parents=[_case(), own, _out(
        "output folder (default out): writes out/<case name>_size/size.json"), _force()],
                          help="smallest stall-torque scale that carries a payload")
    size.add_argument("--json", action="store_true", help="print the record as JSON")
    size.set_defaults(func=commands.size)
    return size


def _optimize(sub):
    own = _group()
    own.add_argument("--intervals", type=_positive_int, default=8,
                     help="spline intervals of the motion (default 8: 7 coefficients a joint)")
    own.add_argument("--samples", type=_positive_int,
                     help="collocation samples to begin with (default 16 per interval + 1)")
    own.add_argument("--duration", type=_positive, help="time of the motion, s (override)")
    own.add_argument("--max-iter", type=_positive_int, default=300,
                     help="SLSQP iterations per solve (default 300)")
    own.add_argument("--reserve", type=_share, default=0.05,
                     help="share of every torque, speed and position limit an optimized "
                     "motion leaves for the feedback (default 0.05; 0: the whole envelope)")
    optimize = sub.add_parser("optimize", parents=[
        _case("a TOML case file (fixed base, no contacts)"), _output(), own,
        _tol("closed-loop search tolerance, kg (override)")],
                              help="the motion between a case's end points that carries the "
                              "most, and its closed-loop DLCC against the case's own")
    optimize.set_defaults(func=commands.optimize)
    return optimize


def _compare(sub):
    own = _group()
    own.add_argument("--controllers", help="comma-separated kinds (default: exact, series, "
                     "lqr, computed_torque, pd_gravity, exact_discrete: the exact SDRE with the "
                     "discrete-time design)")
    own.add_argument("--tune", action="store_true", help="first set each controller's R "
                     "scale for its largest DLCC (about 11 searches each)")
    own.add_argument("--feedforward", choices=["gravity", "inverse_dynamics", "none"],
                     help="the SDRE and LQR kinds' feedforward (override; the classical laws "
                     "carry their own)")
    compare = sub.add_parser("compare", parents=[_case(), _output(), own, _tol()],
                             help="DLCC of one case under each controller (SDREs, frozen LQR, "
                             "computed torque, PD + gravity), same limits")
    compare.set_defaults(func=commands.compare)
    return compare


def _robust(sub):
    own = _group()
    own.add_argument("--payload", type=float, default=20.0, help="+- %% error of the payload "
                     "mass the controller believes (default 20)")
    own.add_argument("--links", type=float, default=10.0, help="+- %% on every link's mass "
                     "and inertia in the robot as built (default 10)")
    own.add_argument("--friction", type=float, default=30.0, help="+- %% on every joint's "
                     "friction in the robot as built (default 30)")
    own.add_argument("--samples", type=_seed, default=8, help="random points inside the box "
                     "besides its corners (default 8)")
    own.add_argument("--seed", type=_seed, default=0, help="of the samples (default 0)")
    robust = sub.add_parser("robust", parents=[_case(), _output(), own, _workers(),
                                               _scheduler(), _tol()],
                            help="worst-case DLCC over a box of model errors, with the nominal one")
    robust.set_defaults(func=commands.robust)
    return robust


def _rating(sub):
    rating = sub.add_parser("rating", parents=[_out(), _force()],
                            help="the maker-style rated payload over the workspace: static worst "
                            "case, a test cycle at the worst poses, the load diagram")
    rating.add_argument("robot", help="a URDF path, a models/urdf name, an example-robot-data "
                        "name (set up as `dlcc init` does) or a case file (its robot, motors, "
                        "payload frame and payload)")
    rating.add_argument("--basis", choices=["peak", "continuous"], default="peak",
                        help="the torques held: peak (URDF effort, default) or continuous "
                        "(the motors' rated_torque)")
    rating.add_argument("--frame", help="payload frame (default: the case's, else picked as "
                        "`dlcc info` picks it)")
    rating.add_argument("--samples", type=_positive_int, default=4000,
                        help="poses sampled within the joint limits (default 4000)")
    rating.add_argument("--json", action="store_true", help="print the record as JSON")
    rating.set_defaults(func=commands.rating)
    return rating


def _robots(sub):
    robots = sub.add_parser("robots", help="list the example-robot-data robots usable by name")
    robots.set_defaults(func=commands.robots)
    return robots


def _plot(sub):
    plot = sub.add_parser("plot", parents=[_saved()],
                          help="redraw the figures of a saved result folder")
    plot.add_argument("--figures", choices=["basic", "all"], default="basic",
                      help="basic: the core set; all: also the margins along the run, joint "
                      "errors, the search, the arm at eight instants (default basic)")
    plot.set_defaults(func=commands.plot)
    return plot


def _report(sub):
    report = sub.add_parser("report", parents=[_saved()], help="write report.html of a saved "
                            "result folder (a collection: each member's and an index page)")
    report.add_argument("--no-playback", action="store_true",
                        help="leave the meshcat playback out (a smaller page)")
    report.add_argument("--fps", type=_positive_int, default=25,
                        help="playback frames per second (default 25)")
    report.set_defaults(func=commands.report)
    return report


def _play(sub):
    play = sub.add_parser("play", parents=[_saved()],
                          help="write a self-contained HTML playback of a saved result")
    play.add_argument("--fps", type=_positive_int, default=25, help="frames per second (default 25)")
    play.add_argument("--live", action="store_true",
                      help="also serve it on a live meshcat server until Ctrl-C")
    play.set_defaults(func=commands.play)
    return play


def _init(sub):
    init = sub.add_parser("init", parents=[_xacro(), _datasheet()],
                          help="write a ready, commented case file for a robot: payload frame, "
                          "locked joints, a seed pose far from singularities, a move in reach "
                          "(then `dlcc run` it); exit 4: a case to fill in (the robot file lacks "
                          "motor or inertia data)")
    init.add_argument("robot", help="a URDF or xacro path, a models/urdf name or an "
                      "example-robot-data name (see `dlcc robots`)")
    init.add_argument("--out", type=_text, help="the case file to write, or a folder (an existing "
                      "one, or ending in '/') for <robot name>.toml (default: this folder)")
    init.add_argument("--frame", help="payload frame (default: picked as `dlcc info` picks it)")
    init.add_argument("--move", help="the payload frame's move, dx,dy,dz in m (default: a fifth "
                      "of the reach along the best-conditioned axis)")
    init.add_argument("--duration", type=_positive, help="time of the move, s (default 1.5, "
                      "longer when the joints' speed limits need it)")
    init.add_argument("--orientation", choices=["hold", "free"], help="hold the tool's "
                      "orientation (default with 6 or more joints) or leave it free")
    init.add_argument("--force", action="store_true", help="replace an existing case file")
    init.set_defaults(func=commands.init)
    return init


def _info(sub):
    info = sub.add_parser("info", parents=[_xacro(), _datasheet()],
                          help="describe a robot: joints, limits, motors, frames, mass, the "
                          "payload frame's pose and the reach")
    info.add_argument("robot", help="a URDF path, a models/urdf name (sixr, mobile_2link), an "
                      "example-robot-data name (see `dlcc robots`) or a case file (its robot)")
    info.add_argument("--frame", help="payload frame (default: the case's, else tool0, ee, or the "
                      "last frame of the last moving link)")
    info.add_argument("--q", help="comma-separated controlled-joint values (rad or m): also print "
                      "the payload frame's pose there (a case file: default its task.seed)")
    info.set_defaults(func=commands.info)
    return info
