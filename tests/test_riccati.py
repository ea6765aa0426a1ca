"""Riccati and Lyapunov kernels."""

import re

import numpy as np
import pytest
import scipy.linalg as sla

from dlcc_pin import load_robot
from dlcc_pin.control.riccati import WarmCare, care, care_g, check_solution, check_weights, lyapunov, residual
from dlcc_pin.control.sdc import SDCModel
from dlcc_pin.control.weights import bryson
from dlcc_pin.errors import ControllerError
from dlcc_pin.model.chain import planar_chain
from dlcc_pin.task.ik import Task, desired_trajectory
from dlcc_pin.task.trajectory import time_grid, waypoints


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


@pytest.mark.parametrize("n", [6, 18])  # the dense operator, and one Schur form per loop
def test_lyapunov_stack_solves_each_equation(rng, n):
    from dlcc_pin.control.riccati import lyapunov_stack

    Acl = rng.normal(size=(3, n, n)) - n * np.eye(n)
    C = rng.normal(size=(3, 4, n, n))
    C = C + C.transpose(0, 1, 3, 2)
    D = lyapunov_stack(Acl, C)
    for a, cs, ds in zip(Acl, C, D):
        for c, d in zip(cs, ds):
            assert np.allclose(d, sla.solve_continuous_lyapunov(a.T, -c), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("dense", [True, False])
def test_warm_start_matches_robust_solve_along_a_drift(rng, dense):
    A, B, Q, R = random_system(rng, 12, 6)
    dA = 0.02 * rng.normal(size=A.shape)
    G = B @ np.linalg.solve(R, B.T)
    warm = WarmCare(Q, tol=1e-12, dense=dense)
    for k in range(40):
        Ak = A + k * dA
        X = warm(Ak, G)
        ref = care(Ak, B, Q, R)
        assert np.linalg.norm(X - ref) / np.linalg.norm(ref) <= 1e-9
        assert warm.last_residual <= 1e-9
    assert warm.fallbacks == 0 and warm.steps >= 40


@pytest.mark.parametrize("dense", [True, False])
def test_warm_start_on_random_jumps_checks_every_step(rng, dense):
    # Independent perturbations at every call (nothing to extrapolate), and a Q that weights
    # one state only, so that the Cholesky certificate of stability may not apply.
    A, B, Q, R = random_system(rng, 8, 3)
    Q = np.diag([1.0] + [0.0] * 7)
    G = B @ np.linalg.solve(R, B.T)
    warm = WarmCare(Q, dense=dense)
    for _ in range(30):
        Ak = A + 0.01 * rng.normal(size=A.shape)
        X = warm(Ak, G)
        rel = np.linalg.norm(X @ Ak + Ak.T @ X - X @ G @ X + Q) / (
            np.linalg.norm(Q) + np.linalg.norm(X @ G @ X))
        assert rel <= 1e-10 and rel == pytest.approx(warm.last_residual, rel=1e-3, abs=1e-13)
        assert np.linalg.eigvals(Ak - G @ X).real.max() < 0
        assert np.allclose(X, care(Ak, B, Q, R), rtol=1e-7, atol=1e-9)
    assert warm.fallbacks == 0
    warm.reset()
    assert np.allclose(warm(A, G), care(A, B, Q, R), rtol=1e-7, atol=1e-9)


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


def chain_at_rest(links: int, poses=(0.0,)):
    """A, B (per pose: every joint at that angle, at rest), Q, R of a planar chain, Bryson
    weights for 1 cm at the tip (at q = 0)."""
    robot = load_robot(planar_chain(links), payload_frame="tip")
    model = SDCModel(robot)
    q = np.zeros(robot.model.nq)
    desired = desired_trajectory(robot, Task(waypoints([q, q], [0.01]), joint_space=True),
                                 time_grid(0.01, 1e-3))
    Q, R = bryson(robot, desired, 0.01)
    AB = [model.matrices(q + angle, q, q + angle, q, q) for angle in poses]
    return (*AB[0], Q, R) if len(poses) == 1 else (AB, Q, R)


def test_care_accepts_a_20_link_chain_to_its_conditioning():
    A, B, Q, R = chain_at_rest(20)  # n = 40; Newton stalls at a relative residual ~2e-7
    G = B @ np.linalg.solve(R, B.T)
    for X in (care(A, B, Q, R), care_g(A, G, Q)):
        check = check_solution(X, A, G, Q)
        assert check.ok, check.failures()
        assert residual(X, A, G, Q) <= check.allowed
        assert check.allowed > 1e-8  # the fixed tolerance of before refused it
        assert np.linalg.eigvals(A - G @ X).real.max() < -1  # stabilizing, with a margin
        ref = sla.solve_continuous_are(A, B, Q, R)
        assert np.linalg.norm(X - ref) / np.linalg.norm(ref) < 1e-4


def test_care_refuses_a_non_stabilizing_answer_of_scipy():
    # A frictionless oscillator whose state costs nothing: u = 0 is optimal and does not
    # stabilize; scipy returns X = 0.
    A = np.array([[0.0, 1.0], [-1.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    assert np.allclose(sla.solve_continuous_are(A, B, np.zeros((2, 2)), np.eye(1)), 0)
    with pytest.raises(ControllerError, match=r"not stabilizing: eigenvalue \+0\+1j"):
        care(A, B, np.zeros((2, 2)), np.eye(1))


def test_care_refuses_the_anti_stabilizing_solution(monkeypatch):
    # x' = x + u, Q = R = 1: X^2 - 2 X - 1 = 0 has X = 1 + sqrt(2) (stabilizing) and
    # X = 1 - sqrt(2), an exact solution whose closed loop is 1 - X = +sqrt(2).
    A, B, Q, R = np.ones((1, 1)), np.ones((1, 1)), np.ones((1, 1)), np.ones((1, 1))
    assert care(A, B, Q, R)[0, 0] == pytest.approx(1 + np.sqrt(2))
    monkeypatch.setattr(sla, "solve_continuous_are", lambda *args: np.array([[1 - np.sqrt(2)]]))
    with pytest.raises(ControllerError, match=r"not stabilizing: eigenvalue \+1\.41"):
        care(A, B, Q, R)


def test_check_solution_names_an_inaccurate_solution(rng):
    A, B, Q, R = random_system(rng, 8, 3)
    G = B @ np.linalg.solve(R, B.T)
    X = care(A, B, Q, R)
    good = check_solution(X, A, G, Q)
    assert good.ok and good.allowed == 1e-8 and good.kappa < 1e4
    noise = rng.normal(size=X.shape)
    bad = check_solution(X * (1 + 1e-4 * (noise + noise.T)), A, G, Q)
    assert bad.stabilizing and not bad.accurate
    assert re.fullmatch(r"relative residual \S+ > allowed 1\.0e-08 \(conditioning estimate \S+\)",
                        bad.failures())


@pytest.mark.parametrize("links,angle,fallbacks", [(12, 0.3, 0), (20, 0.0, None)])
def test_warm_start_on_long_chains_stops_at_what_rounding_allows(links, angle, fallbacks):
    # Their residual cannot reach WarmCare's 1e-10 (12 links: ~1e-9, 20 links straight: ~1e-6);
    # the corrections stall, and X is accepted there when check_solution's allowance explains
    # the residual (12 links: never a fallback, where a fixed 1e-10 fell back at every call);
    # else the robust solve takes over. Every X passes check_solution.
    AB, Q, R = chain_at_rest(links, poses=angle + np.linspace(0, 2e-3, 6))
    warm = WarmCare(Q)
    for A, B in AB:
        G = B @ np.linalg.solve(R, B.T)
        check = check_solution(warm(A, G), A, G, Q)
        assert check.ok, check.failures()
    assert fallbacks is None or warm.fallbacks == fallbacks


def test_warm_start_takes_the_robust_solves_accuracy_where_rounding_limits_it():
    """example-robot-data's planar two-joint arm carrying 300 kg: cond(X) ~ 5e7, and even the
    robust solve's relative residual (~1e-9) is above WarmCare's 1e-10, so before, every step
    fell back to it (381 of 400). After one robust solve the warm solve accepts twice what it
    reached: no fallback, and X within what the conditioning allows of the robust one."""
    robot = load_robot("asr_twodof", payload_frame="Tip").with_payload(300.0)
    model = SDCModel(robot)
    t = time_grid(0.2, 1e-3)
    desired = desired_trajectory(robot, Task(waypoints([[0.0, 0.0], [0.1, 0.1]], [0.2]),
                                             joint_space=True), t)
    Q, R = bryson(robot, desired, 0.01)
    Rinv = np.linalg.inv(R)
    warm = WarmCare(Q)
    for k in range(0, len(t), 2):
        q, v, a = desired.q[k], desired.v[k], desired.a[k]
        A, B = model.matrices(q, v, q, v, a)
        G = B @ Rinv @ B.T
        X, robust = warm(A, G), care_g(A, G, Q)
        assert np.abs(X - robust).max() <= 1e-5 * np.abs(robust).max()
        assert check_solution(X, A, G, Q).ok
    assert np.linalg.cond(robust) > 1e6 and warm.reached > warm.tol
    assert warm.fallbacks == 0


def serial_chain_urdf(joints: int) -> str:
    """A spatial serial arm of ``joints`` revolute joints, axes alternating z and y, 0.1 m links
    along z with their mass (shrinking towards the tip) off the axis."""
    parts = ['<robot name="chain20"><link name="base"/>']
    parent = "base"
    for i in range(joints):
        mass = 2.0 * 0.9**i
        parts.append(f'<link name="l{i}"><inertial><origin xyz="0.01 0 0.05"/><mass value="{mass}"/>'
                     f'<inertia ixx="{0.002 * mass}" iyy="{0.002 * mass}" izz="{0.001 * mass}" '
                     'ixy="0" ixz="0" iyz="0"/></inertial></link>')
        axis = "0 0 1" if i % 2 == 0 else "0 1 0"
        parts.append(f'<joint name="j{i}" type="revolute"><parent link="{parent}"/>'
                     f'<child link="l{i}"/><origin xyz="0 0 {0.0 if i == 0 else 0.1}"/>'
                     f'<axis xyz="{axis}"/><limit lower="-3" upper="3" effort="{10.0 * (joints - i)}"'
                     ' velocity="5"/></joint>')
        parent = f"l{i}"
    parts.append(f'<link name="tip"/><joint name="tip_fixed" type="fixed"><parent link="{parent}"/>'
                 '<child link="tip"/><origin xyz="0 0 0.1"/></joint></robot>')
    return "".join(parts)


def test_the_acceptance_scales_with_a_20_joint_chains_conditioning(tmp_path, rng):
    """A joint task of a 20-joint spatial chain at 2 ms: scipy's refined X is accepted at every
    state (its residual within n eps kappa), and an X perturbed at a relative 3e-9 is still
    refused by that allowance (not by the cap MAX_ALLOWED)."""
    path = tmp_path / "chain20.urdf"
    path.write_text(serial_chain_urdf(20))
    robot = load_robot(str(path), payload_frame="tip")
    model = SDCModel(robot)
    q0 = rng.uniform(-1, 1, robot.model.nq)
    desired = desired_trajectory(robot, Task(waypoints([q0, q0 + 0.5], [1.0]), joint_space=True),
                                 time_grid(1.0, 2e-3))
    Q, R = bryson(robot, desired, 0.01)
    eps = np.finfo(float).eps
    for k in np.linspace(0, len(desired.t) - 1, 5).astype(int):
        q, v, a = desired.q[k], desired.v[k], desired.a[k]
        A, B = model.matrices(q, v, q, v, a)
        G = B @ np.linalg.solve(R, B.T)
        X = care(A, B, Q, R)
        check = check_solution(X, A, G, Q)
        assert check.ok, check.failures()
        assert check.allowed == pytest.approx(max(1e-8, min(40 * eps * check.kappa, 1e-5)))
        noise = rng.normal(size=X.shape)
        wrong = check_solution(X * (1 + 3e-9 * (noise + noise.T)), A, G, Q)
        assert wrong.stabilizing and not wrong.accurate and wrong.residual < 1e-5, wrong
