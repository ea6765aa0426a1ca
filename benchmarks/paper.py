"""`dlcc paper all` (the README's first command) on one process and on the default workers, in one run.

Usage: python benchmarks/paper.py   (writes benchmarks/results/paper.json)

Each run is `dlcc paper all --out TMP --force` in a fresh interpreter: its wall time, the CPU time
of it and its worker processes, and the DLCCs it wrote (the paper-faithful ones, whose fit is
checked against the paper's 1.0 and 6.1 kg, and every member's). The reference "one process" is
`--workers 1`: every search in turn, as before issue 29 (less its warm starts: each search now
starts at the DLCC the weight fit expects there).
Target (issue 29): the default run <= 60 s wall on this 2-core machine, its DLCCs within the
search tolerance of the one-process run's.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import table, write

TARGET_S = 60.0
MODES = {"one process (--workers 1)": ["--workers", "1"], "default (2 workers)": []}


def dlccs(folder: Path) -> dict:
    """{case/member: DLCC (kg)} of a `dlcc paper all` output folder."""
    out = {}
    for case in ("sixr", "mobile"):
        summary = json.loads((folder / case / "summary.json").read_text())
        for member, r in summary["results"].items():
            out[f"{case}/{member}"] = r["dlcc_kg"]
        for variant, r in summary["variants"].items():
            out[f"{case}/{variant}"] = r["dlcc_kg"]
        out[f"{case} weight scale"] = summary["paper_faithful"]["weight_scale"]
    return out


def measure(mode: str, extra: list[str]) -> dict:
    with tempfile.TemporaryDirectory() as out:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "dlcc_pin.cli", "paper", "all", "--out", out,
                        "--force", *extra], check=True, capture_output=True)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        found = dlccs(Path(out))
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"mode": mode, "wall_s": wall, "cpu_s": cpu, "cores_used": cpu / wall,
            "sixr_kg": found["sixr/as_written_exact"], "mobile_kg": found["mobile/as_written_exact"],
            "dlccs": found}


def main():
    rows = [measure(mode, extra) for mode, extra in MODES.items()]
    print(table(rows, ["mode", "wall_s", "cpu_s", "cores_used", "sixr_kg", "mobile_kg"]))
    one, default = rows
    drift = max(abs(default["dlccs"][k] - one["dlccs"][k]) for k in one["dlccs"]
                if "weight scale" not in k)
    targets = [f"dlcc paper all: {default['wall_s']:.1f} s wall on the default workers "
               f"(target <= {TARGET_S:.0f} s): {'met' if default['wall_s'] <= TARGET_S else 'not met'}; "
               f"{one['wall_s'] / default['wall_s']:.2f}x the one-process run "
               f"({one['wall_s']:.1f} s), {default['cores_used']:.2f} cores used",
               f"paper-faithful DLCCs {default['sixr_kg']:.3f} / {default['mobile_kg']:.3f} kg "
               f"(paper 1.0 / 6.1); every DLCC within {drift:.4f} kg of the one-process run's "
               "(the search tolerance is 0.01 kg)"]
    print("\n".join(targets))
    print(f"wrote {write('paper', {'rows': rows, 'targets': targets})}")


if __name__ == "__main__":
    main()
