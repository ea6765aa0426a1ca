"""The bracketed root finder that replaces scipy.optimize.brentq."""

import numpy as np
import pytest

from dlcc_pin.rootfind import root


@pytest.mark.parametrize("f,a,b,x", [(lambda x: x**3 - 2, 0.0, 2.0, 2 ** (1 / 3)),
                                     (np.cos, 0.0, 3.0, np.pi / 2),
                                     (lambda x: np.tanh(50 * (x - 0.3)), 0.0, 1.0, 0.3),
                                     (lambda x: x - 1.0, 1.0, 5.0, 1.0)])
def test_bracketed_root_is_found_faster_than_bisection(f, a, b, x):
    calls = []
    assert root(lambda t: calls.append(t) or f(t), a, b, xtol=1e-13) == pytest.approx(x, abs=1e-12)
    assert len(calls) < np.log2((b - a) / 1e-13)  # bisection's count to the same width


def test_a_bracket_without_a_sign_change_is_refused():
    with pytest.raises(ValueError, match="same sign"):
        root(np.cos, 2.0, 3.0)
