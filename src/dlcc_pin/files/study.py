"""Studies: many DLCCs over a grid of case variations, resumable, on any Executor.

A study is a base case file plus axes. Each grid point is an ordinary case (the base with the
point's values written in), keyed by a hash of its data and its URDF's bytes. Its row is written
whole as soon as it finishes: one JSON line, flushed and fsync'd, in ``rows.jsonl``; a line torn by
a kill is discarded on resume. ``results.csv`` (the current grid, in grid order) is rewritten
atomically from those rows after each one. A rerun computes only what is missing: rows that
failed are retried unless ``keep_failed``; a rerun with other axes is refused (the columns would
not match); a changed base case changes the keys, so its points are recomputed.

JSON lines rather than SQLite: only the coordinating process writes, so no locking is needed; an
append of one line is the whole transaction, and the table stays readable with any text tool.

Axes are dotted case-file keys (``controller.r_scale``, ``constraints.delta``,
``controller.kind``, ...) or one of:

* ``task.offset_x`` / ``task.offset_y`` / ``task.offset_z``: move every Cartesian task point (m),
  the axes of a DLCC map of the workspace;
* ``motors.scale``: multiply every torque limit (stall, effort, peak, rated) of every motor.

Execution goes through a :class:`Pool`: in-process (``workers=1``), local processes (default, all
cores; they exit if this process dies), or a Dask cluster (``scheduler="tcp://..."``; needs the
``distributed`` extra). Paths sent to workers are absolute.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import io
import itertools
import json
import math
import os
import threading
import time
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import CaseFileError, DlccError, ResultExists, StudyError
from ..provenance import finite
from . import config
from .results import check_name, write_text

SPECIAL_AXES = ("task.offset_x", "task.offset_y", "task.offset_z", "motors.scale")
OUTPUTS = ("dlcc_kg", "binding", "joint", "time_s", "open_loop_kg", "static_kg", "simulations",
           "wall_s", "status")
TABLE_FORMAT, TABLE_VERSION = "dlcc_pin study rows", 1
SCHEDULER_TIMEOUT = 10.0  # s
MAX_POINTS = 100_000  # grid points in one study


SIDE_EFFECTS = {  # axes that change more than their own key, unless the study holds the weights
    "constraints.delta": "also scales Bryson's Q",
    "motors.scale": "also scales Bryson's R",
}


@dataclass(frozen=True)
class Study:
    """A base case (raw case-file data and its absolute folder) and the axes to vary.

    ``hold_weights``: every point uses the base case's Q and R (Bryson's rule scales Q with delta
    and R with the motors, so without it a ``constraints.delta`` or ``motors.scale`` axis changes
    the controller too).
    """

    base: dict
    folder: Path
    axes: dict
    name: str = "study"
    hold_weights: bool = False

    def label(self, axis: str) -> str:
        """The table's column header of ``axis``: says when it changes more than its key."""
        note = None if self.hold_weights else SIDE_EFFECTS.get(axis)
        return f"{axis} ({note})" if note else axis

    def weights(self) -> tuple[list, list] | None:
        """The base case's Q and R when the study holds them, else None."""
        if not self.hold_weights:
            return None
        case = config.build(self.base, self.folder).case
        Q, R = case.weights()
        return Q.tolist(), R.tolist()

    def points(self) -> list[dict]:
        """Every grid point: {axis: value}."""
        names = list(self.axes)
        return [dict(zip(names, values)) for values in itertools.product(*self.axes.values())]

    def case_data(self, point: dict) -> dict:
        """The case-file data of one grid point (checked: a bad value is a CaseFileError)."""
        data = copy.deepcopy(self.base)
        for axis, value in point.items():
            _apply(data, axis, value, self.folder)
        return config.checked(data, f"study point {point}")


def read_study(path: str | Path) -> Study:
    """A study file: ``base = "case.toml"`` (relative to the study file), ``name``, ``[axes]``."""
    path = Path(path)
    data = config.read_toml(path, "study file")
    unknown = set(data) - {"base", "name", "axes", "hold_weights"}
    if unknown:
        raise CaseFileError(f"{path}: unknown key '{sorted(unknown)[0]}'; valid keys: base, name, "
                            "axes, hold_weights")
    if not isinstance(data.get("hold_weights", False), bool):
        raise CaseFileError(f"{path}: hold_weights must be true or false")
    if not isinstance(data.get("base"), str) or not isinstance(data.get("axes"), dict) or not (
            data["axes"]):
        raise CaseFileError(f"{path} needs base = \"case.toml\" (a string) and an [axes] table")
    name = check_name(data.get("name", path.stem), f"{path}: name")
    base_path = (path.parent / data["base"]).resolve()
    base = config.load_toml(base_path)
    count = 1
    for axis, values in data["axes"].items():
        if not isinstance(values, list) or not values:
            raise CaseFileError(f"{path}: axis '{axis}' needs a non-empty list of values")
        cells = [json.dumps(v, sort_keys=True) for v in values]
        if len(set(cells)) != len(cells):
            twice = next(c for c in cells if cells.count(c) > 1)
            raise CaseFileError(f"{path}: axis '{axis}' lists the value {twice} twice; give each "
                                "value once")
        _apply(copy.deepcopy(base), axis, values[0], base_path.parent)  # checks the axis name
        count *= len(values)
    if count > MAX_POINTS:
        raise CaseFileError(f"{path}: the axes make {count} grid points, more than "
                            f"{MAX_POINTS}; split the study or use fewer values")
    return Study(base, base_path.parent, data["axes"], name, data.get("hold_weights", False))


def _apply(data: dict, axis: str, value, folder: Path) -> None:
    if axis.startswith("task.offset_") and axis[-1] in "xyz":
        _number(axis, value)
        i = "xyz".index(axis[-1])
        task = data["task"]
        key = "upper_left" if task.get("kind") == "square" else "points"
        if task.get("kind") == "joint" or key not in task:
            raise CaseFileError(f"axis '{axis}' needs a Cartesian task with points")
        pts = task[key] if key == "points" else [task[key]]
        for p in pts:
            if i >= len(p):
                raise CaseFileError(f"axis '{axis}': the task's points have {len(p)} coordinates")
        task[key] = [[c + value if n == i else c for n, c in enumerate(p)] for p in pts]
        if key == "upper_left":
            task[key] = task[key][0]
        return
    if axis == "motors.scale":
        _number(axis, value)
        motors = config.robot_from(data, folder).motors
        data["robot"]["motors"] = {name: spec.scaled(value).as_dict()
                                   for name, spec in zip(motors.names, motors.specs)}
        return
    section, _, key = axis.partition(".")
    if section not in config.SECTIONS or key not in config.keys_of(section):
        raise CaseFileError(f"unknown axis '{axis}'; use a case-file key such as "
                            f"controller.r_scale, or one of {', '.join(SPECIAL_AXES)}")
    data.setdefault(section, {})[key] = value


def _number(axis: str, value) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise CaseFileError(f"axis '{axis}': value {value!r} must be a finite number")


def case_key(data: dict, folder: Path) -> str:
    """A hash of the case: its data, and the bytes of the URDF file it names (so editing the
    robot file recomputes the point)."""
    digest = hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode())
    urdf = config.urdf_file(str(data.get("robot", {}).get("urdf", "")), Path(folder))
    if urdf is not None:
        digest.update(urdf.read_bytes())
    return digest.hexdigest()[:16]


def run_point(data: dict, folder: str, start: float | None = None, weights=None) -> dict:
    """DLCC of one case; never raises (the row's status says what went wrong).

    ``start``: a neighbour's DLCC to try first (kg); ``weights``: (Q, R) to use instead of
    Bryson's rule for this point.
    """
    from dataclasses import replace

    from ..capacity.dlcc import search

    began = time.perf_counter()
    try:
        cf = config.build(data, Path(folder))
        case = cf.case
        if weights is not None:
            Q, R = (np.asarray(w, float) for w in weights)
            case = replace(case, controller=replace(case.controller, Q=Q, R=R))
        result = search(case, cf.tol, cf.max_mass, cf.search.max_simulations, start=start)
        row = result.row() | {"status": "ok"}
    except DlccError as exc:
        row = error_row(f"error: {exc}")
    except Exception as exc:  # a bug must not end a study: the row names it
        row = error_row(f"error: internal {type(exc).__name__}: {exc}")
    row["wall_s"] = time.perf_counter() - began
    return row


def error_row(status: str) -> dict:
    return {k: "" for k in OUTPUTS} | {"status": status.replace("\n", " ")}


# ======================================================================================= pools


class SerialExecutor(Executor):
    """Runs each task in this process when it is submitted."""

    def submit(self, fn, /, *args, **kwargs):
        future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # handed to the caller through the future
            future.set_exception(exc)
        return future


@dataclass
class Pool:
    """An Executor with the number of tasks worth keeping in flight and a way to close it."""

    executor: Executor
    width: int
    client: object = None

    def submit(self, fn, *args) -> Future:
        return self.executor.submit(fn, *args)

    def close(self) -> None:
        self.executor.shutdown()
        if self.client is not None:
            self.client.close()

    def __enter__(self) -> Pool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def executor(workers: int | None = None, scheduler: str | None = None) -> Pool:
    """In-process for 1 worker, a Dask cluster for a scheduler address, else local processes."""
    if scheduler:
        return _dask(scheduler)
    if workers is not None and workers < 1:
        raise DlccError(f"--workers must be >= 1, got {workers}")
    if workers == 1:
        return Pool(SerialExecutor(), 1)
    count = workers or os.cpu_count() or 1
    return Pool(ProcessPoolExecutor(max_workers=count, initializer=_watch_parent,
                                    initargs=(os.getpid(),)), 2 * count)


def _dask(scheduler: str) -> Pool:
    try:
        from distributed import Client
    except ImportError:
        raise DlccError("a Dask scheduler needs the 'distributed' package: "
                        "pip install 'dlcc_pin[dask]'") from None
    try:
        client = Client(scheduler, timeout=SCHEDULER_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as exc:
        raise DlccError(f"no Dask scheduler answers at {scheduler} within "
                        f"{SCHEDULER_TIMEOUT:g} s ({type(exc).__name__}); start one or check "
                        "--scheduler") from None
    width = 2 * max(1, sum(client.nthreads().values()))
    return Pool(client.get_executor(), width, client)


def _watch_parent(parent: int) -> None:
    """In a worker process: exit as soon as the process that started it is gone."""
    try:  # Linux: the kernel sends SIGTERM when the parent dies
        import ctypes
        import signal

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass

    def watch():
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


# ======================================================================================= tables


class Table:
    """The rows of a study: ``rows.jsonl`` (whole rows, append-only) and ``results.csv``."""

    def __init__(self, folder: str | Path, axes: list[str]):
        self.folder, self.axes = Path(folder), list(axes)
        self.path, self.csv = self.folder / "rows.jsonl", self.folder / "results.csv"
        self.rows: dict[str, dict] = {}
        self.discarded = 0
        if self.folder.is_symlink():
            raise ResultExists(f"{self.folder} is a link; a study table is written only in a "
                               "folder of its own: move the link or choose another name or --out")
        if self.folder.exists() and not self.path.exists() and (
                not self.folder.is_dir() or any(self.folder.iterdir())):
            raise ResultExists(f"{self.folder} exists and is not a study table of this tool (no "
                               "rows.jsonl); move it or choose another study name or --out")
        if self.path.exists() and self.path.read_bytes().split(b"\n", 1)[0].strip():
            self._read()
        else:  # new, or killed before its header was whole
            self.folder.mkdir(parents=True, exist_ok=True)
            self.path.write_text("")
            self._append({"format": TABLE_FORMAT, "version": TABLE_VERSION, "axes": self.axes})

    def _read(self) -> None:
        raw = self.path.read_bytes()
        lines = raw.split(b"\n")
        for n, line in enumerate(lines):
            if not line:
                continue
            try:
                record = json.loads(line)
            except ValueError:
                if n == 0 and len(lines) <= 2:  # a header torn by a kill: start the table again
                    self.path.write_text("")
                    self._append({"format": TABLE_FORMAT, "version": TABLE_VERSION,
                                  "axes": self.axes})
                    return
                if n < len(lines) - 1:
                    raise StudyError(f"{self.path} line {n + 1} is not a row; the table is "
                                     "damaged: move it away to start afresh") from None
                self.discarded = 1  # a row torn by a kill: dropped, recomputed
                break
            if n == 0:
                self._check_header(record)
            elif not (isinstance(record, dict) and isinstance(record.get("key"), str)
                      and isinstance(record.get("point"), dict)
                      and isinstance(record.get("row"), dict) and "status" in record["row"]):
                raise StudyError(f"{self.path} line {n + 1} is not a row of this table; move the "
                                 "table away to start afresh")
            else:
                self.rows[record["key"]] = record
        if self.discarded:
            with self.path.open("r+b") as f:
                f.truncate(sum(len(line) + 1 for line in lines[:n]))

    def _check_header(self, header) -> None:
        if not isinstance(header, dict) or header.get("format") != TABLE_FORMAT:
            raise StudyError(f"{self.path} is not a study table of this tool")
        if header.get("version") != TABLE_VERSION:
            raise StudyError(f"{self.path} is a study table of format {header.get('version')}; "
                             f"this dlcc_pin writes format {TABLE_VERSION}: start it afresh")
        if header.get("axes") != self.axes:
            raise StudyError(f"{self.folder} holds a study over the axes {header.get('axes')}, "
                             f"not {self.axes}: its columns would not match; give the study "
                             "another name or --out")

    def _append(self, record: dict) -> None:
        with self.path.open("a") as f:
            f.write(json.dumps(finite(record), default=str) + "\n")
            f.flush()
            os.fsync(f.fileno())

    def add(self, key: str, point: dict, row: dict) -> None:
        record = {"key": key, "point": point, "row": row}
        self._append(record)
        self.rows[key] = record

    def done(self, key: str, keep_failed: bool) -> bool:
        record = self.rows.get(key)
        return record is not None and (keep_failed or record["row"]["status"] == "ok")

    def flat(self, key: str) -> dict:
        record = self.rows[key]
        return {"key": key, **{a: _cell(record["point"][a]) for a in self.axes}, **record["row"]}

    def write_csv(self, keys: list[str], labels: dict | None = None) -> None:
        """results.csv: the rows of ``keys`` (those computed), in that order, replaced whole;
        ``labels``: column headers for the axes (default: their names)."""
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=["key", *self.axes, *OUTPUTS],
                                extrasaction="ignore")
        writer.writerow({"key": "key", **{a: (labels or {}).get(a, a) for a in self.axes},
                         **{o: o for o in OUTPUTS}})
        for key in keys:
            if key in self.rows:
                writer.writerow(self.flat(key))
        write_text(self.csv, buffer.getvalue())


def run_study(study: Study, folder: str | Path, pool: Pool | None = None,
              keep_failed: bool = False, progress: bool = False, reuse: bool = True) -> list[dict]:
    """Compute every grid point missing from the table in ``folder``, writing rows as they
    finish. Returns the rows of the grid, in grid order (flat, as in results.csv).

    With ``reuse`` each point's search starts from the DLCC of its nearest finished neighbour
    on the grid (and a worker keeps the motions and open-loop terms its points share).
    """
    from tqdm import tqdm

    table = Table(folder, list(study.axes))
    labels = {a: study.label(a) for a in study.axes}
    weights = study.weights()
    points = study.points()
    prepared = []
    for point in points:
        try:
            data = study.case_data(point)
        except DlccError as exc:  # a bad value: an error row, the rest goes on
            data, failure = copy.deepcopy(study.base), f"error: {exc}"
        else:
            failure = None
        key = case_key(data, study.folder)
        prepared.append((key, point, data, failure))
    keys = [p[0] for p in prepared]
    todo = [p for p in prepared if not table.done(p[0], keep_failed)]
    own = pool is None
    pool = pool or executor()
    # Two waves on a checkerboard of the grid: the second starts from its first-wave neighbours'
    # DLCCs, which are all known by then, so the hints (and the rows) do not depend on the order
    # the executor finishes points in.
    waves = [todo] if not reuse else [[p for p in todo if _parity(p[1], study.axes) == w]
                                      for w in (0, 1)]
    try:
        with tqdm(total=len(points), initial=len(points) - len(todo), desc=study.name,
                  unit="case", disable=not progress) as bar:
            for wave in waves:
                hints = {p[0]: _neighbour(p[1], study.axes, table, prepared) if reuse else None
                         for p in wave}
                _run_wave(wave, hints, weights, study, table, pool, bar, keys, labels)
    finally:
        if own:
            pool.close()
    table.write_csv(keys, labels)
    return [table.flat(k) for k in keys]


def _run_wave(wave, hints, weights, study, table, pool, bar, keys, labels) -> None:
    """Run the points of ``wave`` on ``pool``, a bounded window at a time, rows landing as they
    finish."""
    pending: dict[Future, tuple] = {}
    queue = iter(wave)
    while True:
        while len(pending) < pool.width:  # rows land while others still run
            item = next(queue, None)
            if item is None:
                break
            key, point, data, failure = item
            if failure is not None:
                table.add(key, point, error_row(failure) | {"wall_s": 0.0})
                bar.update()
                continue
            pending[pool.submit(run_point, data, str(study.folder), hints[key],
                                weights)] = (key, point)
        if not pending:
            return
        finished, _ = wait(pending, return_when=FIRST_COMPLETED)
        for future in finished:
            key, point = pending.pop(future)
            table.add(key, point, future.result())
            table.write_csv(keys, labels)
            bar.update()


def _parity(point: dict, axes: dict) -> int:
    return sum(axes[a].index(point[a]) for a in axes) % 2


def _neighbour(point: dict, axes: dict, table: Table, prepared: list) -> float | None:
    """The DLCC of the finished point nearest to ``point`` on the grid (in axis steps; the first
    in grid order among equals), if any."""
    def steps(other: dict) -> int:
        return sum(abs(axes[a].index(point[a]) - axes[a].index(other[a])) for a in axes)

    best = None
    for key, other, _, _ in prepared:
        row = table.rows.get(key, {}).get("row")
        finished = row and row.get("status") == "ok" and isinstance(row.get("dlcc_kg"), float)
        if finished and (best is None or steps(other) < best[0]):
            best = (steps(other), row["dlcc_kg"])
    return None if best is None else best[1]


def _cell(value):
    return json.dumps(value) if isinstance(value, list | dict) else value


def read_table(path: str | Path) -> list[dict]:
    """The rows of a results.csv."""
    path = Path(path)
    if not path.exists():
        return []
    with path.open(newline="") as f:
        return list(csv.DictReader(f))
