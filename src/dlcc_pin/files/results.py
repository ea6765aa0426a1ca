"""The result folder: one format, written in one place, read in one place, versioned.

A result folder ``OUT/NAME`` holds everything needed to replot and replay it from any folder::

    dlcc-result.json   the marker: format, version, kind, complete, what wrote it
    robot.urdf         the URDF the model was built from (its sha256 is checked on use)
    robot.json         how to rebuild the robot: payload frame, mesh folders, motors, limits
    dlcc.json          the DLCC record (:class:`dlcc.DLCCResult`)
    run.npz, run.json  the run at the DLCC (:class:`simulate.SimResult`)
    figures/           its figures
    case.toml          the case file as given (``dlcc run``), overrides.json

A collection (``dlcc paper``) holds several result folders and names the one ``plot`` and
``play`` show. Writes are atomic: a result is written into a hidden folder beside the target and
renamed into place once complete, so an interrupted write leaves the old result (or none), never
a half folder. ``--force`` only replaces a folder that carries this tool's marker, and nothing
outside the output folder is created, changed or deleted.
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import shutil
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from .. import records
from ..atomic import work_folder, work_folders, write_text
from ..errors import (
    DlccError,
    OutputError,
    PayloadError,
    RecordError,
    ResultExists,
    ResultFolderError,
)
from ..model.motors import MotorSpec
from ..model.payload import Payload
from ..model.robot import InertiaCheck
from ..provenance import dumps, versions

MARKER = "dlcc-result.json"
MARKER_BYTES = 2**20  # a marker is a few hundred bytes
FORMAT, VERSION = "dlcc_pin result", 1
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")


def check_name(name, key: str = "name") -> str:
    """``name`` if it is one safe folder name, else an OutputError naming ``key``."""
    if not isinstance(name, str) or not NAME.fullmatch(name) or name.endswith("."):
        raise OutputError(f"{key} = {name!r} must be one folder name: 1-100 letters, digits, '.', "
                          "'_' or '-', starting with a letter or digit (no '/', no '..'); "
                          f"change {key}")
    return name


@dataclass(frozen=True)
class _StoredMarker:
    """What a marker holds (:meth:`ResultWriter._write_marker`, :func:`commit_member`)."""

    format: str
    version: int
    kind: str
    complete: bool
    name: str = ""
    pid: int | None = None
    started: int | None = None  # the writer's start, /proc/<pid>/stat field 22 (clock ticks)
    primary: str | None = None
    description: str = ""
    written: str = ""


def marker(folder: Path, fix: str = records.RERUN) -> dict | None:
    """The checked marker of ``folder``; None when it has none, or one of another format (not
    this tool's); a damaged one is a RecordError (``fix``: what its message says to do)."""
    path = Path(folder) / MARKER
    if not path.is_file():
        return None
    data = records.read_json(path, MARKER_BYTES, fix)
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        return None
    return records.checked(data, _StoredMarker, path, fix=fix)


def _ours(folder: Path) -> dict | None:
    """The marker of one of this tool's folders, or None for anything else, damaged included
    (a stale work folder with a damaged marker is left alone)."""
    try:
        return marker(folder)
    except RecordError:
        return None


class ResultWriter:
    """Creates ``out/name`` atomically. Use as a context manager; call :meth:`commit` at the end.

    Entering checks the name, that ``out`` is a writable folder (creating it if needed) and the
    exists / ``force`` rule, and makes the hidden work folder :attr:`folder` — all before any
    computation. Leaving without :meth:`commit` (an error, Ctrl-C, SIGTERM turned into SystemExit)
    removes the work folder and leaves any old result untouched. ``inputs``: the files the
    command reads (a case file's: :func:`case_read.inputs`), which ``--force`` never deletes.
    """

    def __init__(self, out: str | Path, name: str, force: bool = False, kind: str = "run",
                 inputs: Sequence[str | Path] = ()):
        self.out, self.name = Path(out), check_name(name)
        self.target, self.force, self.kind = self.out / self.name, force, kind
        self.inputs = [Path(p) for p in inputs]  # never replaced
        self.folder: Path | None = None
        self.committed = False

    def __enter__(self) -> ResultWriter:
        check_out(self.out)
        _clean_stale(self.out, self.name)
        if self.target.exists() or self.target.is_symlink():
            if self.target.is_symlink() or not self.target.is_dir():
                raise ResultExists(f"{self.target} exists and is not a folder; move it or choose "
                                   "another `out` or name")
            if not self.force:
                raise ResultExists(f"{self.target} exists; use `force` to replace it or `out` "
                                   "elsewhere")
            try:
                ours = marker(self.target, fix="`force` only replaces a folder whose marker "
                              "says it is this tool's result: move or remove it yourself, or "
                              "choose another `out` or name")
            except RecordError as exc:
                raise ResultExists(str(exc)) from None
            if ours is None:
                raise ResultExists(f"{self.target} exists but is not a result of this tool (no "
                                   f"{MARKER}); `force` only replaces results: move it or choose "
                                   "another `out` or name")
            target = self.target.resolve()
            held = [p for p in self.inputs if target == p.resolve() or target in p.resolve().parents]
            if held:
                shown = held[0] if held[0].resolve() == held[0].absolute() else (
                    f"{held[0].resolve()} (as {held[0]})")
                raise ResultExists(f"{self.target} holds {shown}, which this command reads; "
                                   "`force` would delete it: choose another `out` or name")
        try:
            self.folder = work_folder(self.out, f".{self.name}.tmp-")
        except OSError as exc:
            raise OutputError(f"cannot write in `out` {self.out}: {exc.strerror}") from None
        self._write_marker(complete=False)
        return self

    def _write_marker(self, complete: bool, **extra) -> None:
        marker = {"format": FORMAT, "version": VERSION, "kind": self.kind, "name": self.name,
                  "complete": complete, "pid": os.getpid(), "started": start_time(os.getpid()),
                  "written": time.strftime("%Y-%m-%dT%H:%M:%S%z"), **extra}
        if complete:
            marker["versions"] = versions()
        write_text(self.folder / MARKER, dumps(marker))

    def commit(self, **extra) -> Path:
        """Mark the work folder complete and put it in place of ``out/name``; returns that."""
        self._write_marker(complete=True, **extra)
        old = None
        if self.target.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{self.name}.old-", dir=self.out))
            os.rename(self.target, old / "result")
        os.rename(self.folder, self.target)
        self.committed = True
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return self.target

    def __exit__(self, *exc) -> None:
        if not self.committed and self.folder is not None:
            shutil.rmtree(self.folder, ignore_errors=True)


def check_out(out: Path) -> None:
    """``out`` is a writable folder (created if missing), or an OutputError saying why not."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputError(f"`out` {out} is a file, not a folder; give a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create `out` {out}: {exc.strerror}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise OutputError(f"`out` {out} is not writable; give a folder you can write to")


def _clean_stale(out: Path, name: str) -> None:
    """Remove work folders of ``name`` left by killed runs (a complete one whose rename was cut
    short is put in place when there is no result); put back an old result whose replacement was
    interrupted between the two renames."""
    for path in work_folders(out, name, "tmp"):
        found = _ours(path)
        if found is None:  # killed before its marker: only ours if it holds nothing else
            if all(p.name.startswith(f".{MARKER}.") for p in path.iterdir()):
                shutil.rmtree(path, ignore_errors=True)
        elif alive(found.get("pid"), found.get("started")):
            if not found["complete"]:
                raise ResultExists(f"another dlcc (pid {found['pid']}) is writing {out / name}; "
                                   "wait for it or choose another name")
        elif found["complete"] and not (out / name).exists():
            os.rename(path, out / name)
        else:
            shutil.rmtree(path, ignore_errors=True)
    for path in work_folders(out, name, "old"):
        saved = path / "result"
        if saved.is_dir() and _ours(saved) is not None and not (out / name).exists():
            os.rename(saved, out / name)
        if _ours(path / "result") is not None or not any(path.iterdir()):
            shutil.rmtree(path, ignore_errors=True)


PID_MAX = 2**22  # Linux's largest pid (kernel/pid_max is at most 4194304)


def alive(pid, started=None) -> bool:
    """A live process with this pid, other than this one, that started at ``started`` (its
    :func:`start_time`, when the record has one): a pid reused by another process since is not
    it, and what is not a pid at all (a bool, a float, a huge or negative number) is none.
    Without a start time a live pid is taken for the writer (never two writers at once)."""
    if type(pid) is not int or not 0 < pid <= PID_MAX or pid == os.getpid():
        return False
    now = start_time(pid)
    if now is not None:
        return type(started) is not int or now == started
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    return True  # it lives, and nothing tells when it started


def start_time(pid: int) -> int | None:
    """When process ``pid`` started (field 22 of /proc/<pid>/stat: clock ticks after boot), or
    None when /proc does not say (no such process, not Linux)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_bytes()
    except OSError:
        return None
    fields = stat[stat.rfind(b")") + 2:].split()  # after the command name, fields 3, 4, ...
    try:
        return int(fields[22 - 3])
    except (IndexError, ValueError):
        return None


# ================================================================================ run folders


def write_robot(folder: Path, robot) -> None:
    """``robot.urdf`` and ``robot.json``: enough to rebuild ``robot`` without its payload."""
    text = robot.urdf
    write_text(folder / "robot.urdf", text)
    record = {
        "urdf": "robot.urdf", "urdf_sha256": hashlib.sha256(text.encode()).hexdigest(),
        "payload_frame": robot.payload_frame,
        "package_dirs": [str(Path(d).resolve()) for d in robot.source["package_dirs"]],
        "joint_limits": robot.source["joint_limits"], "prescribed": list(robot.prescribed),
        "motors": robot.motors.as_dict(), "source": robot.source,
        "inertia_check": robot.source.get("inertia_check", "error"),
    }
    write_text(folder / "robot.json", dumps(record))


def _own_fields(motors: dict) -> dict:
    """Each saved motor without the fields of other envelope kinds (earlier results kept the
    URDF's effort and velocity beside a DC line's data, which loading now refuses)."""
    from ..model.motors import ENVELOPE_OF

    return {joint: {k: v for k, v in spec.items()
                    if k not in ENVELOPE_OF or spec.get("envelope", "box") in ENVELOPE_OF[k]}
            if isinstance(spec, dict) else spec for joint, spec in motors.items()}


@dataclass(frozen=True)
class _StoredRobot:
    """What ``robot.json`` holds (:func:`write_robot`)."""

    urdf: str
    urdf_sha256: str
    payload_frame: str
    package_dirs: list[str]
    joint_limits: dict[str, tuple[float, float]]
    prescribed: list[str]
    motors: dict[str, MotorSpec]
    inertia_check: InertiaCheck = "error"  # as the robot was loaded (older records: the default)


def read_robot(folder: Path):
    """The robot of a result folder (no payload), after checking its URDF's sha256."""
    from ..model.robot import load_robot
    from ..model.urdf import MAX_URDF_BYTES

    folder = Path(folder)
    path = folder / "robot.json"
    record = records.read(path, _StoredRobot)
    for joint, spec in record["motors"].items():  # a motor's data is finite when written
        bad = next((k for k, v in spec.items() if isinstance(v, float) and not math.isfinite(v)),
                   None)
        if bad:
            raise RecordError(f"{path}: 'motors.{joint}.{bad}' = {spec[bad]} is not finite; "
                              f"{records.RERUN}")
    if not (NAME.fullmatch(record["urdf"]) and not record["urdf"].endswith(".")):
        raise RecordError(f"{path}: 'urdf' = {record['urdf']!r} is not a file of the folder; "
                          f"{records.RERUN}")
    try:
        urdf = folder / record["urdf"]
        if urdf.stat().st_size > MAX_URDF_BYTES:
            raise RecordError(f"{urdf} is larger than any URDF; {records.RERUN}")
        text = urdf.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise RecordError(f"{folder}: cannot read its robot's URDF ({exc}); {records.RERUN}") \
            from None
    if hashlib.sha256(text.encode()).hexdigest() != record["urdf_sha256"]:
        raise ResultFolderError(f"{folder / record['urdf']} changed since the result was written "
                                "(sha256 differs); rerun the case")
    try:
        return load_robot(text, payload_frame=record["payload_frame"],
                          package_dirs=record["package_dirs"],
                          motors=_own_fields(record["motors"]),
                          prescribed=tuple(record["prescribed"]),
                          joint_limits=record["joint_limits"],
                          inertia_check=record.get("inertia_check", "error"))
    except DlccError as exc:
        raise RecordError(f"{path}: its robot cannot be rebuilt ({exc}); {records.RERUN}") \
            from None


def write_desired(folder: Path, desired) -> Path:
    """``desired.npz``: the desired motion (t, q, v, a) the figures draw against."""
    path = Path(folder) / "desired.npz"
    np.savez(path, t=desired.t, q=desired.q, v=desired.v, a=desired.a)
    return path


def read_desired(folder: Path, robot=None):
    """The desired motion of a result folder (t, q, v, a), or None when it holds none; its
    arrays are checked against ``robot`` when given (a damaged file is a RecordError)."""
    path = Path(folder) / "desired.npz"
    if not path.is_file():
        return None
    arrays = records.read_npz(path)
    shapes = {"t": (), "q": (robot.model.nq,), "v": (robot.model.nv,), "a": (robot.model.nv,)} \
        if robot is not None else dict.fromkeys("tqva")
    _check_arrays(arrays, shapes, path)
    return SimpleNamespace(**{k: arrays[k] for k in "tqva"})


def _check_arrays(arrays: dict, shapes: dict, path: Path) -> None:
    """Every array of ``shapes`` present (each of its row shape, None: any), one row per instant
    of ``t``, all finite, ``t`` increasing; else a RecordError naming the array."""
    missing = [k for k in ("t", *shapes) if k not in arrays]
    if missing:
        raise RecordError(f"{path}: array '{missing[0]}' is missing; {records.RERUN}")
    t = arrays["t"]
    if t.ndim != 1 or not len(t) or np.any(np.diff(t) < 0):
        raise RecordError(f"{path}: 't' is not one increasing row of times; {records.RERUN}")
    for name, array in arrays.items():
        row = shapes.get(name)
        if len(array.shape) < 1 or array.shape[0] != len(t) or (
                row is not None and array.shape[1:] != row):
            want = (len(t), *row) if row is not None else f"({len(t)}, ...)"
            raise RecordError(f"{path}: array '{name}' has shape {array.shape}, not {want}; "
                              f"{records.RERUN}")
        if array.dtype.kind == "f" and not np.isfinite(array).all():
            raise RecordError(f"{path}: array '{name}' holds values that are not finite; "
                              f"{records.RERUN}")


def _check_run(run, robot, path: Path) -> None:
    """The arrays of a run read back fit ``robot`` (:class:`simulate.SimResult`'s shapes)."""
    nq, nv, nc = robot.model.nq, robot.model.nv, len(robot.ic)
    shapes = {"q": (nq,), "v": (nv,), "a": (nv,), "tau": (nc,), "tau_ff": (nc,),
              "lower": (nc,), "upper": (nc,), "x": (3,), "x_des": (3,), "error": (),
              "zmp": (2,), "zmp_margin": (), "angle_error": (), "support": None}
    arrays = {k: getattr(run, k) for k in run.ARRAYS if getattr(run, k) is not None}
    _check_arrays(arrays, {k: v for k, v in shapes.items() if k in arrays or k in
                           ("q", "v", "a", "tau", "lower", "upper", "x", "x_des", "error")},
                  path)


def write_run(folder: Path, robot, result, delta: float) -> None:
    """A run result's files (robot, DLCC record, the run at the DLCC) into ``folder``."""
    write_robot(folder, robot)
    result.save(folder / "dlcc.json")
    if result.at_dlcc is not None and result.at_dlcc.result is not None:
        result.at_dlcc.result.save(folder / "run")


@dataclass
class Saved:
    """A result folder as read back: the robot carrying the payload of the run, the record, the
    run at the DLCC (None when even no payload was feasible and the run diverged)."""

    folder: Path
    robot: object
    record: object
    run: object
    delta: float

    @property
    def name(self) -> str:
        return self.record.case.get("case", self.folder.name)


READ_BY = "plot, play and report read folders of `dlcc run`, `paper`, `compare` and `optimize`"


def read(folder: str | Path, writing: bool = False) -> Saved:
    """Read a result folder (a collection gives its primary result); ``writing``: the work
    folder of a result being written (no complete marker yet)."""
    from ..capacity.result import DLCCResult
    from ..sim.simulate import SimResult

    folder = Path(folder)
    found = marker(folder)
    if found is None and not writing:
        table = next((f for f in ("chart.json", "pareto.json") if (folder / f).exists()), None)
        if table:
            raise ResultFolderError(f"{folder} holds a study table ({table}, results.csv and its "
                                    f"figure), not one DLCC result: {READ_BY}")
        raise ResultFolderError(f"{folder} is not a result folder written by dlcc (no {MARKER}); "
                                "give a folder written by `dlcc run` or `dlcc paper`")
    if not writing:
        if found["kind"] in ("robust", "size"):
            raise ResultFolderError(f"{folder} is a `dlcc {found['kind']}` result "
                                    f"({found['kind']}.json), not one DLCC result: {READ_BY}")
        if not found["complete"]:
            raise ResultFolderError(f"{folder} is an unfinished result (its write was "
                                    "interrupted); rerun the case")
        if found["version"] != VERSION:
            raise ResultFolderError(f"{folder} was written in result format "
                                    f"{found['version']}; this dlcc_pin reads format "
                                    f"{VERSION}: rerun the case")
        if found["kind"] == "collection":
            primary = found.get("primary")
            inside = folder / primary if isinstance(primary, str) and NAME.fullmatch(primary) \
                else None
            if inside is None or inside.is_symlink() or not inside.is_dir():
                raise ResultFolderError(f"{folder}: its marker names no result folder inside it "
                                        f"(primary = {primary!r}); rerun the case")
            return read(inside)
    record = DLCCResult.load(folder / "dlcc.json")
    robot = read_robot(folder)
    run = None
    if record.dlcc > 0 and not (folder / "run.npz").exists():
        raise ResultFolderError(f"{folder}: run.npz is missing (the record says "
                                f"{record.dlcc:.3f} kg); rerun the case")
    if (folder / "run.npz").exists():
        run = SimResult.load(folder / "run")
        _check_run(run, robot, folder / "run.npz")
        payload = records.checked(run.info.get("provenance", {}), _StoredRunProvenance,
                                  folder / "run.json", "info.provenance")["payload"]
        if payload:
            try:
                robot = robot.with_payload(Payload(**payload))
            except PayloadError as exc:
                raise RecordError(f"{folder / 'run.json'}: 'info.provenance.payload': {exc}; "
                                  f"{records.RERUN}") from None
    return Saved(folder, robot, record, run, record.case["delta_m"])


@dataclass(frozen=True)
class _StoredRunProvenance:
    """The payload a run carried, as its provenance keeps it (:func:`provenance.provenance`)."""

    payload: Payload | None = None


def commit_member(parent: Path, name: str, fill, **extra) -> Path:
    """Write one result folder ``parent/name`` of a collection being built (no atomic swap is
    needed: the collection itself is renamed into place)."""
    folder = Path(parent) / check_name(name)
    folder.mkdir()
    fill(folder)
    marker = {"format": FORMAT, "version": VERSION, "kind": "run", "name": name, "complete": True,
              "written": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "versions": versions(), **extra}
    write_text(folder / MARKER, dumps(marker))
    return folder

