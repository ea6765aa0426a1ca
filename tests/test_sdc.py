"""SDC form against the true error dynamics; closed loops along the paper tasks."""

import numpy as np
import pinocchio as pin
import pytest

from dlcc_pin import load_robot
from dlcc_pin.control.riccati import residual
from dlcc_pin.control.sdc import SDCModel, drift
from dlcc_pin.control.sdre import ControllerSpec, build_controller, exact_riccati, riccati_of
from dlcc_pin.control.weights import bryson
from dlcc_pin.errors import ControllerError


def perturbed(robot, desired, k, rng, size):
    q, v = desired.q[k].copy(), desired.v[k].copy()
    q[robot.ic] += size * rng.normal(size=len(robot.ic))
    v[robot.ic] += size * rng.normal(size=len(robot.ic))
    return q, v


@pytest.mark.parametrize("name", ["sixr", "mobile"])
def test_stacked_matrices_are_each_states_own(name, rng, request):
    """matrices_from(stacked_terms) (the series anchors') against SDCModel.matrices, state by
    state, on models with different payloads."""
    from dlcc_pin.control.sdc import matrices_from, stacked_terms

    robot = request.getfixturevalue(name)
    desired = request.getfixturevalue(f"{name}_desired_2ms")
    for mass in (0.0, 1.5, 4.0):
        model = SDCModel(robot.with_payload(mass))
        ks = rng.integers(0, len(desired.t), 3)
        states = [perturbed(robot, desired, k, rng, 0.05) for k in ks]
        A, B = matrices_from(model, stacked_terms(
            model, np.array([s[0] for s in states]), np.array([s[1] for s in states]),
            desired.q[ks], desired.v[ks], desired.a[ks]))
        for i, ((q, v), k) in enumerate(zip(states, ks)):
            A_i, B_i = model.matrices(q, v, desired.q[k], desired.v[k], desired.a[k])
            assert np.allclose(A[i], A_i, rtol=1e-12, atol=1e-12 * np.abs(A_i).max())
            assert np.allclose(B[i], B_i, rtol=1e-12, atol=1e-12 * np.abs(B_i).max())


@pytest.mark.parametrize("name", ["sixr", "mobile"])
def test_A_times_e_is_the_true_error_dynamics(name, rng, request):
    robot = request.getfixturevalue(name).with_payload(1.5)
    desired = request.getfixturevalue(f"{name}_desired_2ms")
    model = SDCModel(robot, nodes=4)
    for k in rng.integers(0, len(desired.t), 10):
        q, v = perturbed(robot, desired, k, rng, 0.05)
        A, _ = model.matrices(q, v, desired.q[k], desired.v[k], desired.a[k])
        e = model.error(q, v, desired.q[k], desired.v[k])
        truth = drift(model, q, v, desired.q[k], desired.v[k], desired.a[k])
        assert np.linalg.norm(A @ e - truth) <= 1e-7 * np.linalg.norm(truth)


def test_mean_value_form_converges_with_nodes(sixr, sixr_desired_2ms, rng):
    model_errors = []
    q, v = perturbed(sixr, sixr_desired_2ms, 500, rng, 0.3)
    d = sixr_desired_2ms
    for nodes in (1, 2, 3):
        m = SDCModel(sixr, nodes=nodes)
        A, _ = m.matrices(q, v, d.q[500], d.v[500], d.a[500])
        e = m.error(q, v, d.q[500], d.v[500])
        model_errors.append(np.linalg.norm(A @ e - drift(m, q, v, d.q[500], d.v[500], d.a[500])))
    assert model_errors[0] > 10 * model_errors[1] > 100 * model_errors[2]


def test_B_is_inverse_mass_matrix(sixr, sixr_desired_2ms):
    d = sixr_desired_2ms
    _, B = SDCModel(sixr).matrices(d.q[0], d.v[0], d.q[0], d.v[0], d.a[0])
    assert np.allclose(B[6:] @ sixr.mass_matrix(d.q[0]), np.eye(6), atol=1e-9)
    assert not B[:6].any()


@pytest.mark.parametrize("name", ["sixr", "mobile"])
def test_exact_gain_equals_independent_care_and_closed_loop_is_hurwitz(name, rng, request):
    robot = request.getfixturevalue(name)
    d = request.getfixturevalue(f"{name}_desired_2ms")
    model = SDCModel(robot)
    Q, R = bryson(robot, d, 0.02)
    exact = build_controller(ControllerSpec(kind="exact"), model, d, Q, R)
    for k in range(0, len(d.t), len(d.t) // 25):
        q, v = perturbed(robot, d, k, rng, 0.01)
        A, B = model.matrices(q, v, d.q[k], d.v[k], d.a[k])
        X = riccati_of(exact, A, B)
        ref = exact_riccati(A, B, Q, R)
        G = B @ np.linalg.solve(R, B.T)
        assert np.linalg.norm(X - ref) <= 1e-7 * np.linalg.norm(ref)
        assert residual(X, A, G, Q) <= 1e-9
        assert np.linalg.eigvals(A - G @ X).real.max() < 0


@pytest.mark.parametrize("expansion,order", [("split", 2), ("trajectory", 1)])
def test_series_controller_stabilizes_along_the_mobile_task(mobile, mobile_desired_2ms,
                                                            expansion, order):
    d = mobile_desired_2ms
    model = SDCModel(mobile)
    Q, R = bryson(mobile, d, 0.02)
    ctrl = build_controller(ControllerSpec(kind="series", order=order, expansion=expansion), model,
                            d, Q, R, diagnose=True)
    for k in range(0, len(d.t), 100):
        ctrl.feedback(k, np.zeros(4), lambda k=k: model.matrices(d.q[k], d.v[k], d.q[k], d.v[k],
                                                                 d.a[k]))
    assert len(ctrl.diagnostics.max_real_eig) == len(range(0, len(d.t), 100))
    assert max(ctrl.diagnostics.max_real_eig) < 0
    if expansion == "split":
        assert max(ctrl.diagnostics.residual) <= ctrl.max_residual or ctrl.fallbacks > 0


def test_bad_controller_requests(sixr, sixr_desired_2ms):
    model = SDCModel(sixr)
    Q, R = bryson(sixr, sixr_desired_2ms, 0.02)
    with pytest.raises(ControllerError, match='kind must be one of "exact", "series", "lqr", '
                                              '"computed_torque", "pd_gravity", got .pid.'):
        build_controller(ControllerSpec(kind="pid"), model, sixr_desired_2ms, Q, R)
    with pytest.raises(ControllerError, match="12 x 12"):
        build_controller(ControllerSpec(kind="exact"), model, sixr_desired_2ms, Q[:6, :6], R)
    with pytest.raises(ControllerError, match="unknown feedforward"):
        SDCModel(sixr, feedforward="magic")


def test_continuous_joints_error_lives_in_the_tangent_space():
    robot = load_robot("double_pendulum_continuous", payload_frame="link2",
                             motors={"joint1": (10, 10), "joint2": (10, 10)})
    model = SDCModel(robot)
    assert robot.model.nq == 4 and robot.model.nv == 2 and model.n == 4
    q_d = pin.neutral(robot.model)
    q = pin.integrate(robot.model, q_d, np.array([0.1, -0.2]))
    e = model.error(q, np.zeros(2), q_d, np.zeros(2))
    assert np.allclose(e[:2], [0.1, -0.2])
