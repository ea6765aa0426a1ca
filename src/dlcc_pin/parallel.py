"""Calls run in parallel: in this process, on local worker processes, on a Dask cluster, or on
forked workers that inherit what the caller holds (the paper's cases, solved once).

How many processes start is decided here, once: what is asked (default: one per core this
process may run on, ``os.sched_getaffinity``), never more than those cores (more asked is said,
as a warning) and never more than the calls at hand need. Processes start as the work needs
them, not all up front; each one exits when the process that started it is gone (killed, or
ended by SIGTERM), so no worker outlives its study.

Nothing here knows of robots: a call is a function and its arguments, its result whatever it
returns.
"""

from __future__ import annotations

import itertools
import multiprocessing
import os
import pickle
import queue as queues
import threading
import time
import warnings
from collections import Counter, deque
from collections.abc import Callable, Iterable, Iterator, Sized
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from concurrent.futures.process import BrokenProcessPool, ProcessPoolExecutor

from .errors import DlccError

SCHEDULER_TIMEOUT = 10.0  # s
MAX_DEATHS = 2  # a call whose local worker died this many times is given up
MAX_LOSSES = 3  # a call lost with its Dask scheduler this many times is given up
DIED = "the worker process computing it died {} times (killed, out of memory, or a crash in a library)"
LOST = "it was lost {} times with the connection to the Dask scheduler"
DASK_WIDTH = 64  # tasks kept in flight on a Dask cluster, at least (results come in batches)


class WorkerLost(DlccError):
    """A call whose worker died (or whose scheduler was lost) every time it ran."""


def cores() -> int:
    """The cores this process may run on (its CPU affinity; all of the machine's without one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def worker_count(asked: int | None, what: str = "worker processes") -> int:
    """The most processes to start: ``asked`` (None: one per core), at most :func:`cores`;
    asking for more is said (a warning naming both numbers)."""
    if asked is not None and asked < 1:
        raise DlccError(f"workers must be >= 1, got {asked}")
    have = cores()
    if asked is not None and asked > have:
        warnings.warn(f"{asked} {what} asked, but this process may run on {have} cores: at most "
                      f"{have} start (more would only share them)", stacklevel=3)
    return min(asked or have, have)


def failure(exc: BaseException) -> str:
    """The status of a call that did not return its result: its worker lost
    (:class:`WorkerLost`), or an error the executor raised (Dask: ``KilledWorker``)."""
    text = str(exc) if isinstance(exc, WorkerLost) else f"{type(exc).__name__}: {exc}"
    return f"error: {text}".replace("\n", " ")


class SerialExecutor(Executor):
    """Runs each task in this process when it is submitted."""

    def submit(self, fn, /, *args, **kwargs):
        future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # handed to the caller through the future
            future.set_exception(exc)
        return future


class Pool:
    """An Executor and the number of tasks worth keeping in flight (:meth:`stream`)."""

    def __init__(self, executor: Executor | None, width: int):
        self.executor, self.width = executor, width
        self.generation = 0  # executors replaced so far

    def stream(self, fn, calls: Iterable[tuple[object, tuple]]) -> Iterator[tuple[object, object]]:
        """Run ``fn(*args)`` for each ``(tag, args)`` of ``calls``, at most :attr:`width` at a
        time, and yield ``(tag, result)`` as each finishes (``calls`` is read as room frees up;
        a list says how many there are, so that no more processes start than it needs).

        A call whose worker process died is run again, alone (so that a call that kills its
        worker is told apart from those that ran beside it); when it dies again, or raises, its
        result is the exception (:class:`WorkerLost`).
        """
        self._start(len(calls) if isinstance(calls, Sized) else None)
        queue, alone = iter(calls), deque()  # alone: in flight when a worker died
        pending: dict[Future, tuple] = {}
        deaths = Counter()
        while True:
            if alone and not pending:
                self._submit(pending, fn, alone.popleft())
            while not alone and not any(deaths[t] for t, _, _ in pending.values()) and len(
                    pending) < self.width and (item := next(queue, None)) is not None:
                self._submit(pending, fn, item)
            if not pending:
                return
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                tag, args, generation = pending.pop(future)
                try:
                    result = future.result()
                except BrokenProcessPool:
                    if generation == self.generation:
                        self._replace()
                    result = _again(deaths, (tag, args), alone, MAX_DEATHS, DIED)
                    if result is None:
                        continue
                except Exception as exc:
                    result = exc
                yield tag, result

    def _start(self, calls: int | None) -> None:
        """Make ready for ``calls`` calls (None: not known); this pool's executor is."""

    def _submit(self, pending: dict, fn, item: tuple) -> None:
        tag, args = item
        pending[self.executor.submit(fn, *args)] = (tag, args, self.generation)

    def _replace(self) -> None:
        raise DlccError("the executor's workers died and it cannot be restarted")

    def close(self, cancel: bool = False) -> None:
        """Shut the executor down (``cancel``: drop the queued tasks, do not wait for them)."""
        if self.executor is not None:
            self.executor.shutdown(wait=not cancel, cancel_futures=cancel)

    def __enter__(self) -> Pool:
        return self

    def __exit__(self, kind, exc, tb) -> None:
        self.close(cancel=kind is not None)


class Processes(Pool):
    """Local worker processes, at most ``count``: as many start as the first calls need (a
    later, longer stream of calls starts more, up to ``count``), two tasks in flight each. A
    worker exits when this process is gone; an executor whose workers died is replaced."""

    def __init__(self, count: int):
        super().__init__(None, 2 * count)
        self.count, self.started = count, 0

    def _start(self, calls: int | None) -> None:
        need = self.count if calls is None else min(self.count, calls)
        if need > self.started:  # between streams: nothing is in flight
            self.close()
            self.executor, self.started = self._processes(need), need

    def _processes(self, count: int) -> Executor:
        return ProcessPoolExecutor(max_workers=count, initializer=_watch_parent,
                                   initargs=(os.getpid(),))

    def _replace(self) -> None:
        """A fresh executor in place of one whose worker processes died."""
        self.executor.shutdown(wait=False, cancel_futures=True)
        self.executor, self.generation = self._processes(self.started), self.generation + 1


class DaskPool(Pool):
    """A Dask cluster through its client: tasks submitted in batches, results taken in batches
    as they finish. A worker that dies is the scheduler's to replace (its tasks rerun; after the
    scheduler's allowed failures the result is ``KilledWorker``); tasks lost with the scheduler
    connection are submitted again once the client reconnects."""

    def __init__(self, client):
        super().__init__(None, _dask_width(client))
        self.client = client

    def stream(self, fn, calls):
        from distributed import as_completed

        queue, again = iter(calls), deque()  # again: lost with the scheduler
        pending: dict = {}  # future: (tag, args)
        losses = Counter()
        finished = as_completed(with_results=True, raise_errors=False)
        refreshed = time.monotonic()
        while True:
            if len(pending) <= self.width // 2:  # room for a batch
                batch = [again.popleft() for _ in range(min(len(again), self.width))]
                batch += itertools.islice(queue, self.width - len(pending) - len(batch))
                if batch:
                    futures = self.client.map(fn, *zip(*(args for _, args in batch)),
                                              pure=False)
                    pending.update(zip(futures, batch))
                    finished.update(futures)
            if not pending:
                return
            for future, result in finished.next_batch(block=True):
                tag, args = pending.pop(future)
                if future.status not in ("finished", "error"):  # cancelled with the connection
                    self._check_client()
                    result = _again(losses, (tag, args), again, MAX_LOSSES, LOST)
                    if result is None:
                        continue
                elif future.status == "error":
                    result = result[1]  # (type, exception, traceback)
                future.release()
                yield tag, result
            if time.monotonic() - refreshed > 5.0:
                self.width, refreshed = _dask_width(self.client, self.width), time.monotonic()

    def _check_client(self) -> None:
        if self.client.status in ("closing", "closed"):
            raise DlccError(f"lost the Dask scheduler at {self.client.scheduler.address} and it "
                            f"did not come back within {SCHEDULER_TIMEOUT:g} s; rerun the "
                            "study to resume it (the finished rows are kept)")

    def close(self, cancel: bool = False) -> None:
        self.client.close()  # its tasks end with it


def _again(count: Counter, item: tuple, queue: deque, limit: int, what: str) -> WorkerLost | None:
    """Count a call lost with its worker: queue it again below ``limit`` tries, else the
    WorkerLost that is its result (``what``: the message, formatted with the count)."""
    count[item[0]] += 1
    if count[item[0]] < limit:
        queue.append(item)
        return None
    return WorkerLost(what.format(count[item[0]]))


def executor(workers: int | None = None, scheduler: str | None = None) -> Pool:
    """In-process for 1 worker, a Dask cluster for a scheduler address, else local processes
    (:func:`worker_count` of them at most, started as the calls need them; on one core, one
    process, so that a call that kills it does not end the caller)."""
    if scheduler:
        return _dask(scheduler)
    count = worker_count(workers)
    return Pool(SerialExecutor(), 1) if workers == 1 else Processes(count)


def _dask(scheduler: str) -> DaskPool:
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
                        "`scheduler`") from None
    return DaskPool(client)


def _dask_width(client, width: int = DASK_WIDTH) -> int:
    """Tasks worth keeping in flight on a Dask cluster: two per worker thread, at least
    DASK_WIDTH (``width`` while the scheduler does not answer)."""
    if client.status != "running":
        return width
    try:
        return max(DASK_WIDTH, 2 * sum(client.nthreads().values()))
    except OSError:  # the connection went meanwhile
        return width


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


# ============================================================ forked workers sharing a context


def can_fork() -> bool:
    """Whether worker processes can be forked here (they inherit this process's memory)."""
    return "fork" in multiprocessing.get_all_start_methods()


class Forked:
    """Up to ``count`` forked worker processes that inherit ``shared`` (whatever the caller
    built: nothing of it is sent); :meth:`submit` ``(fn, *args)`` runs ``fn(shared, *args)`` on
    one (``fn`` and ``args`` are sent by pickle, so ``fn`` is a module's function), the result
    coming back pickled. A worker is forked when a task finds none free, up to ``count``; with
    ``count`` 1, or where there is no fork, each task runs here when it is submitted. Use as a
    context manager: leaving it on an error (or SIGTERM) ends the workers at once."""

    def __init__(self, count: int, shared):
        self.shared, self.count = shared, count
        if not can_fork():
            self.count = 1
        self.workers: list = []
        self.results: dict[int, tuple] = {}
        self.waiting = 0  # tasks submitted, their results not yet taken off the queue
        self.ids = itertools.count()
        if self.count > 1:
            context = multiprocessing.get_context("fork")
            self.tasks, self.done = context.Queue(), context.Queue()  # put never waits
            self.context = context

    def submit(self, fn: Callable, *args) -> Task:
        if self.count < 2:
            return Task(self, None, (True, fn(self.shared, *args)))
        n = next(self.ids)
        self.waiting += 1
        if len(self.workers) < min(self.count, self.waiting):
            worker = self.context.Process(target=_serve, args=(self.shared, self.tasks, self.done,
                                                               os.getpid()))
            worker.start()
            self.workers.append(worker)
        self.tasks.put((n, fn, args))
        return Task(self, n)

    def _result(self, n: int) -> tuple:
        """(ok, value) of task ``n``, waiting for it (a worker that died is a WorkerLost)."""
        while n not in self.results:
            try:
                m, ok, value = self.done.get(timeout=1.0)
            except queues.Empty:
                dead = [w for w in self.workers if w.exitcode is not None]
                if dead:
                    raise WorkerLost(f"a worker process died (exit code {dead[0].exitcode}: "
                                     "killed, out of memory, or a crash in a library)") from None
                continue
            self.waiting -= 1
            self.results[m] = (ok, value)
        return self.results.pop(n)

    def __enter__(self) -> Forked:
        return self

    def __exit__(self, kind, exc, tb) -> None:
        for worker in self.workers:
            if kind is None:
                self.tasks.put(None)  # one stop for each
            else:
                worker.terminate()
        for worker in self.workers:
            worker.join(None if kind is None else 10.0)
            if worker.exitcode is None:  # deaf to SIGTERM
                worker.kill()
                worker.join()


class Task:
    """A task of :class:`Forked`: :meth:`get` its result (or raise its error)."""

    def __init__(self, pool: Forked, n: int | None, outcome: tuple | None = None):
        self.pool, self.n, self.outcome = pool, n, outcome

    def get(self):
        if self.outcome is None:
            self.outcome = self.pool._result(self.n)
        ok, value = self.outcome
        if not ok:
            raise value
        return value


def _serve(shared, tasks, done, parent: int) -> None:
    """A forked worker: run tasks until told to stop; errors are sent back as results (its
    results are flushed as it returns, by multiprocessing's exit)."""
    _watch_parent(parent)
    while (task := tasks.get()) is not None:
        n, fn, args = task
        try:
            outcome = (True, fn(shared, *args))
        except Exception as exc:
            outcome = (False, exc)
        try:
            pickle.dumps(outcome)
        except Exception as exc:  # a result that does not pickle: said as an error
            outcome = (False, DlccError(f"{type(exc).__name__}: {exc}"))
        done.put((n, *outcome))
