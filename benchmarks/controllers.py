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


def main():
    report = {}
    for name in paper.CASES:
        model, desired, Q, R, mats, e = states(name)
        Rinv = np.linalg.inv(R)
        exact_X = [sla.solve_continuous_are(A, B, Q, R) for A, B in mats]

        def scipy_step(AB):
            A, B = AB
            return -Rinv @ B.T @ sla.solve_continuous_are(A, B, Q, R) @ e

        rows = [{"controller": "scipy CARE per step", "step_us": 1e6 * median_time(scipy_step, mats),
                 "gain_error": 0.0, "max_residual": max(residual(X, A, B @ Rinv @ B.T, Q)
                                                        for X, (A, B) in zip(exact_X, mats))}]
        try:
            import control

            def control_step(AB):
                A, B = AB
                return -control.lqr(A, B, Q, R)[0] @ e

            rows.append({"controller": "python-control lqr per step",
                         "step_us": 1e6 * median_time(control_step, mats), "gain_error": 0.0,
                         "max_residual": float("nan")})
        except ImportError:
            pass
        for label, ctrl in controllers(model, desired, Q, R).items():
            step = 1e6 * median_time(lambda AB, c=ctrl: c.control(e, *AB), mats)
            errors, res = [], []
            for X, (A, B) in zip(exact_X, mats):
                G = B @ Rinv @ B.T
                Xc = ctrl.riccati(A, B, G)
                K, Kc = Rinv @ B.T @ X, Rinv @ B.T @ Xc
                errors.append(np.linalg.norm(Kc - K) / np.linalg.norm(K))
                res.append(residual(Xc, A, G, Q))
            rows.append({"controller": label, "step_us": step, "gain_error": float(max(errors)),
                         "max_residual": float(max(res))})
        base = rows[0]["step_us"]
        lqr = next(r["step_us"] for r in rows if r["controller"] == "frozen LQR")
        for r in rows:
            r["vs_scipy"] = base / r["step_us"]
            r["vs_lqr"] = r["step_us"] / lqr
        print(f"\n{name}: n = {model.n} states, {len(mats)} steps")
        print(table(rows, ["controller", "step_us", "vs_scipy", "vs_lqr", "gain_error",
                           "max_residual"]))
        report[name] = {"n": model.n, "steps": len(mats), "rows": rows}
    print(f"\nwrote {write('controllers', report)}")


if __name__ == "__main__":
    main()
