"""Timing laws and piecewise-linear paths (Cartesian or joint space), with exact derivatives.

A path's ``timing`` says how its timing law is applied:

* ``"per_segment"``: every segment rest to rest with its own duration (the path stops at each
  corner);
* ``"perimeter"``: one law over the whole path in arc length, s(t / T) the fraction of the total
  length covered; the path does not stop at its corners. Where two segments meet at an angle the
  velocity direction jumps: with ``blend = 0`` the desired velocity has a step there (its size the
  corner speed times 2 sin(angle / 2)) and the desired acceleration is finite on each side (at
  the corner's own sample: the segment being entered). With ``blend = b > 0`` each inner corner
  is rounded: with l the arc length and l_j the corner's, the path is
  p(l) = p_0 + l u_0 + sum_j R_b(l - l_j) (u_j - u_{j-1})  (u_j: unit direction of segment j),
  where the sharp polygon has R(d) = max(d, 0) and the blend a C2 ramp equal to it for |d| >= b
  (R' a quintic smoothstep over [-b, b]). The path is the polygon outside +-b of arc length round
  each corner, cuts the corner by 0.156 b |u_j - u_{j-1}| (0.22 b at a right angle), and its
  velocity is continuous; l(t) keeps the law, so the speed along the path is only approximately
  dl/dt inside a blend.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from ..errors import TaskError
from ..rootfind import root


@dataclass(frozen=True)
class Quintic:
    """Rest-to-rest s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5: zero velocity and acceleration at ends."""

    name = "quintic"

    def __call__(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """s, ds/dtau, d2s/dtau2 for tau in [0, 1]."""
        t = np.clip(tau, 0.0, 1.0)
        return (t**3 * (10 - 15 * t + 6 * t**2), 30 * t**2 * (1 - t) ** 2,
                60 * t * (1 - t) * (1 - 2 * t))


@dataclass(frozen=True)
class Trapezoid:
    """Constant acceleration for a fraction ``blend`` of the time, cruise, constant deceleration."""

    blend: float = 0.25
    name = "trapezoid"

    def __post_init__(self):
        if not 0 < self.blend <= 0.5:
            raise TaskError(f"trapezoid blend must be in (0, 0.5], got {self.blend}")

    def __call__(self, tau):
        t = np.clip(tau, 0.0, 1.0)
        b = self.blend
        peak = 1.0 / (1.0 - b)  # cruise speed in ds/dtau
        acc = peak / b
        s = np.where(t < b, acc * t**2 / 2,
                     np.where(t <= 1 - b, peak * (t - b / 2), 1 - acc * (1 - t) ** 2 / 2))
        ds = np.where(t < b, acc * t, np.where(t <= 1 - b, peak, acc * (1 - t)))
        dds = np.where(t < b, acc, np.where(t <= 1 - b, 0.0, -acc))
        return s, ds, dds


@dataclass(frozen=True)
class OutAndBack:
    """Out to the far end and back: the fraction (1 - cos(2 pi psi)) / 2 of the segment, with
    psi = s + beta s (1 - s), s = ``law``(tau), and beta such that psi = 1/2 at s = ``turn``.

    On a one-segment path the point reaches the far end when s = ``turn``, with zero velocity and
    a finite acceleration (it turns round there), and is back at the start at s = 1. Position,
    velocity and acceleration are smooth; with the quintic, velocity and acceleration are zero at
    both ends. ``turn`` = 1/2 (beta = 0) is the plain 1 - cos(2 pi s) profile; psi stays monotone
    for ``turn`` in [1 - 1/sqrt(2), 1/sqrt(2)] (|beta| <= 1).
    """

    law: object = Quintic()
    turn: float = 0.5
    name = "out_and_back"

    def __post_init__(self):
        if not 1 - np.sqrt(0.5) <= self.turn <= np.sqrt(0.5):
            raise TaskError(f"out-and-back turn must be in [0.293, 0.707], got {self.turn}")

    @property
    def beta(self) -> float:
        return (0.5 - self.turn) / (self.turn * (1 - self.turn))

    def __call__(self, tau):
        s, ds, dds = self.law(tau)
        b = self.beta
        psi, dpsi = s + b * s * (1 - s), 1 + b * (1 - 2 * s)
        p1, p2 = dpsi * ds, -2 * b * ds**2 + dpsi * dds  # d psi / d tau, d2 psi / d tau2
        c, sn = np.cos(2 * np.pi * psi), np.sin(2 * np.pi * psi)
        return (1 - c) / 2, np.pi * sn * p1, 2 * np.pi**2 * c * p1**2 + np.pi * sn * p2


MAX_SAMPLES = 10**8  # a time grid longer than this is an input error (800 MB of times alone)
TIMING_LAWS = {"quintic": Quintic, "trapezoid": Trapezoid}
# spline: joint tasks only (SplinePath); profile: a speed along the path (profile.SpeedProfile)
TimingName = Literal["quintic", "trapezoid", "spline", "profile"]
PathTiming = Literal["per_segment", "perimeter"]


def timing_law(name: str, **options):
    if name not in TIMING_LAWS:
        raise TaskError(f"unknown timing law '{name}'; choose one of {', '.join(TIMING_LAWS)}")
    return TIMING_LAWS[name](**options)


class _Segments:
    """A path timed in consecutive segments of ``durations`` (s)."""

    @property
    def duration(self) -> float:
        return float(self.durations.sum())

    @property
    def starts(self) -> np.ndarray:
        """Each segment's start time (s)."""
        return np.concatenate([[0.0], np.cumsum(self.durations)[:-1]])


@dataclass(frozen=True)
class PiecewisePath(_Segments):
    """Straight segments between points, timed by a law (see the module docstring for ``timing``).

    Attributes:
        points: (k+1, d) corner points (m for Cartesian paths, rad for joint paths).
        durations: (k,) time of each segment (s). With ``timing="perimeter"`` only their sum (the
            total time) is used: they are replaced by the times the law takes between corners.
        law: the timing law (of every segment, or of the whole path in arc length).
        timing: ``"per_segment"`` (rest to rest on each segment) or ``"perimeter"``.
        blend: with ``"perimeter"``, the half-width (in arc length, m or rad) of the rounding of
            every inner corner; 0 keeps the sharp corners (a step in the velocity).
    """

    points: np.ndarray
    durations: np.ndarray
    law: object = Quintic()
    timing: PathTiming = "per_segment"
    blend: float = 0.0

    def __post_init__(self):
        points = np.atleast_2d(np.asarray(self.points, float))
        durations = np.atleast_1d(np.asarray(self.durations, float))
        if points.shape[0] < 2:
            raise TaskError("a path needs at least two points")
        if not np.isfinite(points).all():
            raise TaskError(f"path points must be finite numbers, got {points.tolist()}")
        if durations.shape != (points.shape[0] - 1,):
            raise TaskError(f"{points.shape[0] - 1} segments need as many durations, "
                            f"got {durations.size}")
        if not np.all(np.isfinite(durations)) or np.any(durations <= 0):
            raise TaskError(f"segment durations must be positive, got {durations.tolist()} s")
        if self.timing not in get_args(PathTiming):
            raise TaskError(f"unknown timing '{self.timing}'; choose one of "
                            f"{', '.join(get_args(PathTiming))}")
        if self.timing == "perimeter":
            lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
            if np.any(lengths <= 0):
                raise TaskError("two consecutive points coincide; remove the repeated point")
            durations = durations.sum() * np.diff(_corner_fractions(self.law, lengths))
            if not 0 <= self.blend <= lengths.min() / 2:
                raise TaskError(f"corner blend must be in [0, {lengths.min() / 2:g}] (half the "
                                f"shortest segment), got {self.blend}")
        elif self.blend:
            raise TaskError("a corner blend needs timing='perimeter' (per-segment paths stop at "
                            "their corners)")
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "durations", durations)

    def __call__(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration at times ``t`` (s); each (len(t), d).

        At a corner's own time the segment being entered gives the velocity and acceleration.
        """
        t = np.atleast_1d(np.asarray(t, float))
        if self.timing == "perimeter":
            return self._perimeter(t)
        seg = np.clip(np.searchsorted(self.starts, t, side="right") - 1, 0, len(self.durations) - 1)
        T = self.durations[seg]
        s, ds, dds = self.law((t - self.starts[seg]) / T)
        delta = self.points[seg + 1] - self.points[seg]
        return (self.points[seg] + s[:, None] * delta, (ds / T)[:, None] * delta,
                (dds / T**2)[:, None] * delta)

    def _perimeter(self, t):
        deltas = np.diff(self.points, axis=0)
        lengths = np.linalg.norm(deltas, axis=1)
        u = deltas / lengths[:, None]
        total, T = lengths.sum(), self.duration
        s, ds, dds = self.law(t / T)
        arc, arc_d, arc_dd = s * total, ds * total / T, dds * total / T**2
        R, R1, R2 = _ramp(arc[:, None] - np.cumsum(lengths)[None, :-1], self.blend)
        du = np.diff(u, axis=0)
        direction = u[0] + R1 @ du
        return (self.points[0] + arc[:, None] * u[0] + R @ du, arc_d[:, None] * direction,
                arc_dd[:, None] * direction + (arc_d**2)[:, None] * (R2 @ du))

    @property
    def corner_speeds(self) -> np.ndarray:
        """Speed at each inner corner's time (m/s or rad/s): zero for per-segment timing, the
        law's dl/dt for a sharp perimeter corner, |u_in + u_out| / 2 times it on a blended one."""
        if self.timing == "per_segment":
            return np.zeros(len(self.durations) - 1)
        return np.linalg.norm(self(self.starts[1:])[1], axis=1)


@dataclass(frozen=True)
class SplinePath(_Segments):
    """One quintic spline through ``points`` at the times 0, cumsum(``durations``), at rest at
    both ends (zero velocity and acceleration): C4, with simple knots at the inner points. Two
    points give the quintic rest-to-rest law; a quintic spline with knots at (a subset of) these
    times is reproduced exactly (``dlcc optimize`` writes its motion so).

    Attributes:
        points: (k+1, d) positions (rad for a joint path) passed at those times.
        durations: (k,) time between consecutive points (s).
    """

    points: np.ndarray
    durations: np.ndarray

    def __post_init__(self):
        from scipy.interpolate import make_interp_spline

        points = np.atleast_2d(np.asarray(self.points, float))
        durations = np.atleast_1d(np.asarray(self.durations, float))
        if points.shape[0] < 2 or not np.isfinite(points).all():
            raise TaskError("a spline path needs at least two points of finite numbers")
        if durations.shape != (points.shape[0] - 1,) or not np.all(np.isfinite(durations)) \
                or np.any(durations <= 0):
            raise TaskError(f"{points.shape[0] - 1} segments need as many positive durations, "
                            f"got {durations.tolist()} s")
        rest = [(1, np.zeros(points.shape[1])), (2, np.zeros(points.shape[1]))]
        times = np.r_[0.0, np.cumsum(durations)]
        spline = make_interp_spline(times, points, k=5, bc_type=(rest, rest))
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "durations", durations)
        object.__setattr__(self, "_splines", (spline, spline.derivative(1), spline.derivative(2)))

    def __call__(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration at times ``t`` (s), held at rest outside the path."""
        t = np.atleast_1d(np.asarray(t, float))
        inside = ((t >= 0) & (t <= self.duration))[:, None]
        q, v, a = (s(np.clip(t, 0.0, self.duration)) for s in self._splines)
        return q, np.where(inside, v, 0.0), np.where(inside, a, 0.0)


def _ramp(d: np.ndarray, b: float):
    """max(d, 0) and its derivatives (b = 0), or its C2 rounding over |d| < b (see the module)."""
    if b == 0:
        return np.maximum(d, 0.0), (d >= 0).astype(float), np.zeros_like(d)
    x = np.clip((d + b) / (2 * b), 0.0, 1.0)
    inside = 2 * b * x**4 * (2.5 - 3 * x + x**2)
    R = np.where(d >= b, d, inside)
    return R, x**3 * (10 - 15 * x + 6 * x**2), 30 * x**2 * (1 - x) ** 2 / (2 * b)


def _corner_fractions(law, lengths: np.ndarray) -> np.ndarray:
    """tau in [0, 1] at which an arc-length law reaches each corner (0 and 1 included)."""

    targets = np.cumsum(lengths)[:-1] / lengths.sum()
    s_end = float(law(np.array([1.0]))[0][0])
    if abs(s_end - 1.0) > 1e-12:
        raise TaskError(f"a perimeter timing law must end at s = 1, got {s_end}")
    taus = [root(lambda tau, c=c: float(law(np.array([tau]))[0][0]) - c, 0.0, 1.0, xtol=1e-15)
            for c in targets]
    return np.array([0.0, *taus, 1.0])


def line(p0, pf, duration: float, law=Quintic()) -> PiecewisePath:
    """Straight line p0 -> pf in ``duration`` s, rest to rest."""
    return PiecewisePath(np.array([p0, pf]), np.array([duration]), law)


def polygon(corners, duration: float, law=Quintic(), closed: bool = True,
            timing: PathTiming = "per_segment", blend: float = 0.0) -> PiecewisePath:
    """Through ``corners`` (and back to the first if closed) in ``duration`` s.

    ``timing="per_segment"``: each side rest to rest, side times proportional to length;
    ``"perimeter"``: one law in arc length over the whole path (no stops at the corners), inner
    corners rounded over +-``blend`` of arc length (module docstring).
    """
    points = np.asarray(corners, float)
    if closed:
        points = np.vstack([points, points[:1]])
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    if np.any(lengths <= 0):
        raise TaskError("two consecutive corners coincide; remove the repeated point")
    return PiecewisePath(points, duration * lengths / lengths.sum(), law, timing, blend)


def waypoints(points, durations, law=Quintic()) -> PiecewisePath:
    """Through ``points`` with the given segment ``durations`` (s)."""
    return PiecewisePath(np.asarray(points, float), np.asarray(durations, float), law)


def square(upper_left, side: float, duration: float, clockwise: bool = True,
           law=Quintic(), timing: PathTiming = "per_segment", blend: float = 0.0) -> PiecewisePath:
    """A square in the horizontal plane from its upper-left corner (larger y), ``side`` > 0 m.

    ``timing``: ``"per_segment"`` (each side rest to rest in a quarter of the time) or
    ``"perimeter"`` (one law in arc length round the whole square), see :func:`polygon`.
    """
    if not (np.isfinite(side) and side > 0):
        raise TaskError(f"a square's side must be a positive length in m, got {side}")
    x, y = upper_left[0], upper_left[1]
    corners = [(x, y), (x + side, y), (x + side, y - side), (x, y - side)]
    if not clockwise:
        corners = [corners[0], corners[3], corners[2], corners[1]]
    return polygon(np.array(corners), duration, law, timing=timing, blend=blend)


def time_grid(duration: float, dt: float) -> np.ndarray:
    """Samples 0, dt, ..., duration (s); ``duration`` must be a whole number of steps."""
    if not (np.isfinite(dt) and dt > 0 and np.isfinite(duration) and duration > 0):
        raise TaskError(f"duration {duration} s and step {dt} s must be positive and finite")
    n = int(round(duration / dt))
    if n < 1:
        raise TaskError(f"duration {duration} s is shorter than one step of {dt} s")
    if n > MAX_SAMPLES:
        raise TaskError(f"{duration} s in steps of {dt} s is {n:.3g} samples, more than "
                        f"{MAX_SAMPLES:.0e}; shorten the duration or lengthen the step")
    if abs(n * dt - duration) > 1e-9 * duration:
        raise TaskError(f"duration {duration} s is not a whole number of steps of {dt} s")
    return np.linspace(0.0, duration, n + 1)
