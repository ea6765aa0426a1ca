"""Fit the one setting the paper does not print (the weight scale) to its DLCC, and check the
paper's other observations against the run at the DLCC.

The weight scale multiplies the case's R (by default Bryson's R, :mod:`weights`): each torque is
weighted by 1 / U_s^2, so the cost's torque terms are balanced across motors by their own stall
torques, and one scalar sets how expensive torque is against the tracking error (also weighted by
Bryson's rule). Scaling R by s gives the same SDRE gain as scaling Q by 1 / s, so a single scalar
on R spans the whole Q:R balance of these two Bryson matrices; its reference value 1 is the
"each term is 1 at its largest acceptable value" balance. Everything else (robot, task, delta,
controller kind, feedforward, step) is fixed before the fit.

The root find (:func:`fit_weight_scale`) solves DLCC(s) = target in u = log(s):

1. bracket: from s0, step u by log(factor), doubling the step, towards larger R if the DLCC is
   above the target (larger R: softer gains, larger tracking errors, smaller DLCC, as measured on
   both paper cases) and towards smaller R otherwise, until the sign of DLCC - target changes.
   Where the DLCC stops growing as R shrinks (it is then bound by something the gains barely
   move: the ZMP or a torque peak) for two steps running, where a scale cannot run (gains too
   fast for the control period), or where the bracket reaches the end of ``scale_range``, the
   target is out of reach on that side and the fit says so;
2. inside the bracket: Illinois regula falsi on (u, DLCC - target), until a search's DLCC is within
   ``ftol`` (default: the search tolerance, the resolution the DLCC is known to) of the target or
   the bracket is narrower than ``xtol`` in log(s). Regula falsi needs no monotonicity inside the
   bracket; where the curve is not monotone it returns one crossing, and the curve shows all.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from .dlcc import Case, DLCCResult, search
from .errors import DlccError, SearchError


@dataclass(frozen=True)
class FitPoint:
    """One DLCC search at one weight scale.

    Attributes:
        scale: R factor relative to the case's R. dlcc: kg (nan when the search could not run).
        binding, joint, time: the constraint that stopped it, where and when (s).
        simulations: closed-loop runs of that search. seconds: its wall time.
        reason: why the search could not run ("" when it did).
    """

    scale: float
    dlcc: float
    binding: str
    joint: str
    time: float
    simulations: int
    seconds: float
    reason: str = ""

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass
class WeightFit:
    """Result of :func:`fit_weight_scale`.

    ``status``: ``converged`` (a search within ``ftol`` of the target), ``bracket`` (the bracket
    shrank below ``xtol`` first; ``scale`` is its end closer to the target), ``unreachable`` (no
    sign change: ``message`` says on which side and why; ``scale`` is the closest point).
    ``bracket``: (scale where DLCC > target, scale where DLCC < target), or None.
    ``curve``: every evaluation in the order run. ``result``: the search at ``scale``.
    """

    case: str
    target: float
    scale: float
    dlcc: float
    status: str
    message: str
    bracket: tuple[float, float] | None
    searches: int
    seconds: float
    tol: float
    curve: list[FitPoint]
    result: DLCCResult | None = field(default=None, repr=False)

    def as_dict(self) -> dict:
        out = {k: getattr(self, k) for k in ("case", "target", "scale", "dlcc", "status", "message",
                                             "bracket", "searches", "seconds", "tol")}
        out["curve"] = [p.as_dict() for p in self.curve]
        out["binding"] = self.result.binding.as_dict() if self.result is not None else None
        return out

    def plot(self, *, ax=None, points=()):
        return plot_fit(self, ax=ax, points=points)


def scaled(case: Case, scale: float) -> Case:
    """``case`` with its R multiplied by ``scale`` (Bryson's R via r_scale, or an explicit R)."""
    spec = case.controller
    if spec.R is not None:
        return replace(case, controller=replace(spec, R=scale * np.asarray(spec.R, float)))
    return replace(case, controller=replace(spec, r_scale=spec.r_scale * scale))


def dlcc_at(case: Case, scale: float, tol: float = 0.02, **search_options):
    """(FitPoint, DLCCResult or None) of one search at weight scale ``scale``."""
    start = time.perf_counter()
    try:
        result = search(scaled(case, scale), tol=tol, **search_options)
    except DlccError as exc:  # e.g. gains too fast for the control period
        return FitPoint(scale, float("nan"), "", "", float("nan"), 0,
                        time.perf_counter() - start, f"{type(exc).__name__}: {exc}"), None
    b = result.binding
    return FitPoint(scale, float(result.dlcc), b.constraint, b.joint, float(b.time),
                    int(result.simulations), time.perf_counter() - start), result


def sweep(case: Case, scales, tol: float = 0.02, **search_options) -> list[FitPoint]:
    """DLCC at each of ``scales`` (for a figure of DLCC against the weight scale)."""
    return [dlcc_at(case, s, tol, **search_options)[0] for s in scales]


def fit_weight_scale(case: Case, target: float, *, tol: float = 0.02, ftol: float | None = None,
                     scale0: float = 1.0, factor: float = 2.0, scale_range=(1e-3, 1e3),
                     xtol: float = 1e-3, max_searches: int = 16, progress=None,
                     **search_options) -> WeightFit:
    """The R scale at which the DLCC of ``case`` equals ``target`` kg (see the module docstring).

    Args:
        case: the problem, everything but the weight scale fixed.
        target: the DLCC to reproduce (kg).
        tol: each DLCC search's tolerance (kg).
        ftol: stop when a search's DLCC is within this of the target (kg); default ``tol``.
        scale0: first scale tried. factor: first bracketing step (a factor on the scale, > 1).
        scale_range: the scales the bracket may reach (R within three decades of the case's R
            by default); no crossing inside it is reported as unreachable.
        xtol: stop when the bracket is narrower than this in log(scale).
        max_searches: cap on DLCC searches.
        progress: optional callable(FitPoint) after each search.
    """
    if not (np.isfinite(target) and target > 0):
        raise SearchError(f"the target DLCC must be a positive mass in kg, got {target}")
    lo_u, hi_u = (float(np.log(x)) for x in scale_range)
    if not (factor > 1 and lo_u <= np.log(scale0) <= hi_u):
        raise SearchError(f"factor must be > 1 and scale0 inside scale_range, got {factor}, "
                          f"{scale0} and {scale_range}")
    ftol = tol if ftol is None else ftol
    start = time.perf_counter()
    curve: list[FitPoint] = []
    results: dict[float, DLCCResult] = {}

    def evaluate(u: float) -> FitPoint:
        if len(curve) >= max_searches:
            raise SearchError(f"the weight fit did not converge within {max_searches} DLCC "
                              "searches; raise max_searches or ftol")
        point, result = dlcc_at(case, float(np.exp(u)), tol, **search_options)
        curve.append(point)
        if result is not None:
            results[point.scale] = result
        if progress:
            progress(point)
        return point

    def done(point: FitPoint, status: str, message: str, bracket=None) -> WeightFit:
        return WeightFit(case.name, target, point.scale, point.dlcc, status, message, bracket,
                         len(curve), time.perf_counter() - start, tol, curve,
                         results.get(point.scale))

    def g(point: FitPoint) -> float:
        return point.dlcc - target

    u, step = float(np.log(scale0)), float(np.log(factor))
    first = evaluate(u)
    if first.reason:
        return done(first, "unreachable", f"the first scale {scale0:g} cannot run: {first.reason}")
    if abs(g(first)) <= ftol:
        return done(first, "converged", "the first scale meets the target")
    direction = 1.0 if g(first) > 0 else -1.0  # larger R lowers the DLCC
    last, flat = first, 0
    while True:
        if u == (hi_u if direction > 0 else lo_u):
            best = min(curve, key=lambda p: abs(g(p)) if not p.reason else np.inf)
            return done(best, "unreachable",
                        f"no crossing of {target} kg for scales in [{scale_range[0]:g}, "
                        f"{scale_range[1]:g}]: the closest is {best.dlcc:.3f} kg at scale "
                        f"{best.scale:.4g} (bound by {best.binding})")
        u = float(np.clip(u + direction * step, lo_u, hi_u))
        point = evaluate(u)
        if point.reason:
            return done(min(curve, key=lambda p: abs(g(p)) if not p.reason else np.inf),
                        "unreachable", f"scale {point.scale:.4g} cannot run ({point.reason}); "
                        f"the DLCC did not cross {target} kg before it")
        if abs(g(point)) <= ftol:
            return done(point, "converged", "met while bracketing")
        if np.sign(g(point)) != np.sign(g(last)):
            break
        if direction < 0 and point.dlcc <= last.dlcc + ftol:
            flat += 1
            if flat >= 2:
                best = max(curve, key=lambda p: p.dlcc if not p.reason else -np.inf)
                return done(best, "unreachable",
                            f"the DLCC stops growing as R shrinks: at most {best.dlcc:.3f} kg "
                            f"(scale {best.scale:.4g}, bound by {best.binding}) < target "
                            f"{target} kg")
        else:
            flat = 0
        last, step = point, 2 * step
    # Illinois regula falsi on (log scale, DLCC - target)
    a, b = (last, point)
    ua, ub = np.log(a.scale), np.log(b.scale)
    ga, gb = g(a), g(b)
    while abs(ub - ua) > xtol:
        c = (ua * gb - ub * ga) / (gb - ga)
        lo, hi = min(ua, ub), max(ua, ub)
        c = float(np.clip(c, lo + 0.02 * (hi - lo), hi - 0.02 * (hi - lo)))
        pc = evaluate(c)
        if pc.reason:
            raise SearchError(f"scale {pc.scale:.4g} inside the bracket cannot run: {pc.reason}")
        gc = g(pc)
        if abs(gc) <= ftol:
            return done(pc, "converged", "regula falsi", _bracket(a, b, target))
        if np.sign(gc) != np.sign(gb):
            a, ua, ga = b, ub, gb
        else:
            ga /= 2  # Illinois: the end kept twice has its weight halved
        b, ub, gb = pc, c, gc
    best = min((a, b), key=lambda p: abs(g(p)))
    return done(best, "bracket", f"bracket narrower than {xtol:g} in log(scale)",
                _bracket(a, b, target))


def _bracket(a: FitPoint, b: FitPoint, target: float) -> tuple[float, float]:
    above, below = (a, b) if a.dlcc > target else (b, a)
    return (above.scale, below.scale)


MARKERS = {"torque": ("o", "tab:red"), "tracking": ("s", "tab:blue"), "zmp": ("^", "tab:green"),
           "stability": ("x", "black")}


def plot_fit(fit: WeightFit, *, ax=None, points=(), label: str | None = None):
    """DLCC against the weight scale: the fit's evaluations (and extra ``points``, e.g. from
    :func:`sweep`), marked by binding constraint; the target and the fitted scale."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4))
    every = sorted([p for p in (*fit.curve, *points) if not p.reason], key=lambda p: p.scale)
    ax.plot([p.scale for p in every], [p.dlcc for p in every], "-", color="0.6", lw=1, zorder=1)
    for name in sorted({p.binding for p in every}):
        marker, color = MARKERS.get(name, ("D", "tab:purple"))
        sel = [p for p in every if p.binding == name]
        ax.scatter([p.scale for p in sel], [p.dlcc for p in sel], marker=marker, color=color,
                   label=f"bound by {name}", zorder=2)
    ax.axhline(fit.target, color="k", ls="--", lw=1, label=label or f"paper: {fit.target:g} kg")
    ax.axvline(fit.scale, color="k", ls=":", lw=1,
               label=f"fit ({fit.status}): R x {fit.scale:.3g} -> {fit.dlcc:.2f} kg")
    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_formatter(FuncFormatter(lambda v, _: ""))
    ax.set_xlabel("weight scale (R / R_Bryson)")
    ax.set_ylabel("DLCC (kg)")
    ax.set_title(f"{fit.case}: DLCC against the weight scale")
    ax.legend(fontsize=8)
    return ax


# ============================================================ the paper's other observations

NEAR_S = 0.5  # s: "near t = 4 s" means within this
BEGINNING = 0.1  # fraction of the task: "at the beginning of the motion"
LOADED = 0.1  # a motor whose peak |tau| / limit is below this fraction of the largest is not judged
AT_REST = 0.01  # fraction of the run's largest joint speed: "zero" joint velocity


def predictions(case: Case, result: DLCCResult) -> list[dict]:
    """The paper's observations that the fit did not use, against the run at the DLCC.

    ``case``: a paper case (its name starts with ``sixr`` or ``mobile``); ``result``: its DLCC
    search. Returns dicts {statement, paper, ours, agree, reason} (str, str, str, bool, str);
    ``reason`` says why a disagreement happens ("" when they agree).

    How each is judged: the binding constraint agrees when it is torque or tracking; "near
    t = 4 s" is within NEAR_S; "at the beginning" is within the first BEGINNING of the task, for
    every motor whose peak |tau| / limit is at least LOADED times the largest; "zero" joint
    velocity is below AT_REST times the run's largest joint speed.
    """
    run = result.at_dlcc.result if result.at_dlcc is not None else None
    if run is None:
        raise SearchError(f"{case.name}: no run at the DLCC to compare (the search found none "
                          "feasible)")
    kind = "sixr" if case.name.startswith("sixr") else "mobile" if case.name.startswith(
        "mobile") else None
    if kind is None:
        raise SearchError(f"predictions are for the paper's cases (sixr, mobile), got {case.name}")
    rows = [_binding(result, kind)]
    if kind == "sixr":
        rows += [_most_loaded(run, case), _rest_at_ends(run, case)]
    else:
        rows += [_largest_error(run, case), _zmp_inside(run)]
    return rows


def _row(statement, paper, ours, agree, reason) -> dict:
    return {"statement": statement, "paper": paper, "ours": ours, "agree": bool(agree),
            "reason": "" if agree else reason}


def _binding(result: DLCCResult, kind: str) -> dict:
    b = result.binding
    ours = str(b)
    agree = b.constraint in ("torque", "tracking")
    reason = (f"the {b.constraint} constraint binds first: with our assumed "
              + ("base geometry (castor, heights)" if b.constraint == "zmp" else "model")
              + " it is tighter than torque and tracking")
    paper = ("torque and tracking constraints" if kind == "sixr"
             else "torque and tracking constraints (the ZMP stays inside)")
    return _row("the DLCC is bound by the torque or the tracking constraint", paper, ours, agree,
                reason)


def torque_use(run) -> tuple[np.ndarray, np.ndarray]:
    """Per joint: the largest |tau| / envelope bound on its side, and its time (s)."""
    use = np.where(run.tau >= 0, run.tau / np.maximum(run.upper, 1e-12),
                   run.tau / np.minimum(run.lower, -1e-12))
    k = np.argmax(use, axis=0)
    return use[k, range(use.shape[1])], run.t[k]


def _most_loaded(run, case: Case) -> dict:
    frac, when = torque_use(run)
    names = case.robot.motors.names
    duration = float(run.t[-1])
    loaded = frac >= LOADED * frac.max()  # a motor that barely works peaks anywhere
    early = when <= BEGINNING * duration
    ours = ", ".join(f"{n} {f:.2f} at {t:.2f} s" for n, f, t in zip(names, frac, when))
    late = [f"{n} ({f:.2f}) peaks at {t:.2f} s" for n, f, t, e, w in
            zip(names, frac, when, early, loaded) if w and not e]
    return _row("the motors are most loaded (largest |tau| / limit) at the beginning of the motion",
                "at the beginning (t ~ 0)", ours, bool(early[loaded].all()),
                f"{'; '.join(late)}: after the first {BEGINNING:.0%} of the task")


def _rest_at_ends(run, case: Case) -> dict:
    ic = case.robot.ic
    speed = np.abs(run.v[:, ic])
    start, end, peak = speed[0].max(), speed[-1].max(), speed.max()
    agree = max(start, end) <= AT_REST * peak
    ours = (f"max |qdot| {start:.2e} rad/s at t = 0 and {end:.2e} rad/s at t = {run.t[-1]:.2f} s "
            f"(peak {peak:.3f} rad/s)")
    return _row("the joint velocities are zero at both ends", "zero at t = 0 and t = 10 s", ours,
                agree, f"a joint still moves at an end (above {AT_REST:.0%} of the peak speed): "
                "the closed loop lags the desired motion")


def square_side(point) -> str:
    """Which side of the paper's square the point lies nearest: upper, right, lower or left."""
    from .paper import MOBILE_SIDE, MOBILE_UPPER_LEFT

    x0, y0 = MOBILE_UPPER_LEFT
    x, y = point[0], point[1]
    d = {"upper": abs(y - y0), "right": abs(x - (x0 + MOBILE_SIDE)),
         "lower": abs(y - (y0 - MOBILE_SIDE)), "left": abs(x - x0)}
    return min(d, key=d.get)


def _largest_error(run, case: Case) -> dict:
    k = int(np.argmax(run.error))
    t, side = float(run.t[k]), square_side(run.x_des[k])
    near = np.abs(run.t - 4.0) <= NEAR_S
    j = int(np.flatnonzero(near)[np.argmax(run.error[near])])
    agree = abs(t - 4.0) <= NEAR_S and side == "upper"
    ours = f"{run.error[k] * 1e3:.2f} mm at t = {t:.3f} s on the {side} side"
    reason = (f"our largest error is {abs(t - 4.0):.2f} s from t = 4 s, on the {side} side"
              f"{_when(run, case, k)}; near t = 4 s (+-{NEAR_S:g} s) it reaches "
              f"{run.error[j] * 1e3:.2f} mm at t = {run.t[j]:.3f} s ({square_side(run.x_des[j])} "
              "side)")
    return _row("the largest tracking error occurs near t = 4 s, on the upper side of the square",
                "near t = 4 s, upper side", ours, agree, reason)


def _when(run, case: Case, k: int) -> str:
    """What the desired motion does at sample k: the corner it follows, or its speed."""
    from .paper import MOBILE_TASKS, mobile_path

    task = next((name for name in MOBILE_TASKS if case.name.endswith(name)), "rest_to_rest")
    path = mobile_path(task, blend=0.0)  # sharp corners: the speed is the law's dl/dt
    corners, speeds = path.starts[1:], path.corner_speeds
    after = run.t[k] - corners
    i = int(np.argmin(np.where(after >= -0.1, after, np.inf)))
    if -0.1 <= after[i] <= NEAR_S and speeds[i] > 0:
        fastest = ", the fastest" if speeds[i] == speeds.max() else ""
        return (f", {after[i]:.2f} s after the {task} timing reaches the corner at t = "
                f"{corners[i]:.2f} s (dl/dt = {speeds[i]:.2f} m/s there{fastest})")
    h = run.t[1] - run.t[0]
    v = np.gradient(run.x_des[:, :2], h, axis=0)
    a = np.gradient(v, h, axis=0)
    return (f", while the {task} timing moves the tip at {np.linalg.norm(v[k]):.2f} m/s and "
            f"{np.linalg.norm(a[k]):.2f} m/s^2")


def _zmp_inside(run) -> dict:
    if run.zmp_margin is None:
        return _row("the ZMP stays inside the support polygon", "inside (stability guaranteed)",
                    "not computed", False, "the run has no contacts")
    j = int(np.argmin(run.zmp_margin))
    m = float(run.zmp_margin[j])
    return _row("the ZMP stays inside the support polygon", "inside (stability guaranteed)",
                f"smallest margin {m * 1e3:.1f} mm at t = {run.t[j]:.3f} s", m > 0,
                "the ZMP leaves the wheel/castor triangle")
