"""Closed-loop steps per second for both paper robots (exact SDRE, 2 kg payload), and where a
step's time goes: Pinocchio (SDC matrices, plant accelerations), the controller's own work, the
rest (RK4 bookkeeping, recording, ZMP).

Usage: python benchmarks/simulation.py   (writes benchmarks/results/simulation.json)
"""

from __future__ import annotations

import time

from common import table, write

from dlcc_pin import paper
from dlcc_pin.dlcc import ControllerSpec
from dlcc_pin.sdc import SDCModel
from dlcc_pin.sdre import build_controller
from dlcc_pin.simulate import Plant, simulate


class Timer:
    """Wraps a bound method and adds up the time spent in it."""

    def __init__(self, owner, name):
        self.fn, self.total, self.calls = getattr(owner, name), 0.0, 0
        setattr(owner, name, self)

    def __call__(self, *args):
        start = time.perf_counter()
        out = self.fn(*args)
        self.total += time.perf_counter() - start
        self.calls += 1
        return out


def measure(name: str, kind: str) -> dict:
    case = paper.case(name, controller=ControllerSpec(kind=kind))
    plant = case.robot.with_payload(2.0)
    model = SDCModel(plant)
    Q, R = case.weights(plant)
    controller = build_controller(kind, model, case.desired, Q, R)
    sdc = Timer(model, "matrices")
    ctrl = Timer(controller, "feedback")  # includes the SDC matrices the controller reads
    original = Plant.acceleration
    totals = {"plant": 0.0}

    def timed(self, *args):
        start = time.perf_counter()
        out = original(self, *args)
        totals["plant"] += time.perf_counter() - start
        return out

    Plant.acceleration = timed
    try:
        start = time.perf_counter()
        result = simulate(plant, controller, model, case.desired, case.sim, case.base,
                          list(case.contacts) or None)
        wall = time.perf_counter() - start
    finally:
        Plant.acceleration = original
    steps = len(result.t) - 1
    pinocchio = sdc.total + totals["plant"]
    feedback = ctrl.total - sdc.total  # every SDC evaluation but the rate check's is inside
    return {"case": name, "controller": kind, "steps": steps, "wall_s": wall,
            "steps_per_s": steps / wall, "pinocchio_frac": pinocchio / wall,
            "controller_frac": feedback / wall,
            "other_frac": 1 - (pinocchio + feedback) / wall,
            "step_vs_pinocchio": wall / pinocchio}


def main():
    rows = [measure(name, kind) for name in paper.CASES for kind in ("exact", "series", "lqr")]
    print(table(rows, ["case", "controller", "steps", "wall_s", "steps_per_s", "pinocchio_frac",
                       "controller_frac", "other_frac", "step_vs_pinocchio"]))
    print("(other: RK4 bookkeeping, recording, ZMP)")
    worst = max(rows, key=lambda r: r["step_vs_pinocchio"])
    targets = [f"largest step / Pinocchio: {worst['step_vs_pinocchio']:.2f}x ({worst['case']}, "
               f"{worst['controller']}; target <= 3x)"]
    print("\n".join(targets))
    print(f"wrote {write('simulation', {'rows': rows, 'targets': targets})}")


if __name__ == "__main__":
    main()
