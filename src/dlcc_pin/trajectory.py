"""Timing laws and piecewise-linear paths (Cartesian or joint space), with exact derivatives."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from .errors import TaskError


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


TIMING_LAWS = {"quintic": Quintic, "trapezoid": Trapezoid}
TimingName = Literal["quintic", "trapezoid"]


def timing_law(name: str, **options):
    if name not in TIMING_LAWS:
        raise TaskError(f"unknown timing law '{name}'; choose one of {', '.join(TIMING_LAWS)}")
    return TIMING_LAWS[name](**options)


@dataclass(frozen=True)
class PiecewisePath:
    """Straight segments between points, each traversed rest to rest by a timing law.

    Attributes:
        points: (k+1, d) corner points (m for Cartesian paths, rad for joint paths).
        durations: (k,) time of each segment (s).
        law: the timing law of every segment.
    """

    points: np.ndarray
    durations: np.ndarray
    law: object = Quintic()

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
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "durations", durations)

    @property
    def duration(self) -> float:
        return float(self.durations.sum())

    @property
    def starts(self) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum(self.durations)[:-1]])

    def __call__(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration at times ``t`` (s); each (len(t), d)."""
        t = np.atleast_1d(np.asarray(t, float))
        seg = np.clip(np.searchsorted(self.starts, t, side="right") - 1, 0, len(self.durations) - 1)
        T = self.durations[seg]
        s, ds, dds = self.law((t - self.starts[seg]) / T)
        delta = self.points[seg + 1] - self.points[seg]
        return (self.points[seg] + s[:, None] * delta, (ds / T)[:, None] * delta,
                (dds / T**2)[:, None] * delta)


def line(p0, pf, duration: float, law=Quintic()) -> PiecewisePath:
    """Straight line p0 -> pf in ``duration`` s, rest to rest."""
    return PiecewisePath(np.array([p0, pf]), np.array([duration]), law)


def polygon(corners, duration: float, law=Quintic(), closed: bool = True) -> PiecewisePath:
    """Through ``corners`` (and back to the first if closed), segment times proportional to length."""
    points = np.asarray(corners, float)
    if closed:
        points = np.vstack([points, points[:1]])
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    if np.any(lengths <= 0):
        raise TaskError("two consecutive corners coincide; remove the repeated point")
    return PiecewisePath(points, duration * lengths / lengths.sum(), law)


def waypoints(points, durations, law=Quintic()) -> PiecewisePath:
    """Through ``points`` with the given segment ``durations`` (s)."""
    return PiecewisePath(np.asarray(points, float), np.asarray(durations, float), law)


def square(upper_left, side: float, duration: float, clockwise: bool = True,
           law=Quintic()) -> PiecewisePath:
    """A square in the horizontal plane from its upper-left corner (larger y), equal side times."""
    x, y = upper_left[0], upper_left[1]
    corners = [(x, y), (x + side, y), (x + side, y - side), (x, y - side)]
    if not clockwise:
        corners = [corners[0], corners[3], corners[2], corners[1]]
    return polygon(np.array(corners), duration, law)


def time_grid(duration: float, dt: float) -> np.ndarray:
    """Samples 0, dt, ..., duration (s); ``duration`` must be a whole number of steps."""
    if not (np.isfinite(dt) and dt > 0 and np.isfinite(duration) and duration > 0):
        raise TaskError(f"duration {duration} s and step {dt} s must be positive and finite")
    n = int(round(duration / dt))
    if n < 1:
        raise TaskError(f"duration {duration} s is shorter than one step of {dt} s")
    if abs(n * dt - duration) > 1e-9 * duration:
        raise TaskError(f"duration {duration} s is not a whole number of steps of {dt} s")
    return np.linspace(0.0, duration, n + 1)
