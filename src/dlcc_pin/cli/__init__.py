"""The ``dlcc`` command: each subcommand parses, calls one job, prints, and sets the exit code;
the only layer that names flags (:mod:`.parser`: the flags, shared option groups and each
subcommand's parameter -> flag table; :mod:`.values`: flag text into values;
:mod:`.commands`: one handler per subcommand; :mod:`.progress`: progress on stderr).

Exit codes: 0 done; 2 bad input (one line on stderr naming the problem and the fix; ``--debug``
shows the traceback and the library's log); 3 the output folder exists (or is not this tool's
to replace); 4 ``dlcc init`` wrote a case to fill in (the robot lacks motor or inertia data).
SIGTERM ends a run like Ctrl-C: the work folder of an unfinished result is removed.
stdout and stderr never end a command (:class:`Guarded`): a summary lost to a full or closed
stdout makes a finished command's exit code 2, after its result is written whole.
"""

from __future__ import annotations

import logging
import os
import re
import signal
import sys
import warnings

from ..errors import DlccError, ResultExists
from ..threads import limit_blas
from .commands import EXIT_EXISTS, EXIT_INPUT, EXIT_INTERRUPTED
from .parser import build
from .progress import HEARTBEAT


def main(argv: list[str] | None = None) -> int:
    limit_blas()  # numpy is not loaded yet: the commands import it
    streams = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = Guarded(sys.stdout), Guarded(sys.stderr)
    backend = os.environ.get("MPLBACKEND")
    os.environ["MPLBACKEND"] = "Agg"  # every figure is drawn off screen: a bad value is moot
    try:
        code = _main(argv)
    finally:
        sys.stdout.flush()
        lost = getattr(sys.stdout, "lost", "")
        sys.stdout, sys.stderr = streams
        if backend is None:
            os.environ.pop("MPLBACKEND", None)
        else:
            os.environ["MPLBACKEND"] = backend
    if lost and code == 0:  # what finished is written; only its report on stdout is lost
        print(f"dlcc: stdout: {lost}; what the command wrote is whole, only its report on "
              "stdout is lost", file=Guarded(sys.stderr))
        return EXIT_INPUT
    return code


class Guarded:
    """A text stream whose writes never raise: a closed or missing stream (``2>&-``), a full
    disk (``>/dev/full``) or a broken pipe loses only the text (``lost`` says why), and a
    string that is not text (a lone surrogate) is written with backslash escapes."""

    def __init__(self, stream):
        self.stream, self.lost = stream, ""

    def write(self, text: str) -> int:
        if self.stream is None:
            return len(text)
        try:
            try:
                return self.stream.write(text)
            except UnicodeEncodeError:
                return self.stream.write(text.encode("utf-8", "backslashreplace").decode())
        except (OSError, ValueError) as exc:  # ValueError: the stream is closed
            self.lost = self.lost or (getattr(exc, "strerror", None) or str(exc))
            return len(text)

    def flush(self) -> None:
        try:
            if self.stream is not None:
                self.stream.flush()
        except (OSError, ValueError) as exc:
            self.lost = self.lost or (getattr(exc, "strerror", None) or str(exc))

    def isatty(self) -> bool:
        try:
            return self.stream is not None and self.stream.isatty()
        except (OSError, ValueError):
            return False

    def __getattr__(self, name):  # fileno, encoding, ...: the stream's own
        if self.stream is None:
            raise AttributeError(name)
        return getattr(self.stream, name)


def _main(argv: list[str] | None) -> int:
    args = build().parse_args(argv)
    shown = _log_to_stderr() if args.debug else None
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        HEARTBEAT.start()
        with warnings.catch_warnings():
            warnings.showwarning = _warning
            warnings.simplefilter("default")  # a warning is a line for the user, whatever the
            warnings.simplefilter("ignore", RuntimeWarning)  # caller's filters; numpy's overflow
            # notes on bad input are not
            return args.func(args)
    except ResultExists as exc:
        return _fail(args, exc, EXIT_EXISTS)
    except DlccError as exc:
        return _fail(args, exc, EXIT_INPUT)
    except OSError as exc:  # the file system said no: name the path
        where = f"{exc.filename}: " if exc.filename else ""
        return _fail(args, exc, EXIT_INPUT, f"{where}{exc.strerror or exc}")
    except KeyboardInterrupt:
        print("dlcc: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        HEARTBEAT.stop()
        signal.signal(signal.SIGTERM, previous)
        if shown is not None:
            logging.getLogger("dlcc_pin").removeHandler(shown)


def _log_to_stderr() -> logging.Handler:
    """--debug: the library's log (``dlcc_pin.*`` loggers, DEBUG and up) on stderr while the
    command runs; returns the handler (removed at the end)."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("dlcc: %(name)s: %(message)s"))
    log = logging.getLogger("dlcc_pin")
    log.addHandler(handler)
    log.setLevel(logging.DEBUG)
    return handler


def _warning(message, category, filename, lineno, file=None, line=None):
    """A warning as one line: what was kept or ignored, and where."""
    print(f"dlcc: warning: {message}", file=sys.stderr)


def _terminate(signum, frame):
    raise SystemExit(128 + signum)  # unwinds like an error: unfinished results are removed


def _fail(args, exc: BaseException, code: int, text: str | None = None) -> int:
    if args.debug:
        raise exc
    text = " ".join((text or str(exc)).split("\n")) or type(exc).__name__
    print(f"dlcc: {flagged(users_paths(text), args.flags)}", file=sys.stderr)
    return code


WORK_FOLDER = re.compile(r"\.([^/\s]+?)\.(?:tmp|old)-[A-Za-z0-9_]{8}(?=/|\s|$|[:;,)'\"])")


def users_paths(text: str) -> str:
    """``text`` with each hidden work folder (``out/.name.tmp-abcd1234``, :mod:`atomic`) named as
    the folder it becomes (``out/name``): the user never sees a work file's name."""
    return WORK_FOLDER.sub(r"\1", text)


def flagged(text: str, flags: dict) -> str:
    """A library message with each `parameter` it names (in backquotes) as the flag that gives
    it (``flags``: the subcommand's parameter -> flag table)."""
    return re.sub(r"`(\w+)`", lambda m: flags.get(m.group(1), m.group(0)), text)
