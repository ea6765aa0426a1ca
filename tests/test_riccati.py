"""Riccati and Lyapunov kernels."""

import numpy as np
import pytest
import scipy.linalg as sla

from dlcc_pin.errors import ControllerError
from dlcc_pin.riccati import WarmCare, care, check_weights, lyapunov, residual


def random_system(rng, n, m):
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, m))
    Q = np.diag(rng.uniform(0.1, 10, n))
    R = np.diag(rng.uniform(0.1, 10, m))
    return A, B, Q, R


@pytest.mark.parametrize("n,m", [(2, 1), (4, 2), (8, 3), (12, 6)])
def test_care_residual_on_random_systems(rng, n, m):
    for _ in range(5):
        A, B, Q, R = random_system(rng, n, m)
        X = care(A, B, Q, R)
        G = B @ np.linalg.solve(R, B.T)
        assert residual(X, A, G, Q) <= 1e-9
        assert np.linalg.eigvals(A - G @ X).real.max() < 0
        assert np.allclose(X, sla.solve_continuous_are(A, B, Q, R), rtol=1e-7, atol=1e-9)


def test_lyapunov_sign_and_transpose(rng):
    Acl = rng.normal(size=(6, 6)) - 6 * np.eye(6)
    C = rng.normal(size=(6, 6))
    C = C + C.T
    X = lyapunov(Acl, C)
    assert np.abs(Acl.T @ X + X @ Acl + C).max() < 1e-10
    # scipy's convention: a X + X a^H = q
    assert np.allclose(X, sla.solve_continuous_lyapunov(Acl.T, -C), atol=1e-10)


def test_warm_start_matches_robust_solve_along_a_drift(rng):
    A, B, Q, R = random_system(rng, 12, 6)
    dA = 0.02 * rng.normal(size=A.shape)
    G = B @ np.linalg.solve(R, B.T)
    warm = WarmCare(Q, tol=1e-12)
    for k in range(40):
        Ak = A + k * dA
        X = warm(Ak, G)
        ref = care(Ak, B, Q, R)
        assert np.linalg.norm(X - ref) / np.linalg.norm(ref) <= 1e-9
        assert warm.last_residual <= 1e-9
    assert warm.fallbacks == 0 and warm.steps >= 40


def test_unstabilizable_pair_names_the_state():
    A = np.diag([-1.0, 2.0])
    B = np.array([[1.0], [0.0]])
    with pytest.raises(ControllerError, match=r"not stabilizable.*\+2.*state 1"):
        care(A, B, np.eye(2), np.eye(1))


@pytest.mark.parametrize("Q,R,msg", [
    (np.array([[1.0, 2.0], [0.0, 1.0]]), np.eye(1), "symmetric"),
    (np.diag([1.0, -1.0]), np.eye(1), "semi-definite"),
    (np.eye(2), np.zeros((1, 1)), "positive definite"),
    (np.eye(3), np.eye(1), "2 x 2"),
])
def test_bad_weights(Q, R, msg):
    with pytest.raises(ControllerError, match=msg):
        check_weights(Q, R, 2, 1)
