"""Running a study: every grid point missing from its table, on a pool (:mod:`dlcc_pin.parallel`).

A rerun computes only what is missing: rows that failed are retried unless ``keep_failed``; a
rerun with other axes is refused (the columns would not match); a changed base case changes the
keys, so its points are recomputed.

Rows do not depend on the order points finish in, so a resumed study reproduces the rows of an
uninterrupted one. With ``reuse`` the grid runs in two waves on a checkerboard: a second-wave
point starts its search from the DLCC of a first-wave neighbour (one step along one axis) when
that neighbour was bound by a constraint the open-loop bounds cannot see (tracking, orientation,
stability), where a search from the open-loop bound alone would spend runs walking down to it;
elsewhere each search starts from its own open-loop bound, which is the better start.

Execution goes through a :class:`parallel.Pool`: in-process (``workers=1``), local processes
(default, all cores, never more than the points; they exit if this process dies), or a Dask
cluster (``scheduler="tcp://..."``; needs the ``distributed`` extra). At most a few points per
worker are in flight; results are taken as they finish. A point whose local worker process died
(killed, out of memory, a crash in a library) runs again alone, and is an error row if its
worker dies again; on Dask, the scheduler retries a point whose worker died, and points lost
with a scheduler connection are submitted again once the client reconnects. Paths sent to
workers are absolute.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..capacity.search import search
from ..errors import DlccError
from ..parallel import Pool, executor, failure
from ..progress import SILENT, Progress
from . import case_build
from .spec import CaseSpec
from .study import GridPoint, Status, Study, prepare
from .study_table import Table, check_study_work, error_row

OPEN_LOOP_BLIND = ("tracking", "orientation", "stability")  # no open-loop bound sees these


def run_point(spec: CaseSpec, start: float | None = None, weights=None) -> dict:
    """DLCC of one case; never raises (the row's status says what went wrong).

    ``start``: the payload to try first (kg; the study's hint from neighbours); ``weights``:
    (Q, R) to use instead of Bryson's rule for this point.
    """
    began = time.perf_counter()
    try:
        # not spec.build(), which keeps the case: a study's points live as long as it runs
        cf = case_build.build(spec.data, spec.folder, spec.source)
        case = cf.case
        if weights is not None:
            Q, R = (np.asarray(w, float) for w in weights)
            case = replace(case, controller=replace(case.controller, Q=Q, R=R))
        result = search(case, cf.tol, cf.max_mass, cf.search.max_simulations, start=start)
        row = result.row() | {"status": Status.OK.text()}
    except DlccError as exc:
        row = error_row(Status.ERROR.text(str(exc)))
    except Exception as exc:  # a bug must not end a study: the row names it
        row = error_row(Status.ERROR.text(f"internal {type(exc).__name__}: {exc}"))
    row["wall_s"] = time.perf_counter() - began
    return row


def run_study(study: Study, folder: str | Path, pool: Pool | None = None,
              keep_failed: bool = False, progress: Progress = SILENT, reuse: bool = True,
              compute: Callable = run_point, long: bool = False) -> list[dict]:
    """Compute every grid point missing from the table in ``folder``, writing rows as they
    finish (``progress``: a work event per point, labelled with the study's name). Returns the
    rows of the grid, in grid order (flat, as in results.csv).

    With ``reuse`` the second wave of a checkerboard starts its searches from first-wave
    neighbours where the open-loop bounds cannot aim (module docstring); a worker keeps the
    motions and open-loop terms its points share either way. ``compute(spec, start, weights)``:
    the row of one point (default :func:`run_point`); ``long``: the work past the study's
    budget is meant (:func:`study_table.check_study_work`).
    """
    points = prepare(study)
    labels = {a: study.label(a) for a in study.axes}
    weights = study.weights()
    own = pool is None
    with Table(folder, list(study.axes)) as table:
        todo = _missing(points, table, keep_failed)
        check_study_work([p.spec.data for p in todo], study.what, long)
        waves = [todo] if not reuse else [[p for p in todo if sum(p.index) % 2 == w]
                                          for w in (0, 1)]
        by_index = {p.index: p for p in points}
        pool = pool or executor()
        try:
            done = len(points) - len(todo)
            progress.work(study.name, done, len(points))
            for n, wave in enumerate(waves):
                calls = [(p, (p.spec, _hint(p, by_index, table) if n else None, weights))
                         for p in wave]  # a list: the pool starts no more than it needs
                for p, outcome in pool.stream(compute, calls):
                    row = outcome if isinstance(outcome, dict) else error_row(failure(outcome))
                    table.add(p.key, p.point, row)
                    table.checkpoint(points, labels)
                    done += 1
                    progress.work(study.name, done, len(points))
        except BaseException:
            if own:
                pool.close(cancel=True)
            raise
        else:
            if own:
                pool.close()
        finally:
            table.write_csv(points, labels)
        return [table.flat(p.key, p.point) for p in points]


def _missing(points: list[GridPoint], table: Table, keep_failed: bool) -> list[GridPoint]:
    """The points to compute: those without a row (or with a failed one, unless
    ``keep_failed``), each key once."""
    seen, out = set(), []
    for p in points:
        if p.key not in seen and not table.done(p.key, keep_failed):
            out.append(p)
        seen.add(p.key)
    return out


def _hint(p: GridPoint, by_index: dict, table: Table) -> float | None:
    """A second-wave point's first payload to try: its first-wave neighbours' DLCCs
    interpolated (the mean of the two along each axis that has both, averaged over those axes)
    when a constraint without an open-loop bound bound each neighbour; None otherwise (its own
    open-loop bound is the better start)."""
    estimates = []
    for axis in range(len(p.index)):
        pair = []
        for step in (-1, 1):
            index = p.index[:axis] + (p.index[axis] + step,) + p.index[axis + 1:]
            other = by_index.get(index)
            row = table.ok(other.key) if other is not None else None
            if row is None:
                continue
            if row.get("binding") not in OPEN_LOOP_BLIND or not (
                    isinstance(row.get("dlcc_kg"), float) and row["dlcc_kg"] > 0):
                return None
            pair.append(row["dlcc_kg"])
        if len(pair) == 2:
            estimates.append((pair[0] + pair[1]) / 2)
    return sum(estimates) / len(estimates) if estimates else None
