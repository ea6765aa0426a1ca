"""Closed-loop steps per second for both paper robots (2 kg payload), and where a step's time
goes: inside Pinocchio (every call the step makes: SDC matrices, plant accelerations, the
integrator's configuration updates, kinematics, the ZMP), in the controller's own work, and the
rest (Python bookkeeping, recording, checks).

Usage: python benchmarks/simulation.py   (writes benchmarks/results/simulation.json)
Each case runs plainly, for the wall time, and instrumented (every Pinocchio call timed), for the
shares, in ``ROUNDS`` alternating rounds; the least disturbed (fastest) run of each kind counts, and
the shares are fractions of the plain run's wall time.
"""

from __future__ import annotations

import time

from common import table, write

import dlcc_pin.sdc
import dlcc_pin.simulate
import dlcc_pin.zmp
from dlcc_pin import paper
from dlcc_pin.dlcc import ControllerSpec
from dlcc_pin.sdc import SDCModel
from dlcc_pin.sdre import build_controller
from dlcc_pin.simulate import simulate

MODULES = (dlcc_pin.simulate, dlcc_pin.sdc, dlcc_pin.zmp)  # the modules a step calls pin from
ROUNDS = 3  # this machine is shared: the same run varies by 2x within minutes


class Timer:
    """Wraps a bound method and adds up the time spent in it."""

    def __init__(self, owner, name):
        self.fn, self.total = getattr(owner, name), 0.0
        setattr(owner, name, self)

    def __call__(self, *args):
        start = time.perf_counter()
        out = self.fn(*args)
        self.total += time.perf_counter() - start
        return out


class TimedPinocchio:
    """Stands in for the pinocchio module and adds up the time spent in its functions."""

    def __init__(self, module):
        self._module, self.total = module, 0.0

    def __getattr__(self, name):
        attr = getattr(self._module, name)
        if not callable(attr) or isinstance(attr, type):
            return attr

        def timed(*args, **kwargs):
            start = time.perf_counter()
            out = attr(*args, **kwargs)
            self.total += time.perf_counter() - start
            return out

        return timed


def run(name: str, kind: str, instrument: bool) -> dict:
    case = paper.case(name, controller=ControllerSpec(kind=kind))
    plant = case.robot.with_payload(2.0)
    model = SDCModel(plant)
    Q, R = case.weights(plant)
    controller = build_controller(kind, model, case.desired, Q, R)
    clocks = {}
    if instrument:
        clocks = {"sdc": Timer(model, "matrices"), "feedback": Timer(controller, "feedback"),
                  "pin": TimedPinocchio(dlcc_pin.simulate.pin)}
        for module in MODULES:
            module.pin = clocks["pin"]
    try:
        start = time.perf_counter()
        result = simulate(plant, controller, model, case.desired, case.sim, case.base,
                          list(case.contacts) or None)
        wall = time.perf_counter() - start
    finally:
        for module in MODULES:
            module.pin = clocks["pin"]._module if instrument else module.pin
    return {"wall": wall, "steps": len(result.t) - 1,
            **{k: c.total for k, c in clocks.items()}}


def measure(name: str, kind: str) -> dict:
    rounds = [(run(name, kind, False), run(name, kind, True)) for _ in range(ROUNDS)]
    plain = min((p for p, _ in rounds), key=lambda r: r["wall"])
    timed = min((t for _, t in rounds), key=lambda r: r["wall"])
    wall, pinocchio = plain["wall"], timed["pin"]
    own = timed["feedback"] - timed["sdc"]  # the SDC matrices are Pinocchio plus a little numpy
    return {"case": name, "controller": kind, "steps": plain["steps"], "wall_s": wall,
            "steps_per_s": plain["steps"] / wall, "pinocchio_frac": pinocchio / wall,
            "controller_frac": own / wall, "other_frac": 1 - (pinocchio + own) / wall,
            "step_vs_pinocchio": wall / pinocchio}


def main():
    rows = [measure(name, kind) for name in paper.CASES for kind in ("exact", "series", "lqr")]
    print(table(rows, ["case", "controller", "steps", "wall_s", "steps_per_s", "pinocchio_frac",
                       "controller_frac", "other_frac", "step_vs_pinocchio"]))
    print("(other: Python bookkeeping of the RK4 steps, recording, checks)")
    worst = max(rows, key=lambda r: r["step_vs_pinocchio"])
    targets = [f"largest step / Pinocchio: {worst['step_vs_pinocchio']:.2f}x ({worst['case']}, "
               f"{worst['controller']}; target <= 3x)"]
    print("\n".join(targets))
    print(f"wrote {write('simulation', {'rows': rows, 'targets': targets})}")


if __name__ == "__main__":
    main()
