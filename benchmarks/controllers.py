"""Time per control step of each controller on the same states, in one run, against scipy's
solve_continuous_are per step; and each one's gain error against the exact X.

Usage: python benchmarks/controllers.py   (writes benchmarks/results/controllers.json)
States: 400 consecutive control steps (1 kHz) of each paper task with a 2 kg payload.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from common import median_time, table, write

from dlcc_pin import paper
from dlcc_pin.riccati import residual
from dlcc_pin.sdc import SDCModel
from dlcc_pin.sdre import build_controller
from dlcc_pin.weights import bryson


def states(name: str, count: int = 400):
    robot = getattr(paper, f"{name}_robot")().with_payload(2.0)
    desired = getattr(paper, f"{name}_desired")(robot, 1e-3)
    model = SDCModel(robot)
    Q, R = bryson(robot, desired, paper.SIXR_DELTA if name == "sixr" else paper.MOBILE_DELTA)
    start = len(desired.t) // 4
    mats = [model.matrices(desired.q[k], desired.v[k], desired.q[k], desired.v[k], desired.a[k])
            for k in range(start, start + count)]
    e = np.full(model.n, 1e-3)
    return model, desired, Q, R, mats, e


def controllers(model, desired, Q, R):
    out = {"frozen LQR": build_controller("lqr", model, desired, Q, R),
           "exact SDRE (warm Newton-Kleinman)": build_controller("exact", model, desired, Q, R)}
    for order in (1, 2):
        out[f"series order {order}"] = build_controller("series", model, desired, Q, R,
                                                        order=order, max_residual=np.inf)
    out["series order 3 (compact)"] = build_controller("series", model, desired, Q, R, order=3,
                                                       split="compact", max_residual=np.inf)
    return out


def per_step(fn, mats, e) -> float:
    """Median time (us) of fn(A, B, e) over the states."""
    return 1e6 * median_time(lambda AB: fn(AB[0], AB[1], e), mats)


def baselines(Q, R):
    """Per-step solves from scratch: scipy, and python-control when it is installed."""
    Rinv = np.linalg.inv(R)
    out = {"scipy CARE per step": lambda A, B, e: -Rinv @ B.T @ sla.solve_continuous_are(
        A, B, Q, R) @ e}
    try:
        import control

        out["python-control lqr per step"] = lambda A, B, e: -control.lqr(A, B, Q, R)[0] @ e
    except ImportError:
        pass
    return out


def accuracy(ctrl, mats, exact_X, Q, R):
    """Largest relative gain error against the exact X, and largest relative CARE residual."""
    Rinv = np.linalg.inv(R)
    errors, res = [], []
    for X, (A, B) in zip(exact_X, mats):
        G = B @ Rinv @ B.T
        Xc = ctrl.riccati(A, B, G)
        K, Kc = Rinv @ B.T @ X, Rinv @ B.T @ Xc
        errors.append(np.linalg.norm(Kc - K) / np.linalg.norm(K))
        res.append(residual(Xc, A, G, Q))
    return float(max(errors)), float(max(res))


def case_rows(name: str) -> dict:
    model, desired, Q, R, mats, e = states(name)
    exact_X = [sla.solve_continuous_are(A, B, Q, R) for A, B in mats]
    rows = [{"controller": label, "step_us": per_step(fn, mats, e), "gain_error": 0.0,
             "max_residual": float("nan")} for label, fn in baselines(Q, R).items()]
    for label, ctrl in controllers(model, desired, Q, R).items():
        error, res = accuracy(ctrl, mats, exact_X, Q, R)
        step = per_step(lambda A, B, e, c=ctrl: c.control(e, A, B), mats, e)
        rows.append({"controller": label, "step_us": step, "gain_error": error,
                     "max_residual": res})
    base = rows[0]["step_us"]
    lqr = next(r["step_us"] for r in rows if r["controller"] == "frozen LQR")
    for r in rows:
        r["vs_scipy"] = base / r["step_us"]
        r["vs_lqr"] = r["step_us"] / lqr
    print(f"\n{name}: n = {model.n} states, {len(mats)} consecutive 1 ms steps")
    print(table(rows, ["controller", "step_us", "vs_scipy", "vs_lqr", "gain_error",
                       "max_residual"]))
    return {"n": model.n, "steps": len(mats), "rows": rows}


def main():
    report = {name: case_rows(name) for name in paper.CASES}
    print(f"\nwrote {write('controllers', report)}")


if __name__ == "__main__":
    main()
