"""Per-step cost of the exact SDRE (warm Newton-Kleinman), scipy's CARE and the order-1 power
series (along the trajectory, and the compact split) against the number of joints: planar chains
of 2 to 12 links built in code, plus example-robot-data arms. Also what the trajectory series
costs to build, per anchor (one CARE, 2n + 1 SDC evaluations, n Lyapunov solves).

Usage: python benchmarks/scaling.py   (writes benchmarks/results/scaling.json)
"""

from __future__ import annotations

import time

import numpy as np
import scipy.linalg as sla
from common import interleaved_times, table, write

from dlcc_pin import load_robot
from dlcc_pin.control.riccati import factor
from dlcc_pin.control.sdc import SDCModel
from dlcc_pin.control.sdre import ControllerSpec, build_controller
from dlcc_pin.control.weights import bryson
from dlcc_pin.model.chain import planar_chain
from dlcc_pin.task.ik import Task, desired_trajectory
from dlcc_pin.task.trajectory import time_grid, waypoints


def measure(label: str, robot, count: int = 200) -> dict:
    n = len(robot.ic)
    lower, upper = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    q0 = np.clip((lower + upper) / 2, -1.0, 1.0) + 0.3 * np.sign(upper - lower)  # mid-range
    task = Task(waypoints([q0, q0 + 0.2], [2.0]), joint_space=True)
    desired = desired_trajectory(robot, task, time_grid(2.0, 1e-3))
    model = SDCModel(robot)
    Q, R = bryson(robot, desired, 0.01)
    ks = range(500, 500 + count)
    mats = [model.matrices(desired.q[k], desired.v[k], desired.q[k], desired.v[k], desired.a[k])
            for k in ks]
    e = np.full(model.n, 1e-3)
    exact = build_controller(ControllerSpec(kind="exact"), model, desired, Q, R)
    start = time.perf_counter()
    series = build_controller(ControllerSpec(kind="series"), model, desired, Q, R)
    build_ms = 1e3 * (time.perf_counter() - start) / len(series.K1)
    split = build_controller(ControllerSpec(kind="series", expansion="split", split="compact",
                                            max_residual=None), model, desired, Q, R)
    # scipy from scratch on (A, F, Q, I) with F F^T = B R^-1 B^T: the form the toolkit's robust
    # solve uses, which scipy handles on the UR5 where the raw (A, B, Q, R) is too ill-conditioned
    factored = [(A, factor(B @ np.linalg.solve(R, B.T))) for A, B in mats]
    times = interleaved_times({
        "scipy": lambda i: sla.solve_continuous_are(factored[i][0], factored[i][1], Q,
                                                    np.eye(factored[i][1].shape[1])),
        "exact": lambda i: exact.control(e, *mats[i]),
        "series": lambda i: series.feedback(ks[i], e, None),
        "split": lambda i: split.control(e, *mats[i])}, range(count))
    scipy_us, exact_us, series_us, split_us = (1e6 * times[k] for k in ("scipy", "exact", "series",
                                                                          "split"))
    return {"robot": label, "joints": n, "states": model.n, "scipy_care_us": scipy_us,
            "exact_us": exact_us, "series_us": series_us, "split_series_us": split_us,
            "exact_speedup": scipy_us / exact_us, "series_build_ms_per_anchor": build_ms}


def main():
    rows = [measure(f"planar chain {k}", load_robot(planar_chain(k), payload_frame="tip"))
            for k in (2, 4, 6, 8, 10, 12)]
    for name, frame in (("ur5", "tool0"), ("z1", "gripperStator")):
        try:
            rows.append(measure(name, load_robot(name, payload_frame=frame)))
        except Exception as exc:  # e.g. scipy's CARE failing on the pair: reported, not hidden
            print(f"skipped {name}: {exc}")
    print(table(rows, list(rows[0])))
    print(f"wrote {write('scaling', {'rows': rows})}")


if __name__ == "__main__":
    main()
