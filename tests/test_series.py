"""Power-series SDRE: convergence order, first-order term, state-dependent B, splits."""

import numpy as np
import pytest

from dlcc_pin.control.riccati import care_g
from dlcc_pin.control.series import SeriesSolution
from dlcc_pin.control.split import _assemble, compact_split, exact_split
from dlcc_pin.errors import ControllerError


def one_direction(rng, n=4, with_dG=True):
    A0 = rng.normal(size=(n, n))
    B = rng.normal(size=(n, 2))
    dA = rng.normal(size=(n, n))
    Bd = rng.normal(size=(n, 2)) if with_dG else np.zeros((n, 2))
    G0, dG = B @ B.T, Bd @ Bd.T  # G0 + eps dG stays positive semi-definite
    V = np.concatenate([dA.ravel(), dG.ravel()])[:, None]
    norm = np.linalg.norm(V)
    return _assemble(A0, G0, V / norm, (1.0, 1.0), "test"), A0, G0, dA, dG, norm


@pytest.mark.parametrize("with_dG", [False, True])
def test_error_shrinks_like_eps_to_order_plus_one(rng, with_dG):
    split, A0, G0, dA, dG, norm = one_direction(rng, with_dG=with_dG)
    Q = np.eye(4)
    eps = np.array([4e-2, 2e-2, 1e-2, 5e-3])
    exact = [care_g(A0 + e * dA, G0 + e * dG, Q) for e in eps]
    for order in (1, 2, 3):
        sol = SeriesSolution(split, Q, order)
        errors = [np.linalg.norm(sol.evaluate(np.array([e * norm]))[0] - X)
                  for e, X in zip(eps, exact)]
        slope = np.polyfit(np.log(eps), np.log(errors), 1)[0]
        assert abs(slope - (order + 1)) < 0.3, (order, slope)


def test_first_and_second_terms_are_derivatives_of_X(rng):
    split, A0, G0, dA, dG, norm = one_direction(rng)
    Q = np.eye(4)
    sol = SeriesSolution(split, Q, 2)
    h = 1e-3

    def X(e):  # only e >= 0 keeps G0 + e dG positive semi-definite
        return care_g(A0 + e * dA, G0 + e * dG, Q)

    X0, X1, X2, X3 = X(0), X(h), X(2 * h), X(3 * h)
    d1 = (-11 * X0 + 18 * X1 - 9 * X2 + 2 * X3) / (6 * h)  # one-sided, O(h^3)
    d2 = (2 * X0 - 5 * X1 + 4 * X2 - X3) / h**2  # one-sided, O(h^2)
    L1 = sol.stacks[0][0].reshape(4, 4) * norm
    L2 = sol.stacks[1][0].reshape(4, 4) * norm**2
    assert np.allclose(L1, d1, rtol=1e-5, atol=1e-5)
    assert np.allclose(2 * L2, d2, rtol=1e-3, atol=1e-3)


def test_multivariate_series_matches_exact_for_small_variations(rng):
    n = 4
    A0, B = rng.normal(size=(n, n)), rng.normal(size=(n, 2))
    samples_A = np.array([A0 + 0.002 * rng.normal(size=(n, n)) for _ in range(30)])
    samples_B = [B + 0.002 * rng.normal(size=B.shape) for _ in range(30)]
    samples_G = np.array([b @ b.T for b in samples_B])
    split = exact_split(samples_A, samples_G, np.arange(n))
    Q = np.eye(n)
    errors = []
    for order in (0, 1, 2):
        sol = SeriesSolution(split, Q, order)
        err = 0.0
        for A, G in zip(samples_A[:5], samples_G[:5]):
            err = max(err, np.linalg.norm(sol.evaluate(split.coefficients(A, G))[0] - care_g(A, G, Q)))
        errors.append(err)
    assert errors[0] > 10 * errors[1] > 100 * errors[2]


def test_exact_split_reproduces_any_state_and_compact_reports_its_error(rng):
    n = 6
    As = rng.normal(size=(20, n, n))
    As[:, :3] = 0.0
    Gs = np.zeros((20, n, n))
    Gs[:, 3:, 3:] = [g @ g.T for g in rng.normal(size=(20, 3, 2))]  # G = B R^-1 B^T, B = [0; *]
    split = exact_split(As, Gs, np.arange(3, n))
    A, G = As[3], Gs[3]
    f = split.coefficients(A, G)
    assert np.allclose(split.A0 + np.tensordot(f, split.dA, 1), A, atol=1e-12)
    assert np.allclose(split.G0 + np.tensordot(f, split.dG, 1), G, atol=1e-12)
    assert split.error(A, G) < 1e-12
    compact = compact_split(As, Gs, tol=0.5)
    assert compact.terms < split.terms
    assert 0 < compact.error(A, G) < 1


def test_too_many_terms_is_refused(rng):
    As = rng.normal(size=(5, 12, 12))
    Gs = np.array([np.eye(12)] * 5)
    split = exact_split(As, Gs, np.arange(12))
    with pytest.raises(ControllerError, match="compact split"):
        SeriesSolution(split, np.eye(12), 3)


# ------------------------------------------------------------ series along the desired trajectory


def test_first_order_gain_is_the_derivative_of_the_exact_gain(rng):
    """K1_i = dK/df_i at f = 0, against central differences of scipy's CARE (B varies too)."""
    from dlcc_pin.control.sdre import exact_riccati
    from dlcc_pin.control.series import first_order_gains

    n, m = 4, 2
    A0, B0 = rng.normal(size=(n, n)), rng.normal(size=(n, m))
    dA, dB = rng.normal(size=(3, n, n)), rng.normal(size=(3, n, m))
    Q, R = np.eye(n), np.diag([0.5, 2.0])
    Rinv = np.linalg.inv(R)

    def gain(f):
        A, B = A0 + np.tensordot(f, dA, 1), B0 + np.tensordot(f, dB, 1)
        return Rinv @ B.T @ exact_riccati(A, B, Q, R)

    K0, K1 = (k[0] for k in first_order_gains(exact_riccati(A0, B0, Q, R)[None], A0[None],
                                               B0[None], dA[None], dB[None], Rinv))
    assert np.allclose(K0, gain(np.zeros(3)), atol=1e-10)
    h = 1e-5
    for i in range(3):
        step = h * np.eye(3)[i]
        assert np.allclose(K1[..., i], (gain(step) - gain(-step)) / (2 * h), rtol=1e-5, atol=1e-6)


def test_anchor_terms_are_affine_in_the_payload_mass(sixr, sixr_desired_2ms):
    """The anchors' Pinocchio terms of a mass from those kept at 0 and 1 kg equal its own, and
    a new payload shape is not taken for the kept one."""
    from dlcc_pin.control import sdre
    from dlcc_pin.control.sdc import SDCModel, stacked_terms
    from dlcc_pin.model.payload import Payload

    anchors, n = np.array([0, 40, 120]), 12
    errors = np.concatenate([np.zeros((1, n)), np.eye(n) * 1e-5, -np.eye(n) * 1e-5])
    d = sixr_desired_2ms
    rows = np.repeat(anchors, len(errors))
    for payload in (Payload(3.7, com=(0.0, 0.0, 0.05)), Payload(2.5, shape="sphere", radius=0.1)):
        model = SDCModel(sixr.with_payload(payload))
        sdre.ANCHOR_TERMS.clear()
        sdre._anchor_terms(SDCModel(sixr.with_payload(payload.with_mass(1.2))), d, anchors, errors)
        kept = sdre._anchor_terms(model, d, anchors, errors)  # from the terms kept at 0 and 1 kg
        E = np.tile(errors, (len(anchors), 1))
        q, v = (np.array(x) for x in zip(*[model.perturbed(d.q[k], d.v[k], e)
                                           for k, e in zip(rows, E)]))
        own = stacked_terms(model, q, v, d.q[rows], d.v[rows], d.a[rows])
        for a, b in zip(kept, own):
            assert np.allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())
        assert len(sdre.ANCHOR_TERMS) == 1


@pytest.fixture(scope="module")
def sixr_series(sixr, sixr_desired_2ms):
    from dlcc_pin.control.sdc import SDCModel
    from dlcc_pin.control.sdre import ControllerSpec, build_controller
    from dlcc_pin.control.weights import bryson

    robot = sixr.with_payload(2.0)
    model = SDCModel(robot)
    Q, R = bryson(robot, sixr_desired_2ms, 0.01)
    controller = build_controller(ControllerSpec(kind="series"), model, sixr_desired_2ms, Q, R)
    return model, sixr_desired_2ms, Q, R, controller


def exact_gain(model, desired, Q, R, k, e):
    from dlcc_pin.control.sdre import exact_riccati

    q, v = model.perturbed(desired.q[k], desired.v[k], e)
    A, B = model.matrices(q, v, desired.q[k], desired.v[k], desired.a[k])
    return np.linalg.solve(R, B.T) @ exact_riccati(A, B, Q, R)


def test_trajectory_series_is_the_sdre_gain_at_the_desired_state(sixr_series):
    model, desired, Q, R, series = sixr_series
    zero = np.zeros(model.n)
    for k in (0, 3 * series.stride, len(desired.t) - 1):  # anchors: exact
        K = exact_gain(model, desired, Q, R, k, zero)
        assert np.linalg.norm(series.gain(k, zero) - K) <= 1e-8 * np.linalg.norm(K)
    k = 3 * series.stride + series.stride // 2  # between anchors: interpolated in time
    K = exact_gain(model, desired, Q, R, k, zero)
    assert np.linalg.norm(series.gain(k, zero) - K) <= 1e-3 * np.linalg.norm(K)


def test_trajectory_series_error_shrinks_like_the_error_squared(sixr_series, rng):
    """At an anchor the gain error against the exact SDRE at x_d + s e is O(s^2) at order 1
    (O(s) at order 0): the series converges as the perturbation shrinks."""
    model, desired, Q, R, series = sixr_series
    k = 5 * series.stride
    direction = rng.normal(size=model.n) * np.r_[np.ones(model.nc), 10 * np.ones(model.nc)]
    sizes = np.array([4e-2, 2e-2, 1e-2, 5e-3])
    first, zeroth = [], []
    for s in sizes:
        e = s * direction
        K = exact_gain(model, desired, Q, R, k, e)
        first.append(np.linalg.norm(series.gain(k, e) - K))
        zeroth.append(np.linalg.norm(series.K0[k] - K))
    assert abs(np.polyfit(np.log(sizes), np.log(first), 1)[0] - 2) < 0.3
    assert abs(np.polyfit(np.log(sizes), np.log(zeroth), 1)[0] - 1) < 0.3


def test_trajectory_series_refuses_another_grid_and_high_orders(sixr_series, sixr_desired_1ms):
    from dlcc_pin.control.sdre import TrajectorySeries

    model, desired, Q, R, series = sixr_series
    with pytest.raises(ControllerError, match="another desired motion"):
        series.check_grid(sixr_desired_1ms.t)
    with pytest.raises(ControllerError, match="orders 0 and 1"):
        TrajectorySeries(model, desired, Q, R, order=2)
    with pytest.raises(ControllerError, match="spacing"):
        TrajectorySeries(model, desired, Q, R, spacing=1e-4)
