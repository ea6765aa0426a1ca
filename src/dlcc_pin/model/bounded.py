"""A function run in a forked child process with bounds on its CPU time, its memory and its wall
time: for the code a robot description brings with it (a xacro's expressions, ``10**10**10``),
which this process cannot stop once it runs. The child starts in a few milliseconds (a fork, no
imports) and hands its value back as JSON (never a pickle)."""

from __future__ import annotations

import json
import os
import resource
import select
import signal
import time
from collections.abc import Callable


class Unfinished(Exception):
    """The child went past a bound (the message says which) or failed (its error's text)."""


def run(work: Callable[[], object], cpu_seconds: float, memory_bytes: int,
        wall_seconds: float) -> object:
    """``work()`` (a JSON value) computed in a forked child that may use ``cpu_seconds`` of CPU
    time, ``memory_bytes`` of address space more than this process has and ``wall_seconds`` of
    wall time; raises Unfinished naming the bound it went past, or the error it raised."""
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: never returns
        os.close(read)
        _child(work, write, cpu_seconds, memory_bytes)
    os.close(write)
    data = None
    try:
        data = _read(read, time.monotonic() + wall_seconds)
    finally:
        os.close(read)
        status = _reap(pid, kill=data is None)
    if data is None:
        raise Unfinished(f"it ran past {wall_seconds:g} s of wall time")
    try:
        kind, value = json.loads(data)
    except ValueError:
        raise Unfinished(_stopped(status, cpu_seconds)) from None
    if kind == "error":
        raise Unfinished(value)
    return value


def _stopped(status: int, cpu_seconds: float) -> str:
    """Why a child that gave no answer stopped."""
    signum = os.WTERMSIG(status) if os.WIFSIGNALED(status) else None
    if signum == signal.SIGXCPU:
        return f"it ran past {cpu_seconds:g} s of CPU time"
    if signum == signal.SIGKILL:
        return f"it was killed (past {cpu_seconds:g} s of CPU time, or out of memory)"
    what = f"signal {signum}" if signum else f"exit {os.WEXITSTATUS(status)}"
    return f"it stopped without an answer ({what})"


def _child(work, write: int, cpu_seconds: float, memory_bytes: int):
    code = 1
    try:
        signal.signal(signal.SIGINT, signal.SIG_DFL)  # the parent handles Ctrl-C and kills it
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        cpu = max(1, round(cpu_seconds))
        resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 1))  # SIGXCPU, then SIGKILL
        held = _address_space()
        if held is not None:
            resource.setrlimit(resource.RLIMIT_AS, (held + memory_bytes, resource.RLIM_INFINITY))
        try:
            answer = ["ok", work()]
        except MemoryError:
            answer = ["error", f"it needed more than {memory_bytes / 2**30:g} GiB of memory"]
        except Exception as exc:  # handed back as text
            answer = ["error", f"{type(exc).__name__}: {exc}"]
        data = json.dumps(answer).encode()
        view = memoryview(data)
        while view:
            view = view[os.write(write, view):]
        code = 0
    finally:
        os._exit(code)


def _address_space() -> int | None:
    """This process's address space (bytes), or None where /proc does not say."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return None


def _read(fd: int, deadline: float) -> bytes | None:
    """All the child writes to ``fd`` until it closes it, or None past ``deadline``."""
    chunks = []
    while True:
        left = deadline - time.monotonic()
        if left <= 0 or not select.select([fd], [], [], left)[0]:
            return None
        chunk = os.read(fd, 1 << 20)
        if not chunk:
            return b"".join(chunks)
        chunks.append(chunk)


def _reap(pid: int, kill: bool) -> int:
    """The child's wait status (killed first when ``kill``: it has not answered)."""
    if kill:
        os.kill(pid, signal.SIGKILL)
    return os.waitpid(pid, 0)[1]
