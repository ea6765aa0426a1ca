"""Tasks, timing laws, base motion (eq. 31) and the desired joint trajectory."""

import numpy as np
import pinocchio as pin
import pytest

from dlcc_pin import paper
from dlcc_pin.base import base_motion
from dlcc_pin.errors import TaskError
from dlcc_pin.ik import Task, desired_trajectory
from dlcc_pin.trajectory import Quintic, Trapezoid, line, polygon, time_grid, waypoints


@pytest.fixture(scope="module")
def sixr_traj(sixr):
    return paper.sixr_desired(sixr, 0.02)


@pytest.fixture(scope="module")
def mobile_traj(mobile):
    return paper.mobile_desired(mobile, 0.01)


@pytest.mark.parametrize("law", [Quintic(), Trapezoid(0.2)])
def test_timing_law_derivatives_and_ends(law):
    tau = np.linspace(0, 1, 20001)
    s, ds, dds = law(tau)
    h = tau[1]
    assert s[0] == 0 and s[-1] == pytest.approx(1.0)
    assert np.allclose(np.gradient(s, h)[1:-1], ds[1:-1], atol=2e-3)
    if isinstance(law, Quintic):
        assert ds[0] == ds[-1] == 0 and dds[0] == dds[-1] == 0
        assert np.allclose(np.gradient(ds, h)[1:-1], dds[1:-1], atol=1e-6)


def test_polygon_visits_corners_at_times_proportional_to_length():
    path = polygon([(0, 0), (2, 0), (2, 1)], 10.0, closed=False)
    assert np.allclose(path.durations, [20 / 3, 10 / 3])
    p, v, _ = path(np.array([0.0, 20 / 3, 10.0]))
    assert np.allclose(p, [(0, 0), (2, 0), (2, 1)]) and np.allclose(v, 0)


def check_fk(robot, traj, path, rows):
    p = path(traj.t)[0]
    for k in range(0, len(traj.t), 7):
        pose = robot.frame_pose(traj.q[k])
        assert np.abs(pose.translation[rows] - p[k]).max() <= 1e-6
        if traj.rotation.ndim == 3:
            assert np.linalg.norm(pin.log3(pose.rotation.T @ traj.rotation[k])) <= 1e-6


def check_derivatives(traj):
    dt = traj.t[1] - traj.t[0]
    qd_fd = np.gradient(traj.q, dt, axis=0)
    qdd_fd = np.gradient(traj.v, dt, axis=0)
    inner = slice(2, -2)
    scale_v = np.abs(traj.v).max() + 1e-12
    scale_a = np.abs(traj.a).max() + 1e-12
    assert np.abs(qd_fd[inner] - traj.v[inner]).max() / scale_v < 1e-3
    assert np.abs(qdd_fd[inner] - traj.a[inner]).max() / scale_a < 1e-2  # jerk jumps at corners


def test_sixr_line_tracks_fk_and_starts_and_ends_at_rest(sixr, sixr_traj):
    check_fk(sixr, sixr_traj, paper.sixr_task(sixr).path, slice(0, 3))
    check_derivatives(sixr_traj)
    assert np.abs(sixr_traj.v[[0, -1]]).max() < 1e-9 and np.abs(sixr_traj.a[[0, -1]]).max() < 1e-9
    assert np.allclose(sixr_traj.x_task[0], paper.SIXR_P0) and np.allclose(sixr_traj.x_task[-1],
                                                                           paper.SIXR_PF)


def test_derivatives_converge_at_second_order(sixr):
    """Halving the step divides the central-difference mismatch of q by about four."""
    errors = []
    for dt in (0.1, 0.05):
        traj = paper.sixr_desired(sixr, dt)
        fd = (traj.q[2:] - traj.q[:-2]) / (2 * dt)
        errors.append(np.abs(fd - traj.v[1:-1]).max())
    assert 3.2 < errors[0] / errors[1] < 4.8


def test_mobile_square_eq31_and_base_path(mobile, mobile_traj):
    check_fk(mobile, mobile_traj, paper.mobile_task(mobile_traj.t).path, slice(0, 2))
    check_derivatives(mobile_traj)
    t = mobile_traj.t
    base = paper.mobile_task(t).base
    assert np.abs(base.constraint_residual(paper.MOBILE_L0)).max() <= 1e-9
    # the integrated heading agrees with its own rate (and so with eq. 31)
    assert np.abs(np.gradient(base.q[:, 2], t)[1:-1] - base.v[1:-1, 2]).max() <= 1e-6
    x_f = mobile_traj.q[:, 0]
    assert x_f[0] == 0 and x_f.max() == pytest.approx(2.0) and abs(x_f[-1]) < 1e-12
    assert mobile_traj.min_singular_value > 0.1


def test_curved_base_path_turns_by_eq31():
    t = time_grid(6.0, 0.005)
    path = waypoints([(0, 0), (1, 0.5), (2, -0.5)], [3, 3])
    base = base_motion(path, t, 0.4, theta0=0.3)
    assert np.abs(base.constraint_residual(0.4)).max() <= 1e-9
    assert np.abs(base.q[:, 2] - 0.3).max() > 0.1


def test_out_of_reach(sixr):
    task = Task(line([0.55, -0.1, 0.5], [1.5, 0.0, 0.5], 5.0), seed=paper.SIXR_SEED)
    with pytest.raises(TaskError, match="out of reach"):
        desired_trajectory(sixr, task, time_grid(5.0, 0.05))


def test_singularity(mobile):
    t = time_grid(4.0, 0.01)
    base = base_motion(waypoints([(0, 0), (0, 0.0001)], [4.0]), t, 0.4)
    task = Task(line([0.5, 0.5], [0.706, 0.706], 4.0), base=base, seed=np.array([0.3, 1.5]),
                min_singular_value=0.05)  # ends 1.6 mm short of the stretched arm
    with pytest.raises(TaskError, match="singularity"):
        desired_trajectory(mobile, task, t)


def test_joint_limit(sixr):
    narrow = paper.sixr_robot()
    model = narrow.model
    model.upperPositionLimit[0] = -0.5  # joint 1 must turn past -0.5 rad (to -1.25)
    with pytest.raises(TaskError, match="joint1.*leaves its limits"):
        desired_trajectory(narrow, paper.sixr_task(narrow), time_grid(10.0, 0.1))


def test_bad_durations():
    with pytest.raises(TaskError, match="positive"):
        line([0, 0, 0], [1, 0, 0], 0.0)
    with pytest.raises(TaskError, match="positive"):
        waypoints([(0, 0), (1, 0), (2, 0)], [1.0, -1.0])


@pytest.mark.parametrize("hold", [True, False])
def test_redundant_arm_follows_the_path_with_a_null_space_posture(hold):
    from dlcc_pin import load_robot

    panda = load_robot("panda", payload_frame="panda_hand_tcp",
                       locked_joints={"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02})
    seed = [0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.8]
    start = panda.frame_pose(panda.configuration(seed)).translation
    path = line(start, start + [0.1, 0.2, -0.1], 1.0)
    traj = desired_trajectory(panda, Task(path, hold_orientation=hold, seed=seed),
                              time_grid(1.0, 2e-3))
    check_fk(panda, traj, path, slice(0, 3))
    check_derivatives(traj)
    if hold:
        for k in range(0, len(traj.t), 25):
            R = panda.frame_pose(traj.q[k]).rotation
            assert np.linalg.norm(pin.log3(R.T @ traj.rotation[k])) <= 1e-6
