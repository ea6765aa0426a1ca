"""BLAS threads: two 6R simulations (exact SDRE, 2 kg, 10,000 steps each, the sampled-loop check
included) in two processes at once on this 2-core machine, with OpenBLAS at its default threads
(two per library: numpy's and scipy's) and at one (what ``dlcc`` sets, dlcc_pin/threads.py).

Usage: python benchmarks/threads.py   (writes benchmarks/results/threads.json)
ROUNDS alternating rounds; each row's best and mean wall time of the pair, and the ratio of the
means (a stall waiting for a busy core is what the default costs, so the mean is the measure).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

from common import table, write

ROUNDS = 3
ONE_RUN = """
from dlcc_pin.control.sdc import SDCModel
from dlcc_pin.control.sdre import ControllerSpec, build_controller
from dlcc_pin.paper import cases
from dlcc_pin.sim.simulate import simulate
case = cases.case("sixr", controller=ControllerSpec(kind="exact"))
plant = case.robot.with_payload(2.0)
model = SDCModel(plant)
controller = build_controller(ControllerSpec(kind="exact"), model, case.desired, *case.weights())
simulate(plant, controller, model, case.desired, case.sim)
"""
SETTINGS = {"OpenBLAS default threads": None, "one BLAS thread (dlcc)": "1"}


def pair(threads: str | None) -> float:
    """Wall time (s) of two processes, each one simulation, started together."""
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS",
                                                             "MKL_NUM_THREADS")}
    if threads:
        env["OPENBLAS_NUM_THREADS"] = env["MKL_NUM_THREADS"] = threads
    start = time.perf_counter()
    runs = [subprocess.Popen([sys.executable, "-c", ONE_RUN], env=env) for _ in range(2)]
    if any(p.wait() for p in runs):
        raise RuntimeError("a simulation failed")
    return time.perf_counter() - start


def main():
    walls = {name: [] for name in SETTINGS}
    for _ in range(ROUNDS):
        for name, threads in SETTINGS.items():
            walls[name].append(pair(threads))
    base = sum(walls["OpenBLAS default threads"]) / ROUNDS
    rows = [{"setting": name, "best_s": min(w), "mean_s": sum(w) / ROUNDS,
             "mean_vs_default": sum(w) / ROUNDS / base} for name, w in walls.items()]
    print(table(rows, ["setting", "best_s", "mean_s", "mean_vs_default"]))
    print(f"wrote {write('threads', {'rows': rows, 'walls_s': walls})}")


if __name__ == "__main__":
    main()
