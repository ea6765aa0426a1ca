"""One BLAS thread per process, unless the environment says otherwise.

Every matrix here is small (12 x 12 states, 18 x 18 exponentials, a 78 x 78 Lyapunov inverse),
where a second BLAS thread saves nothing and, on a busy machine, waits for a core; the parallel
work is processes (:mod:`parallel`). Two 6R simulations in two processes on a 2-core machine
took about twice as long with numpy's and scipy's OpenBLAS at their default two threads each
as with one (benchmarks/threads.py: 14.4 s against 7.7 s, means of 3 on a shared machine).
OpenBLAS reads its setting when it loads: ``dlcc`` sets it before numpy loads; a Python program
that imports numpy first sets ``OPENBLAS_NUM_THREADS=1`` itself.
"""

from __future__ import annotations

import os

THREADS = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def limit_blas() -> None:
    """One BLAS thread in this process and those it starts, where the environment sets none
    (a given ``OPENBLAS_NUM_THREADS`` or ``MKL_NUM_THREADS`` is kept). Call before numpy loads."""
    for name in THREADS:
        os.environ.setdefault(name, "1")
