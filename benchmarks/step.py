"""Where the time of one 6R exact-SDRE control step goes, call by call, and each part's floor.

Usage: python benchmarks/step.py [--rounds N]   (writes benchmarks/results/step.json)

The case is benchmarks/simulation.py's: the paper's 6R with a 2 kg payload, the exact SDRE (warm
Newton-Kleinman) on a model that knows the payload, 10,000 control steps of 1 ms. Per control
step (us):

- the whole step: one ``simulate`` over its control steps (the feedforward, the checks and the
  records included);
- every Pinocchio call the run makes, counted on a run with each dlcc_pin module's ``pin``
  replaced by a counter (calls per step: the run's count over its steps), each timed alone in a
  tight loop at the arguments it had mid-motion; counts times times added up are the Pinocchio
  floor. scipy's LAPACK/BLAS calls are counted and timed the same way;
- the parts, each whole in a tight loop at a mid-motion state beside its floor (the same calls
  timed bare, counted on one call of the part): the tracking error, ``SDCModel.matrices``, the
  feedforward, the controller's feedback (``Controller.control`` along the run's own sequence of
  (e, A, B), reset first, so that its warm start meets what it meets in a run; its floor: the
  LAPACK/BLAS calls of that replay, one product with the dense Lyapunov inverse per correction,
  and the four products of the gain and the control), ``WarmCare`` alone on the same (A, G), the
  plant's acceleration, the RK4 step (``Plant.step``), the recorded kinematics, the loop's
  divergence check and records (a step's store, a chunk of rows every ``check_every`` steps),
  and the sampled-loop check a run makes once before its first step (timed in the run, over
  its steps; it runs before the controller is reset, so its warm CARE starts where the last run
  left it: also shown for a new controller's first run, the case's first, as a share of that
  run);
- the rest: the whole step less the parts (Python between them, and what a tight loop does
  not see: a part's data out of cache in a run, whose steps do everything in turn).

``ROUNDS`` interleaved rounds (this machine is shared and noisy); the best of each measurement.
A tight loop's time includes one Python call (about 0.1 us). Only APIs on main at issue 39 are
used; a part whose API a commit lacks is reported as n/a, so the script runs on older commits
(benchmarks/before_after.py): tried back to the restructure's merge 6abbc6a (before it,
dlcc_pin.paper was one module, without ``cases``).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter

import numpy as np
import pinocchio
from common import interleaved_times, table, write
from scipy.linalg import blas, lapack

from dlcc_pin.control.sdc import SDCModel
from dlcc_pin.control.sdre import ControllerSpec, build_controller
from dlcc_pin.paper import cases
from dlcc_pin.sim import simulate as sim_module
from dlcc_pin.sim.simulate import simulate

try:  # the warm CARE solver, on main at issue 39
    from dlcc_pin.control.riccati import WarmCare
except ImportError:
    WarmCare = None

ROUNDS = 3
PAYLOAD = 2.0  # kg
LOOP = 1000  # calls per tight loop
PASSES = 5  # tight-loop passes per round (a pass is about a millisecond: one preemption spoils it)
LIBRARIES = {pinocchio: "pinocchio", lapack: "lapack", blas: "blas"}


def setup() -> dict:
    """The 6R case, its plant (with the payload), SDC model and exact SDRE."""
    spec = ControllerSpec(kind="exact")
    case = cases.case("sixr", controller=spec)
    plant = case.robot.with_payload(PAYLOAD)
    model = SDCModel(plant)
    controller = build_controller(spec, model, case.desired, *case.weights())
    return {"case": case, "plant": plant, "model": model, "controller": controller}


def run(s: dict, **kwargs):
    """One closed-loop run of the case (``kwargs``: simulate's keywords, e.g. ``monitor``)."""
    c = s["case"]
    return simulate(s["plant"], s["controller"], s["model"], c.desired, c.sim, **kwargs)


def whole_step(s: dict) -> tuple[float, float]:
    """Wall time (s) of one run over its control steps, and of the sampled-loop check the run
    makes once before its first step over the same steps (NaN where this commit has none)."""
    check, spent = getattr(sim_module, "_check_rate", None), [np.nan]

    def timed(*args):
        start = time.perf_counter()
        out = check(*args)
        spent[0] = time.perf_counter() - start
        return out

    if check is not None:
        sim_module._check_rate = timed
    try:
        start = time.perf_counter()
        result = run(s)
        wall = time.perf_counter() - start
    finally:
        if check is not None:
            sim_module._check_rate = check
    steps = len(result.t) - 1
    return wall / steps, spent[0] / steps


def _copy(value):
    return value.copy() if isinstance(value, np.ndarray) else value


class Calls:
    """Counts the calls of library functions made from dlcc_pin's modules while active, and
    keeps one call's arguments per (library, function, argument shapes): the first, replaced by
    the first after ``keep`` is set (mid-motion)."""

    def __init__(self):
        self.counts, self.args, self.kept, self.keep = Counter(), {}, set(), False
        self.saved = []

    def __enter__(self) -> Calls:
        for module in [m for name, m in sys.modules.items() if name.startswith("dlcc_pin")]:
            for name, value in list(vars(module).items()):
                stand_in = self._stand_in(value)
                if stand_in is not None:
                    self.saved.append((module, name, value))
                    setattr(module, name, stand_in)
        return self

    def __exit__(self, *exc):
        for module, name, value in reversed(self.saved):
            setattr(module, name, value)
        self.saved = []

    def _stand_in(self, value):
        if any(value is lib for lib in LIBRARIES):
            return _Module(self, value, LIBRARIES[value])
        if type(value).__name__ == "fortran":  # a function taken from scipy's blas or lapack
            return self.wrap("blas" if getattr(blas, _name(value), None) is value else "lapack",
                             value)
        return None

    def wrap(self, library: str, fn):
        def counted(*args, **kwargs):
            shapes = tuple(np.shape(a) for a in args if isinstance(a, np.ndarray))
            key = (library, _name(fn), shapes)
            self.counts[key] += 1
            if key not in self.args or (self.keep and key not in self.kept):
                # overwrite flags dropped: a tight loop must not feed a call its own output
                self.args[key] = (fn, [_copy(a) for a in args],
                                  {k: v for k, v in kwargs.items() if not k.startswith("overwrite")})
                if self.keep:
                    self.kept.add(key)
            return fn(*args, **kwargs)

        return counted


def _name(fn) -> str:
    return fn.__name__.split()[-1]  # scipy's Fortran wrappers are named 'function dgemm'


class _Module:
    """A library module whose functions count through ``calls``."""

    def __init__(self, calls: Calls, module, library: str):
        self._calls, self._module, self._library = calls, module, library

    def __getattr__(self, name):
        attr = getattr(self._module, name)
        if not callable(attr) or isinstance(attr, type):
            return attr
        return self._calls.wrap(self._library, attr)


def counted(fn) -> Calls:
    """The library calls one call of fn() makes."""
    with Calls() as calls:
        fn()
    return calls


def floor(counts: Counter, bare: dict, per: float = 1.0) -> float:
    """Seconds of the calls ``counts`` (over ``per`` steps) at their bare times."""
    return sum(n * bare[key] for key, n in counts.items()) / per


def mid_motion(s: dict) -> dict:
    """A run's states, and the calls a run makes per step with their arguments mid-motion."""
    half = s["case"].desired.t[-1] / 2

    def monitor(rows):
        calls.keep = calls.keep or rows.t[-1] >= half

    with Calls() as calls:
        result = run(s, monitor=monitor)
    return {"result": result, "steps": len(result.t) - 1, "calls": calls}


class Probe:
    """The short form of :func:`measure`, for benchmarks/before_after.py: each call, one run's
    wall and CPU time per step and the Pinocchio floor (its calls, counted once, timed bare)."""

    def __init__(self):
        self.s = setup()
        base = mid_motion(self.s)
        self.args = {k: v for k, v in base["calls"].args.items() if k[0] == "pinocchio"}
        self.counts = Counter({k: base["calls"].counts[k] for k in self.args})
        self.steps = base["steps"]

    def __call__(self) -> dict:
        bare = interleaved_times(bare_fns(self.args), range(LOOP), repeat=PASSES)
        start, cpu = time.perf_counter(), time.process_time()
        result = run(self.s)
        cpu, wall = time.process_time() - cpu, time.perf_counter() - start
        steps = len(result.t) - 1
        return {"step_us": _us(wall / steps), "step_cpu_us": _us(cpu / steps),
                "pinocchio_floor_us": _us(floor(self.counts, bare, self.steps))}


def sequence(s: dict, result) -> list:
    """(e, A, B) at each control step of the run ``result``, in order."""
    model, d = s["model"], s["case"].desired
    return [(model.error(q, v, qd, vd), *model.matrices(q, v, qd, vd, ad))
            for q, v, qd, vd, ad in zip(result.q, result.v, d.q, d.v, d.a)]


def replay(controller, seq) -> float:
    """Seconds per step of the controller's feedback along ``seq``, from a reset."""
    controller.reset()
    start = time.perf_counter()
    for e, A, B in seq:
        controller.control(e, A, B)
    return (time.perf_counter() - start) / len(seq)


def warm_replay(Q, pairs) -> float:
    """Seconds per step of a fresh WarmCare along the (A, G) ``pairs`` (NaN without one)."""
    if WarmCare is None:
        return np.nan
    warm = WarmCare(Q)
    start = time.perf_counter()
    for A, G in pairs:
        warm(A, G)
    return (time.perf_counter() - start) / len(pairs)


def feedback_calls(controller, seq) -> tuple[Counter, dict, float]:
    """The LAPACK/BLAS calls of one replay (per step), their arguments mid-motion, and the
    dense inverse's corrections per step (0 when the controller has none)."""
    controller.reset()
    with Calls() as calls:
        for k, (e, A, B) in enumerate(seq):
            calls.keep = k >= len(seq) // 2
            controller.control(e, A, B)
    warm = getattr(controller, "warm", None)
    steps = getattr(warm, "steps", 0) / len(seq)
    return calls.counts, calls.args, steps


def products(controller, seq, warm) -> dict:
    """Bare numpy products the feedback needs besides LAPACK/BLAS: one (s x s) matrix-vector
    product per correction with the dense Lyapunov inverse (s = n (n + 1) / 2), and the gain's
    and control's four."""
    e, A, B = seq[len(seq) // 2]
    Rinv, X = controller.Rinv, np.eye(A.shape[0])
    RinvBt = Rinv @ B.T
    out = {"gain and control (4 products)": lambda _: (Rinv @ B.T, B @ RinvBt,
                                                        RinvBt @ (X @ e))}
    M = getattr(getattr(warm, "inverse", None), "M", None)
    if M is not None:
        c = np.ones(M.shape[0])
        out["dense inverse x correction"] = lambda _: M @ c
    return out


def bare_fns(args: dict) -> dict:
    return {key: (lambda _, fn=fn, a=a, kw=kw: fn(*a, **kw)) for key, (fn, a, kw) in args.items()}


def parts(s: dict, result) -> dict:
    """{part: (fn() for a tight loop, its calls per control step)} at a mid-motion state;
    parts whose API this commit lacks are left out (said)."""
    model, plant_robot, c = s["model"], s["plant"], s["case"]
    d, settings = c.desired, c.sim
    k = len(result.t) // 2
    q, v, tau = result.q[k], result.v[k], result.tau[k]
    qd, vd, ad = d.q[k], d.v[k], d.a[k]
    out = {"tracking error": (lambda: model.error(q, v, qd, vd), 1),
           "SDCModel.matrices": (lambda: model.matrices(q, v, qd, vd, ad), 1),
           "feedforward": (lambda: model.feedforward(qd, vd, ad), 1)}
    try:
        plant = sim_module.Plant(plant_robot, settings.dt)
        a1 = plant.acceleration(q, v, tau, 2 * k)
        out["plant acceleration"] = (lambda: plant.acceleration(q, v, tau, 2 * k),
                                     settings.substeps)
        out["RK4 step (Plant.step)"] = (lambda: plant.step(q, v, tau, 2 * k, a1),
                                        settings.substeps)
    except (TypeError, AttributeError) as error:
        print(f"plant parts n/a at this commit: {error}")
    try:  # the loop's own checks and records (private: their form may change)
        motors, ic, nc = plant_robot.motors, model.ic, model.nc
        peak = np.abs(d.v[:, ic]).max(axis=0)
        limit = (settings.max_speed_factor * np.maximum(motors.speed_scale, peak)).tolist()
        e = model.error(q, v, qd, vd)
        out["divergence check"] = (lambda: sim_module._check_divergence(
            e, v[ic], nc, motors, limit, settings, d.t[k]), 1)
        rec = sim_module._Records(plant_robot, d, ())
        for i, row in enumerate(zip(result.q, result.v, result.a, result.tau)):
            rec.q[i], rec.v[i], rec.a[i], rec.tau[i] = row
        rec.x[:], rec.rotation[:] = result.x, np.eye(3)
        pose = pinocchio.SE3.Identity()
        every = settings.check_every
        out["records: store"] = (lambda: rec.store(k, q, v, a1, pose, tau), 1)
        out["records: a chunk"] = (lambda: (setattr(rec, "checked", k), rec.chunk(k + every),
                                            rec.chunks.clear()), 1 / every)
    except (TypeError, AttributeError, NameError) as error:
        print(f"the loop's checks and records n/a at this commit: {error}")
    return out


def measure(rounds: int = ROUNDS) -> dict:
    s = setup()
    first = whole_step(s)  # a new controller's first run: its check starts the CARE cold
    base = mid_motion(s)
    seq = sequence(s, base["result"])
    controller = s["controller"]
    pairs = [(A, B @ controller.Rinv @ B.T) for _, A, B in seq]
    fb_counts, fb_args, corrections = feedback_calls(controller, seq)
    part_fns = parts(s, base["result"])
    part_calls = {name: counted(fn) for name, (fn, _) in part_fns.items()}
    part_counts = {name: calls.counts for name, calls in part_calls.items()}
    extra = products(controller, seq, getattr(controller, "warm", None))
    args = {}
    for found in (fb_args, *(calls.args for calls in part_calls.values()), base["calls"].args):
        args |= found  # the run's own (mid-motion) arguments win
    tight = {**bare_fns(args),
             **{name: (lambda _, fn=fn: fn()) for name, (fn, _) in part_fns.items()},
             **extra}
    best = dict.fromkeys(["step", "check", "feedback", "warm", *tight], np.inf)
    for _ in range(rounds):
        step, check = whole_step(s)
        got = {"step": step, "check": check, "feedback": replay(controller, seq),
               "warm": warm_replay(controller.Q, pairs),
               **interleaved_times(tight, range(LOOP), repeat=PASSES)}
        best = {k: min(best[k], got[k]) for k in best}
    per_step = {name: n for name, (_, n) in part_fns.items()}
    best["first step"], best["first check"] = first
    return report(base, best, fb_counts, corrections, part_counts, per_step, extra)


def _us(seconds: float) -> float:
    return 1e6 * seconds


def report(base, best, fb_counts, corrections, part_counts, per_step, extra) -> dict:
    steps, counts = base["steps"], base["calls"].counts
    names = Counter((lib, fn) for lib, fn, _ in counts)
    calls = [{"library": lib, "call": fn if names[lib, fn] == 1 else f"{fn} {shapes}",
              "per_step": n / steps, "us_per_call": _us(best[lib, fn, shapes]),
              "us_per_step": _us(n * best[lib, fn, shapes] / steps)}
             for (lib, fn, shapes), n in sorted(counts.items(), key=lambda kv: -kv[1])]
    step = best["step"]
    pin_floor = floor(Counter({k: n for k, n in counts.items() if k[0] == "pinocchio"}), best,
                      steps)
    all_floor = floor(counts, best, steps)
    rows = [{"part": "whole control step", "per_step": 1.0, "whole_us": _us(step),
             "floor_us": _us(all_floor), "whole_over_floor": step / all_floor, "share": 1.0}]
    used = 0.0
    for name, n in part_counts.items():
        whole = best[name] * per_step[name]
        part_floor = floor(n, best) * per_step[name]
        rows.append({"part": name, "per_step": float(per_step[name]), "whole_us": _us(whole),
                     "floor_us": _us(part_floor), "whole_over_floor": whole / part_floor
                     if part_floor else np.nan, "share": whole / step})
        used += whole
    fb_floor = floor(fb_counts, best, steps + 1) + best.get(
        "dense inverse x correction", 0.0) * corrections + best["gain and control (4 products)"]
    rows.append({"part": "feedback (Controller.control)", "per_step": 1.0,
                 "whole_us": _us(best["feedback"]), "floor_us": _us(fb_floor),
                 "whole_over_floor": best["feedback"] / fb_floor, "share": best["feedback"] / step})
    rows.append({"part": "  of which WarmCare", "per_step": 1.0, "whole_us": _us(best["warm"]),
                 "floor_us": np.nan, "whole_over_floor": np.nan, "share": best["warm"] / step})
    used += best["feedback"]
    kinematics = [k for k in counts if k[1] in ("forwardKinematics", "updateFramePlacement")]
    kin = sum(counts[k] * best[k] for k in kinematics) / steps
    rows.append({"part": "kinematics (bare calls)", "per_step": 1.0, "whole_us": _us(kin),
                 "floor_us": _us(kin), "whole_over_floor": 1.0, "share": kin / step})
    used += kin
    if np.isfinite(best["check"]):
        rows.append({"part": "sampled-loop check (once a run)", "per_step": 1 / steps,
                     "whole_us": _us(best["check"]), "floor_us": np.nan,
                     "whole_over_floor": np.nan, "share": best["check"] / step})
        used += best["check"]
        rows.append({"part": "  the same, a new controller's first run", "per_step": 1 / steps,
                     "whole_us": _us(best["first check"]), "floor_us": np.nan,
                     "whole_over_floor": np.nan, "share": best["first check"] / best["first step"]})
    rows.append({"part": "the rest (step less the parts)", "per_step": 1.0,
                 "whole_us": _us(step - used), "floor_us": 0.0, "whole_over_floor": np.nan,
                 "share": (step - used) / step})
    ratio = step / pin_floor
    stepping = step - (best["check"] if np.isfinite(best["check"]) else 0.0)
    summary = {"whole_step_us": _us(step), "pinocchio_floor_us": _us(pin_floor),
               "step_less_check_us": _us(stepping), "less_check_over_pinocchio": stepping / pin_floor,
               "library_floor_us": _us(all_floor), "step_over_pinocchio": ratio,
               "step_over_libraries": step / all_floor, "corrections_per_step": corrections,
               "steps": steps, "first_run_step_us": _us(best["first step"]),
               "first_run_check_us": _us(best["first check"]),
               "bare_products_us": {k: _us(best[k]) for k in extra}}
    return {"calls": calls, "parts": rows, "summary": summary}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=ROUNDS)
    out = measure(parser.parse_args().rounds)
    print(table(out["calls"], ["library", "call", "per_step", "us_per_call", "us_per_step"]))
    print()
    print(table(out["parts"], ["part", "per_step", "whole_us", "floor_us", "whole_over_floor",
                               "share"]))
    sm = out["summary"]
    target = (f"6R exact-SDRE step: {sm['whole_step_us']:.1f} us = {sm['step_over_pinocchio']:.2f}x "
              f"its Pinocchio calls ({sm['pinocchio_floor_us']:.1f} us bare; target <= 2.0x): "
              f"{'met' if sm['step_over_pinocchio'] <= 2.0 else 'not met'}; "
              f"{sm['step_over_libraries']:.2f}x its Pinocchio and LAPACK/BLAS calls "
              f"({sm['library_floor_us']:.1f} us); less the once-a-run sampled-loop check "
              f"{sm['step_less_check_us']:.1f} us = {sm['less_check_over_pinocchio']:.2f}x")
    print(target)
    print(f"wrote {write('step', {**out, 'target': target})}")


if __name__ == "__main__":
    main()
