"""Studies: many DLCCs over a grid of case variations, resumable, on any Executor.

A study is a base case file plus axes. Each grid point is an ordinary case (the base with the
point's values written in); its row lands in a CSV as soon as it finishes, keyed by a hash of the
case, so a rerun skips what is done and a killed study loses nothing finished.

Axes are dotted case-file keys (``controller.r_scale``, ``constraints.delta``,
``controller.kind``, ...) or one of:

* ``task.offset_x`` / ``task.offset_y`` / ``task.offset_z``: move every Cartesian task point (m),
  the axes of a DLCC map of the workspace;
* ``motors.scale``: multiply every stall torque.

Execution goes through a ``concurrent.futures.Executor``: in-process (``workers=1``), local
processes (default, all cores), or a Dask cluster (``scheduler="tcp://..."``; needs the
``distributed`` extra).
"""

from __future__ import annotations

import copy
import csv
import hashlib
import itertools
import json
import os
import time
from collections.abc import Iterable
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from . import config
from .dlcc import search
from .errors import DlccError

SPECIAL_AXES = ("task.offset_x", "task.offset_y", "task.offset_z", "motors.scale")
OUTPUTS = ("dlcc_kg", "binding", "joint", "time_s", "open_loop_kg", "static_kg", "simulations",
           "wall_s", "status")


@dataclass(frozen=True)
class Study:
    """A base case (raw case-file data and its folder) and the axes to vary."""

    base: dict
    folder: Path
    axes: dict
    name: str = "study"

    def points(self) -> list[dict]:
        """Every grid point: {axis: value}."""
        names = list(self.axes)
        return [dict(zip(names, values)) for values in itertools.product(*self.axes.values())]

    def case_data(self, point: dict) -> dict:
        """The case-file data of one grid point."""
        data = copy.deepcopy(self.base)
        for axis, value in point.items():
            _apply(data, axis, value, self.folder)
        return data


def read_study(path: str | Path) -> Study:
    """A study file: ``base = "case.toml"`` (relative to the study file), ``name``, ``[axes]``."""
    path = Path(path)
    data = config.tomllib.loads(path.read_text()) if path.exists() else None
    if data is None:
        raise config.CaseFileError(f"study file '{path}' not found")
    unknown = set(data) - {"base", "name", "axes"}
    if unknown:
        raise config.CaseFileError(f"unknown key '{sorted(unknown)[0]}' in {path}; valid keys: "
                                   "base, name, axes")
    if "base" not in data or not data.get("axes"):
        raise config.CaseFileError(f"{path} needs base = \"case.toml\" and an [axes] table")
    base_path = path.parent / data["base"]
    base = config.load_toml(base_path)
    for axis, values in data["axes"].items():
        if not isinstance(values, list) or not values:
            raise config.CaseFileError(f"axis '{axis}' needs a non-empty list of values")
        _apply(copy.deepcopy(base), axis, values[0], base_path.parent)  # checks the axis name
    return Study(base, base_path.parent, data["axes"], data.get("name", path.stem))


def _apply(data: dict, axis: str, value, folder: Path) -> None:
    if axis.startswith("task.offset_"):
        i = "xyz".index(axis[-1])
        task = data["task"]
        key = "upper_left" if task.get("kind") == "square" else "points"
        if task.get("kind") == "joint" or key not in task:
            raise config.CaseFileError(f"axis '{axis}' needs a Cartesian task with points")
        pts = task[key] if key == "points" else [task[key]]
        for p in pts:
            if i >= len(p):
                raise config.CaseFileError(f"axis '{axis}': the task's points have {len(p)} "
                                           "coordinates")
            p[i] += value
        return
    if axis == "motors.scale":
        robot = config.robot_from(data, folder)
        motors = data["robot"].setdefault("motors", {})
        for name, u_s, w_s in zip(robot.motors.names, robot.motors.stall_torque,
                                  robot.motors.no_load_speed):
            current = motors.get(name, [float(u_s), float(w_s)])
            motors[name] = [current[0] * value, current[1]]
        return
    section, _, key = axis.partition(".")
    if section not in config.SCHEMA or not isinstance(config.SCHEMA[section], dict) or (
            key not in config.SCHEMA[section]):
        raise config.CaseFileError(f"unknown axis '{axis}'; use a case-file key such as "
                                   f"controller.r_scale, or one of {', '.join(SPECIAL_AXES)}")
    data.setdefault(section, {})[key] = value


def case_key(data: dict, folder: Path) -> str:
    """A hash of the case: its data, and the URDF file's bytes when it names a file."""
    digest = hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode())
    urdf = folder / data["robot"]["urdf"]
    if urdf.suffix == ".urdf" and urdf.exists():
        digest.update(urdf.read_bytes())
    return digest.hexdigest()[:16]


def run_point(data: dict, folder: str) -> dict:
    """DLCC of one case; never raises for bad input (the row says what went wrong)."""
    start = time.perf_counter()
    try:
        cf = config.build(data, Path(folder))
        r = search(cf.case, tol=cf.tol, max_mass=cf.max_mass)
        row = {"dlcc_kg": r.dlcc, "binding": r.binding["constraint"], "joint": r.binding["joint"],
               "time_s": r.binding["time"], "open_loop_kg": r.open_loop.mass,
               "static_kg": r.static.mass, "simulations": r.simulations, "status": "ok"}
    except DlccError as exc:
        row = {k: "" for k in OUTPUTS} | {"status": f"error: {exc}"}
    row["wall_s"] = time.perf_counter() - start
    return row


class SerialExecutor(Executor):
    """Runs each task in this process when it is submitted."""

    def submit(self, fn, /, *args, **kwargs):
        future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # handed to the caller through the future
            future.set_exception(exc)
        return future


def executor(workers: int | None = None, scheduler: str | None = None) -> Executor:
    """In-process for 1 worker, a Dask cluster's executor for a scheduler address, else processes."""
    if scheduler:
        try:
            from distributed import Client
        except ImportError:
            raise DlccError("a Dask scheduler needs the 'distributed' package: "
                            "pip install 'dlcc_pin[dask]'") from None
        return Client(scheduler).get_executor()
    if workers == 1:
        return SerialExecutor()
    return ProcessPoolExecutor(max_workers=workers or os.cpu_count())


def close(pool: Executor) -> None:
    """Shut an executor down, and the Dask client behind it if there is one."""
    pool.shutdown()
    client = getattr(pool, "_client", None)
    if client is not None:
        client.close()


def run_study(study: Study, table: str | Path, pool: Executor | None = None,
              progress: bool = False) -> list[dict]:
    """Compute every grid point missing from ``table`` (CSV), appending rows as they finish.

    Returns all rows of the table, in grid order.
    """
    table = Path(table)
    done = {row["key"]: row for row in read_table(table)}
    points = study.points()
    cases = [(point, study.case_data(point)) for point in points]
    keys = [case_key(data, study.folder) for _, data in cases]
    todo = [(key, point, data) for key, (point, data) in zip(keys, cases) if key not in done]
    columns = ["key", *study.axes, *OUTPUTS]
    pool = pool or executor()
    window = 1 if isinstance(pool, SerialExecutor) else 2 * (
        getattr(pool, "_max_workers", None) or os.cpu_count() or 1)
    pending: dict[Future, tuple] = {}
    queue = iter(todo)
    with tqdm(total=len(points), initial=len(points) - len(todo), desc=study.name, unit="case",
              disable=not progress) as bar:
        while True:
            while len(pending) < window:  # a bounded window: rows land while others still run
                item = next(queue, None)
                if item is None:
                    break
                key, point, data = item
                pending[pool.submit(run_point, data, str(study.folder))] = (key, point)
            if not pending:
                break
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                key, point = pending.pop(future)
                row = {"key": key, **{a: _cell(point[a]) for a in study.axes}, **future.result()}
                _append(table, columns, row)
                done[key] = row
                bar.update()
    return [done[k] for k in keys]


def _cell(value):
    return json.dumps(value) if isinstance(value, list | dict) else value


def read_table(path: str | Path) -> list[dict]:
    path = Path(path)
    if not path.exists():
        return []
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _append(path: Path, columns: list[str], row: dict) -> None:
    new = not path.exists()
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        if new:
            writer.writeheader()
        writer.writerow(row)
        f.flush()
        os.fsync(f.fileno())


def size_motors(case_data: dict, folder: str | Path, target_mass: float,
                joints: Iterable[str] | None = None, rel_tol: float = 1e-3,
                max_scale: float = 100.0) -> dict:
    """Smallest factor on the stall torques (of ``joints``, default all) carrying ``target_mass``.

    Feasibility grows with the factor, so this bisects on it (relative tolerance ``rel_tol``).
    Returns the scale, the motors it gives, and the simulations used.
    """
    from .dlcc import run

    folder = Path(folder)
    robot = config.robot_from(case_data, folder)
    chosen = list(joints or robot.motors.names)
    unknown = set(chosen) - set(robot.motors.names)
    if unknown:
        raise DlccError(f"no controlled joint {sorted(unknown)[0]}; joints: "
                        f"{', '.join(robot.motors.names)}")
    base = {n: [float(u), float(w)] for n, u, w in zip(robot.motors.names,
                                                      robot.motors.stall_torque,
                                                      robot.motors.no_load_speed)}
    base |= {k: list(v) for k, v in case_data["robot"].get("motors", {}).items()}
    runs = 0

    def feasible(scale: float) -> bool:
        nonlocal runs
        data = copy.deepcopy(case_data)
        data["robot"]["motors"] = {n: [u * (scale if n in chosen else 1.0), w]
                                   for n, (u, w) in base.items()}
        runs += 1
        cf = config.build(data, folder)
        return run(cf.case, target_mass, first_violation=True).feasible  # only asks whether it fails

    lo, hi = 0.0, 1.0
    while not feasible(hi):
        lo, hi = hi, 2 * hi
        if hi > max_scale:
            raise DlccError(f"{target_mass} kg is not carried even with {max_scale}x the stall "
                            "torque: another constraint (tracking, ZMP) binds")
    while hi - lo > rel_tol * hi:
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if feasible(mid) else (mid, hi)
    return {"scale": hi, "joints": chosen, "simulations": runs,
            "motors": {n: [u * (hi if n in chosen else 1.0), w] for n, (u, w) in base.items()}}
