"""A study's table: its rows, one writer, and results.csv.

The table (:class:`Table`) lives in one folder and has one writer (``study.lock``, with its pid;
a lock left by a process that is gone is taken over, with a warning). Each row is one JSON line
of ``rows.jsonl``, appended as the point finishes and flushed to the operating system (a killed
study loses none), synced to disk at least every second; a line torn by a kill is discarded on
resume. ``results.csv`` (the grid, in grid order) is written from the rows at checkpoints (every
10 s or more) and at the end. Nothing is written through a link: a link in place of the table's
files is refused.

JSON lines rather than SQLite: there is one writer, an append of one line is the whole
transaction, and the table stays readable with any text tool.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import socket
import stat
import time
import warnings
from pathlib import Path

from ..atomic import write_text
from ..capacity.case import SearchSettings
from ..errors import ResultExists, StudyError, WorkTooLarge, brief
from ..provenance import finite
from ..records import not_text
from ..sim.simulate import SimSettings
from .case_build import WORK_BUDGET
from .case_schema import DEFAULT_HOLD
from .results import alive, start_time

OUTPUTS = ("dlcc_kg", "binding", "joint", "time_s", "open_loop_kg", "static_kg", "simulations",
           "wall_s", "status")
TABLE_FORMAT, TABLE_VERSION = "dlcc_pin study rows", 1
SYNC_EVERY = 1.0  # s between fsyncs of rows.jsonl
CHECKPOINT_EVERY = 10.0  # s between rewrites of results.csv (at least 50 times what one costs)
LOCK = "study.lock"


STUDY_BUDGET = 10 * WORK_BUDGET  # integration steps of a whole study (about 14 h at 0.5 ms)


def point_work(data: dict) -> float:
    """The most integration steps the search of checked case-file ``data`` takes: the steps of
    one run (its task's duration and hold over simulation.dt) x search.max_simulations."""
    task, sim = data["task"], data.get("simulation", {})
    duration = task.get("duration") or sum(task.get("durations") or ())
    steps = (duration + task.get("hold", DEFAULT_HOLD)) / sim.get("dt", SimSettings.dt)
    return steps * data.get("search", {}).get("max_simulations", SearchSettings.max_simulations)


def check_study_work(points: list[dict], what: str, long: bool = False) -> float:
    """The work (integration steps, :func:`point_work`) of the cases ``points`` still to
    compute, refused past STUDY_BUDGET unless ``long`` or every point's search.long says it
    is meant; ``what``: the study, as errors name it."""
    work = sum(point_work(p) for p in points)
    meant = long or (points and all(p.get("search", {}).get("long", False) for p in points))
    if work > STUDY_BUDGET and not meant:
        raise WorkTooLarge(f"{what}: {len(points)} cases of up to {work / len(points):.3g} "
                           f"steps each (the steps of a run x search.max_simulations) are "
                           f"{work:.3g} steps, past the budget of {STUDY_BUDGET:g} for a study "
                           "(about 14 h at 0.5 ms a step): fewer points, a shorter task, a "
                           "longer dt, a lower search.max_simulations, or `long` (search.long = "
                           "true in the base case) if the work is meant")
    return work


def error_row(status: str) -> dict:
    return {k: "" for k in OUTPUTS} | {"status": status.replace("\n", " ")}


class Table:
    """The rows of a study in ``folder``: ``rows.jsonl`` (whole rows, appended), ``results.csv``
    (written from them) and ``study.lock`` (its one writer). Use as a context manager."""

    def __init__(self, folder: str | Path, axes: list[str]):
        self.folder, self.axes = Path(folder), list(axes)
        self.path, self.csv = self.folder / "rows.jsonl", self.folder / "results.csv"
        self.lock = self.folder / LOCK
        self.rows: dict[str, dict] = {}
        self.discarded = 0
        self._file = None
        self._synced = self._written = time.monotonic()
        self._cost = 0.0  # s: what the last results.csv took to write

    def __enter__(self) -> Table:
        self._check_folder()
        self.folder.mkdir(parents=True, exist_ok=True)
        self._take_lock()
        try:
            self._open()
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc) -> None:
        try:
            if self._file is not None:
                with self._file:
                    self._file.flush()
                    os.fsync(self._file.fileno())
        finally:
            self._file = None
            self._release_lock()

    def _check_folder(self) -> None:
        if self.folder.is_symlink():
            raise ResultExists(f"{self.folder} is a link; a study table is written only in a "
                               "folder of its own: move the link or choose another name or `out`")
        for path in (self.path, self.csv, self.lock):
            if os.path.lexists(path) and not stat.S_ISREG(os.lstat(path).st_mode):
                what = "a link" if path.is_symlink() else "not a file"
                raise ResultExists(f"{path} is {what}; the study writes it only as a file of its "
                                   "own and never through a link: remove it, or choose another "
                                   "name or `out`")
        if self.folder.exists() and not self.path.exists() and (
                not self.folder.is_dir() or any(p.name != LOCK for p in self.folder.iterdir())):
            raise ResultExists(f"{self.folder} exists and is not a study table of this tool (no "
                               "rows.jsonl); move it or choose another study name or `out`")

    # --------------------------------------------------------------------------- one writer

    def _take_lock(self) -> None:
        """Create ``study.lock`` with this process's pid, or refuse while its writer lives; a
        lock whose process is gone is taken over (and said)."""
        record = json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                             "started": start_time(os.getpid()),
                             "written": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
        for _ in range(2):
            try:
                fd = os.open(self.lock, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW,
                             0o666)
            except FileExistsError:
                self._take_over()
                continue
            with os.fdopen(fd, "w") as f:
                f.write(record)
            return
        raise ResultExists(f"another dlcc took {self.lock} at the same moment; wait for it to "
                           "finish or choose another `out`")

    def _take_over(self) -> None:
        holder = _lock_holder(self.lock)
        if not holder:  # gone meanwhile: take it
            return
        pid, host = holder.get("pid"), holder.get("host")
        if host not in (None, socket.gethostname()):
            raise ResultExists(f"{self.folder} is being written by pid {pid} on {host} "
                               f"({self.lock}); if that process has ended, delete the lock file")
        if holder.get("young") or pid == os.getpid() or alive(pid, holder.get("started")):
            raise ResultExists(f"another dlcc (pid {pid}) is writing the study table "
                               f"{self.folder}; wait for it to finish or choose another `out`")
        writer = f"pid {pid}, which is no longer running" if pid else "a writer that left it unreadable"
        warnings.warn(f"{self.lock}: taken over from {writer} (a study that was killed); its "
                      "finished rows are kept", stacklevel=4)
        self.lock.unlink(missing_ok=True)

    def _release_lock(self) -> None:
        if _lock_holder(self.lock).get("pid") == os.getpid():
            self.lock.unlink(missing_ok=True)

    # ------------------------------------------------------------------------------- rows

    def _open(self) -> None:
        """Read the rows of ``rows.jsonl`` (a new table: write its header) and keep it open
        for appending; never through a link."""
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_APPEND | os.O_NOFOLLOW, 0o666)
        self._file = os.fdopen(fd, "r+b")
        raw = self._file.read()
        if raw.split(b"\n", 1)[0].strip():
            self._read(raw)
        else:  # new, or killed before its header was whole
            self._restart()

    def _restart(self) -> None:
        self._file.truncate(0)
        self._append({"format": TABLE_FORMAT, "version": TABLE_VERSION, "axes": self.axes})

    def _read(self, raw: bytes) -> None:
        lines = raw.split(b"\n")
        for n, line in enumerate(lines):
            if not line:
                continue
            try:
                record = json.loads(line)
            except (ValueError, RecursionError):
                if n == 0 and len(lines) <= 2:  # a header torn by a kill: start the table again
                    self._restart()
                    return
                if n < len(lines) - 1:
                    raise StudyError(f"{self.path} line {n + 1} is not a row; the table is "
                                     "damaged: move it away to start afresh") from None
                self.discarded = 1  # a row torn by a kill: dropped, recomputed
                self._file.truncate(sum(len(line) + 1 for line in lines[:n]))
                return
            if n == 0:
                self._check_header(record)
            elif not (isinstance(record, dict) and isinstance(record.get("key"), str)
                      and isinstance(record.get("point"), dict)
                      and isinstance(record.get("row"), dict) and "status" in record["row"]):
                raise StudyError(f"{self.path} line {n + 1} is not a row of this table; move the "
                                 "table away to start afresh")
            else:
                check_row(record, f"{self.path} line {n + 1}")
                self.rows[record["key"]] = record

    def _check_header(self, header) -> None:
        if not isinstance(header, dict) or header.get("format") != TABLE_FORMAT:
            raise StudyError(f"{self.path} is not a study table of this tool")
        if header.get("version") != TABLE_VERSION:
            raise StudyError(f"{self.path} is a study table of format {header.get('version')}; "
                             f"this dlcc_pin writes format {TABLE_VERSION}: start it afresh")
        if header.get("axes") != self.axes:
            raise StudyError(f"{self.folder} holds a study over the axes {header.get('axes')}, "
                             f"not {self.axes}: its columns would not match; give the study "
                             "another name or `out`")

    def _append(self, record: dict) -> None:
        """One whole line, flushed to the operating system (synced every SYNC_EVERY s)."""
        self._file.write((json.dumps(finite(record), default=str) + "\n").encode())
        self._file.flush()
        if time.monotonic() - self._synced >= SYNC_EVERY:
            os.fsync(self._file.fileno())
            self._synced = time.monotonic()

    def add(self, key: str, point: dict, row: dict) -> None:
        record = {"key": key, "point": point, "row": row}
        self._append(record)
        self.rows[key] = record

    def done(self, key: str, keep_failed: bool) -> bool:
        record = self.rows.get(key)
        return record is not None and (keep_failed or record["row"]["status"] == "ok")

    def ok(self, key: str) -> dict | None:
        """The row of ``key`` when it finished well, else None."""
        record = self.rows.get(key)
        return record["row"] if record and record["row"]["status"] == "ok" else None

    def flat(self, key: str, point: dict) -> dict:
        """The results.csv row of ``point`` (whose key is ``key``)."""
        return {"key": key, **{a: _cell(point[a]) for a in self.axes}, **self.rows[key]["row"]}

    def write_csv(self, points: list, labels: dict | None = None) -> None:
        """results.csv: the rows of ``points`` (grid points: ``key``, ``point``; those computed),
        in that order, replaced whole; ``labels``: column headers for the axes (default: their names)."""
        began = time.perf_counter()
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=["key", *self.axes, *OUTPUTS],
                                extrasaction="ignore")
        writer.writerow({"key": "key", **{a: (labels or {}).get(a, a) for a in self.axes},
                         **{o: o for o in OUTPUTS}})
        writer.writerows(self.flat(p.key, p.point) for p in points if p.key in self.rows)
        write_text(self.csv, buffer.getvalue())
        self._cost, self._written = time.perf_counter() - began, time.monotonic()

    def checkpoint(self, points: list, labels: dict | None = None) -> None:
        """:meth:`write_csv` when the last one is CHECKPOINT_EVERY s old, and at least 50 times
        as old as it took (so that the table costs the study at most 2 %)."""
        if time.monotonic() - self._written >= max(CHECKPOINT_EVERY, 50 * self._cost):
            self.write_csv(points, labels)


def _lock_holder(path: Path) -> dict:
    """What a study lock says ({} if there is none); ``young`` when it is unreadable but was
    made in the last 10 s (its writer may be writing it)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except FileNotFoundError:
        return {}
    except OSError as exc:
        raise ResultExists(f"{path} cannot be read ({exc.strerror}); remove it") from None
    with os.fdopen(fd, "rb") as f:
        raw, made = f.read(4096), os.fstat(f.fileno()).st_mtime
    try:
        holder = json.loads(raw)
    except (ValueError, RecursionError):  # not JSON, or nested past the parser's depth
        holder = None
    if not isinstance(holder, dict) or not isinstance(holder.get("pid"), int):
        return {"young": time.time() - made < 10.0}
    return holder


def _number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _mass(value) -> bool:  # kg >= 0; an unbounded mass is stored as "inf"
    return (_number(value) and value >= 0) or value == "inf"


ROW_CHECKS = {  # what each column of a finished row holds, and how it is said
    "dlcc_kg": (lambda v: _number(v) and math.isfinite(v) and v >= 0, "a mass >= 0 in kg"),
    "binding": (lambda v: isinstance(v, str), "a constraint name"),
    "joint": (lambda v: isinstance(v, str), "a joint name"),
    "time_s": (lambda v: v in (None, "nan") or (_number(v) and math.isfinite(v)), "a time in s"),
    "open_loop_kg": (lambda v: _mass(v) or v == "nan", "a mass >= 0 in kg"),
    "static_kg": (lambda v: _mass(v) or v == "nan", "a mass >= 0 in kg"),
    "simulations": (lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0,
                    "a count >= 0"),
    "wall_s": (lambda v: _number(v) and math.isfinite(v) and v >= 0, "a time >= 0 in s"),
}


def check_row(record: dict, where: str) -> None:
    """Refuse a row of ``rows.jsonl`` (at ``where``: file and line) holding a string that is not
    text (a lone surrogate), whose status is not text,
    or which finished (``status`` "ok") without every column of :data:`ROW_CHECKS` in range
    (a failed row holds "" in them): a tampered table never reaches results.csv."""
    fix = "delete that line to compute the point again"
    at = not_text(record)
    if at is not None:
        raise StudyError(f"{where}: {at!r} holds a lone surrogate, not text; {fix}")
    row = record["row"]
    if not isinstance(row["status"], str):
        raise StudyError(f"{where}: 'status' must be text, got {brief(row['status'])}; {fix}")
    for key, (ok, what) in ROW_CHECKS.items():
        if key not in row:
            if row["status"] == "ok" and key != "wall_s":
                raise StudyError(f"{where}: 'row.{key}' is missing from a finished row; {fix}")
        elif not (ok(row[key]) or (row["status"] != "ok" and row[key] == "")):
            raise StudyError(f"{where}: 'row.{key}' must be {what}, got {brief(row[key])}; "
                             f"{fix}")


def _cell(value):
    return json.dumps(value) if isinstance(value, list | dict) else value
