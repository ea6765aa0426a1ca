"""A bracketed scalar root, without scipy.optimize (whose import alone costs 0.6 s)."""

from __future__ import annotations

import math


def root(f, a: float, b: float, xtol: float = 1e-12, max_iter: int = 200) -> float:
    """x in [a, b] with f(x) = 0, for f(a) and f(b) of opposite signs (or one of them zero).

    Illinois regula falsi (the end kept twice has its weight halved): superlinear (order about
    1.44) on smooth functions; a step that round-off puts outside the bracket bisects instead.
    """
    fa, fb = f(a), f(b)
    if fa == 0:
        return a
    if fb == 0:
        return b
    if math.copysign(1.0, fa) == math.copysign(1.0, fb):
        raise ValueError(f"root: f({a}) = {fa} and f({b}) = {fb} have the same sign")
    side = 0
    for _ in range(max_iter):
        width = abs(b - a)
        if width <= xtol:
            break
        x = (a * fb - b * fa) / (fb - fa)
        if not min(a, b) < x < max(a, b):
            x = (a + b) / 2
        fx = f(x)
        if fx == 0:
            return x
        if math.copysign(1.0, fx) == math.copysign(1.0, fb):
            b, fb = x, fx
            if side == -1:
                fa /= 2  # Illinois: the end kept twice loses half its weight
            side = -1
        else:
            a, fa = x, fx
            if side == 1:
                fb /= 2
            side = 1
    return (a + b) / 2 if abs(fa) > 0 and abs(fb) > 0 else (a if fa == 0 else b)
