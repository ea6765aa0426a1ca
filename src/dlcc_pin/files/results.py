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
import json
import os
import re
import shutil
import tempfile
import time
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from ..errors import OutputError, ResultExists, ResultFolderError
from ..provenance import dumps, versions

MARKER = "dlcc-result.json"
FORMAT, VERSION = "dlcc_pin result", 1
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")


def check_name(name, key: str = "name") -> str:
    """``name`` if it is one safe folder name, else an OutputError naming ``key``."""
    if not isinstance(name, str) or not NAME.fullmatch(name) or name.endswith("."):
        raise OutputError(f"{key} = {name!r} must be one folder name: 1-100 letters, digits, '.', "
                          "'_' or '-', starting with a letter or digit (no '/', no '..'); "
                          f"change {key}")
    return name


def _marker(folder: Path) -> dict | None:
    try:
        data = json.loads((folder / MARKER).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("format") == FORMAT else None


def is_result(folder: Path) -> bool:
    """The folder carries this tool's marker of a complete result."""
    marker = _marker(Path(folder))
    return bool(marker and marker.get("complete"))


class ResultWriter:
    """Creates ``out/name`` atomically. Use as a context manager; call :meth:`commit` at the end.

    Entering checks the name, that ``out`` is a writable folder (creating it if needed) and the
    exists / ``force`` rule, and makes the hidden work folder :attr:`folder` — all before any
    computation. Leaving without :meth:`commit` (an error, Ctrl-C, SIGTERM turned into SystemExit)
    removes the work folder and leaves any old result untouched.
    """

    def __init__(self, out: str | Path, name: str, force: bool = False, kind: str = "run",
                 inputs: Sequence[str | Path] = ()):
        self.out, self.name = Path(out), check_name(name)
        self.target, self.force, self.kind = self.out / self.name, force, kind
        self.inputs = [Path(p) for p in inputs]  # files this job reads: never replaced
        self.folder: Path | None = None
        self.committed = False

    def __enter__(self) -> ResultWriter:
        check_out(self.out)
        _clean_stale(self.out, self.name)
        if self.target.exists() or self.target.is_symlink():
            if self.target.is_symlink() or not self.target.is_dir():
                raise ResultExists(f"{self.target} exists and is not a folder; move it or choose "
                                   "another --out or name")
            if not self.force:
                raise ResultExists(f"{self.target} exists; use --force to replace it or --out "
                                   "elsewhere")
            if _marker(self.target) is None:
                raise ResultExists(f"{self.target} exists but is not a result of this tool (no "
                                   f"{MARKER}); --force only replaces results: move it or choose "
                                   "another --out or name")
            held = [p for p in self.inputs if self.target.resolve() in p.resolve().parents]
            if held:
                raise ResultExists(f"{self.target} holds {held[0]}, which this command reads; "
                                   "--force would delete it: choose another --out or name")
        try:
            self.folder = Path(tempfile.mkdtemp(prefix=f".{self.name}.tmp-", dir=self.out))
        except OSError as exc:
            raise OutputError(f"cannot write in --out {self.out}: {exc.strerror}") from None
        self._write_marker(complete=False)
        return self

    def _write_marker(self, complete: bool, **extra) -> None:
        marker = {"format": FORMAT, "version": VERSION, "kind": self.kind, "name": self.name,
                  "complete": complete, "pid": os.getpid(),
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
        raise OutputError(f"--out {out} is a file, not a folder; give a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create --out {out}: {exc.strerror}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise OutputError(f"--out {out} is not writable; give a folder you can write to")


def _work_folders(out: Path, name: str, kind: str):
    """The hidden work folders this module makes for ``name`` (mkdtemp's 8-character suffix)."""
    pattern = re.compile(re.escape(f".{name}.{kind}-") + r"[A-Za-z0-9_]{8}")
    return [p for p in out.glob(f".{name}.{kind}-*") if pattern.fullmatch(p.name) and p.is_dir()]


def _clean_stale(out: Path, name: str) -> None:
    """Remove work folders of ``name`` left by killed runs (a complete one whose rename was cut
    short is put in place when there is no result); put back an old result whose replacement was
    interrupted between the two renames."""
    for path in _work_folders(out, name, "tmp"):
        marker = _marker(path)
        if marker is None:  # killed before its marker: only ours if it holds nothing else
            if all(p.name.startswith(f".{MARKER}.") for p in path.iterdir()):
                shutil.rmtree(path, ignore_errors=True)
        elif _alive(marker.get("pid")):
            if not marker.get("complete"):
                raise ResultExists(f"another dlcc (pid {marker['pid']}) is writing {out / name}; "
                                   "wait for it or choose another name")
        elif marker.get("complete") and not (out / name).exists():
            os.rename(path, out / name)
        else:
            shutil.rmtree(path, ignore_errors=True)
    for path in _work_folders(out, name, "old"):
        saved = path / "result"
        if saved.is_dir() and _marker(saved) is not None and not (out / name).exists():
            os.rename(saved, out / name)
        if _marker(path / "result") is not None or not any(path.iterdir()):
            shutil.rmtree(path, ignore_errors=True)


def _alive(pid) -> bool:
    """A live process with this pid that is a dlcc (Python) process, as far as /proc tells."""
    if not isinstance(pid, int) or pid <= 0 or pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    cmdline = Path(f"/proc/{pid}/cmdline")
    if cmdline.exists():  # Linux: a reused pid of another program is not a writer
        try:
            return b"dlcc" in cmdline.read_bytes() or b"python" in cmdline.read_bytes()
        except OSError:
            return True
    return True


def write_text(path: Path, text: str) -> Path:
    """Write a file whole or not at all (a temporary file renamed over it)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # as open() would make it, not mkstemp's 0600
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def replace_folder(folder: Path, fill) -> Path:
    """Rebuild ``folder`` (e.g. figures/) whole: ``fill(work)`` writes into a new folder, which
    then takes the old one's place."""
    folder = Path(folder)
    for kind in ("tmp", "old"):  # left by a killed redraw
        for stale in _work_folders(folder.parent, folder.name, kind):
            shutil.rmtree(stale, ignore_errors=True)
    work = Path(tempfile.mkdtemp(prefix=f".{folder.name}.tmp-", dir=folder.parent))
    try:
        fill(work)
        if folder.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{folder.name}.old-", dir=folder.parent))
            os.rename(folder, old / folder.name)
            os.rename(work, folder)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.rename(work, folder)
    finally:
        if work.exists():
            shutil.rmtree(work, ignore_errors=True)
    return folder


# ================================================================================ run folders


def write_robot(folder: Path, robot) -> None:
    """``robot.urdf`` and ``robot.json``: enough to rebuild ``robot`` without its payload."""
    text = robot.urdf
    (folder / "robot.urdf").write_text(text)
    record = {
        "urdf": "robot.urdf", "urdf_sha256": hashlib.sha256(text.encode()).hexdigest(),
        "payload_frame": robot.payload_frame,
        "package_dirs": [str(Path(d).resolve()) for d in robot.source["package_dirs"]],
        "joint_limits": robot.source["joint_limits"], "prescribed": list(robot.prescribed),
        "motors": robot.motors.as_dict(), "source": robot.source,
    }
    (folder / "robot.json").write_text(dumps(record))


def _own_fields(motors: dict) -> dict:
    """Each saved motor without the fields of other envelope kinds (earlier results kept the
    URDF's effort and velocity beside a DC line's data, which loading now refuses)."""
    from ..model.motors import ENVELOPE_OF

    return {joint: {k: v for k, v in spec.items()
                    if k not in ENVELOPE_OF or spec.get("envelope", "box") in ENVELOPE_OF[k]}
            if isinstance(spec, dict) else spec for joint, spec in motors.items()}


def read_robot(folder: Path):
    """The robot of a result folder (no payload), after checking its URDF's sha256."""
    from ..model.robot import load_robot

    folder = Path(folder)
    try:
        record = json.loads((folder / "robot.json").read_text())
        text = (folder / check_name(record["urdf"], "robot.json urdf")).read_text()
        keys = ("urdf_sha256", "payload_frame", "package_dirs", "motors", "prescribed",
                "joint_limits")
        missing = [k for k in keys if k not in record]
        if missing:
            raise KeyError(missing[0])
    except (OSError, ValueError, KeyError, TypeError, OutputError) as exc:
        raise ResultFolderError(f"{folder}: cannot read its robot ({exc!r}); rerun the case") \
            from None
    if hashlib.sha256(text.encode()).hexdigest() != record["urdf_sha256"]:
        raise ResultFolderError(f"{folder / record['urdf']} changed since the result was written "
                                "(sha256 differs); rerun the case")
    return load_robot(text, payload_frame=record["payload_frame"],
                      package_dirs=record["package_dirs"], motors=_own_fields(record["motors"]),
                      prescribed=tuple(record["prescribed"]),
                      joint_limits={k: tuple(v) for k, v in record["joint_limits"].items()})


def write_desired(folder: Path, desired) -> Path:
    """``desired.npz``: the desired motion (t, q, v, a) the figures draw against."""
    path = Path(folder) / "desired.npz"
    np.savez(path, t=desired.t, q=desired.q, v=desired.v, a=desired.a)
    return path


def read_desired(folder: Path):
    """The desired motion of a result folder (t, q, v, a), or None when it holds none."""
    path = Path(folder) / "desired.npz"
    if not path.is_file():
        return None
    try:
        with np.load(path) as z:
            return SimpleNamespace(**{k: z[k] for k in ("t", "q", "v", "a")})
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None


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
    from ..capacity.dlcc import DLCCResult
    from ..model.robot import Payload
    from ..sim.simulate import SimResult

    folder = Path(folder)
    marker = _marker(folder)
    if marker is None and not writing:
        table = next((f for f in ("chart.json", "pareto.json") if (folder / f).exists()), None)
        if table:
            raise ResultFolderError(f"{folder} holds a study table ({table}, results.csv and its "
                                    f"figure), not one DLCC result: {READ_BY}")
        raise ResultFolderError(f"{folder} is not a result folder written by dlcc (no {MARKER}); "
                                "give a folder written by `dlcc run` or `dlcc paper`")
    if not writing and marker.get("kind") in ("robust", "size"):
        raise ResultFolderError(f"{folder} is a `dlcc {marker['kind']}` result "
                                f"({marker['kind']}.json), not one DLCC result: {READ_BY}")
    if not writing:
        if not marker.get("complete"):
            raise ResultFolderError(f"{folder} is an unfinished result (its write was "
                                    "interrupted); rerun the case")
        if marker.get("version") != VERSION:
            raise ResultFolderError(f"{folder} was written in result format "
                                    f"{marker.get('version')}; this dlcc_pin reads format "
                                    f"{VERSION}: rerun the case")
        if marker.get("kind") == "collection":
            primary = marker.get("primary")
            if not isinstance(primary, str) or not NAME.fullmatch(primary) or not (
                    folder / primary).is_dir():
                raise ResultFolderError(f"{folder}: its marker names no result folder inside it "
                                        f"(primary = {primary!r}); rerun the case")
            return read(folder / primary)
    record = DLCCResult.load(folder / "dlcc.json")
    robot = read_robot(folder)
    run = None
    if record.dlcc > 0 and not (folder / "run.npz").exists():
        raise ResultFolderError(f"{folder}: run.npz is missing (the record says "
                                f"{record.dlcc:.3f} kg); rerun the case")
    if (folder / "run.npz").exists():
        try:
            run = SimResult.load(folder / "run")
        except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile) as exc:
            raise ResultFolderError(f"{folder}: cannot read run.npz ({exc!r}); rerun the case") \
                from None
        payload = run.info.get("provenance", {}).get("payload")
        if payload:
            robot = robot.with_payload(Payload(**{**payload, "com": tuple(payload["com"])}))
    return Saved(folder, robot, record, run, record.case["delta_m"])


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

