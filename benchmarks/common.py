"""Shared helpers of the benchmark scripts: timing, machine description, JSON output."""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"


def interleaved_times(fns: dict, items, repeat: int = 7) -> dict:
    """Per name, the best over ``repeat`` passes of the mean time (s) of fn(item) over ``items``.

    The passes take turns between the functions, so that a burst of load on this shared machine
    hits all of them alike, and the best pass is the one least disturbed.
    """
    best = dict.fromkeys(fns, np.inf)
    for _ in range(repeat):
        for name, fn in fns.items():
            start = time.perf_counter()
            for item in items:
                fn(item)
            best[name] = min(best[name], (time.perf_counter() - start) / len(items))
    return best


def machine() -> dict:
    import pinocchio
    import scipy

    return {"python": platform.python_version(), "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(), "cores": os.cpu_count(),
            "numpy": np.__version__, "scipy": scipy.__version__, "pinocchio": pinocchio.__version__,
            "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS", "OpenBLAS default")}


def write(name: str, payload: dict) -> Path:
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps({"machine": machine(), **payload}, indent=2, default=float))
    return path


def table(rows: list[dict], columns: list[str]) -> str:
    widths = [max(len(c), *(len(f"{r[c]:.4g}" if isinstance(r[c], float) else str(r[c]))
                            for r in rows)) for c in columns]
    lines = ["  ".join(c.ljust(w) for c, w in zip(columns, widths))]
    for r in rows:
        cells = [f"{r[c]:.4g}" if isinstance(r[c], float) else str(r[c]) for c in columns]
        lines.append("  ".join(v.ljust(w) for v, w in zip(cells, widths)))
    return "\n".join(lines)
