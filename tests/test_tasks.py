"""Tasks, timing laws, base motion (eq. 31) and the desired joint trajectory."""

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from dlcc_pin.errors import TaskError
from dlcc_pin.paper import cases
from dlcc_pin.task.base import base_motion
from dlcc_pin.task.ik import Task, desired_trajectory
from dlcc_pin.task.trajectory import (
    OutAndBack,
    Quintic,
    Trapezoid,
    line,
    polygon,
    square,
    time_grid,
    waypoints,
)


@pytest.fixture(scope="module")
def sixr_traj(sixr):
    return cases.sixr_desired(sixr, 0.02)


@pytest.fixture(scope="module")
def mobile_traj(mobile):
    return cases.mobile_desired(mobile, 0.01)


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
    check_fk(sixr, sixr_traj, cases.sixr_task(sixr).path, slice(0, 3))
    check_derivatives(sixr_traj)
    assert np.abs(sixr_traj.v[[0, -1]]).max() < 1e-9 and np.abs(sixr_traj.a[[0, -1]]).max() < 1e-9
    assert np.allclose(sixr_traj.x_task[0], cases.SIXR_P0) and np.allclose(sixr_traj.x_task[-1],
                                                                           cases.SIXR_PF)


def test_derivatives_converge_at_second_order(sixr):
    """Halving the step divides the central-difference mismatch of q by about four."""
    errors = []
    for dt in (0.1, 0.05):
        traj = cases.sixr_desired(sixr, dt)
        fd = (traj.q[2:] - traj.q[:-2]) / (2 * dt)
        errors.append(np.abs(fd - traj.v[1:-1]).max())
    assert 3.2 < errors[0] / errors[1] < 4.8


def test_mobile_square_eq31_and_base_path(mobile, mobile_traj):
    check_fk(mobile, mobile_traj, cases.mobile_task(mobile_traj.t).path, slice(0, 2))
    check_derivatives(mobile_traj)
    t = mobile_traj.t
    base = cases.mobile_task(t).base
    assert np.abs(base.constraint_residual(cases.MOBILE_L0)).max() <= 1e-9
    # the integrated heading agrees with its own rate (and so with eq. 31)
    assert np.abs(np.gradient(base.q[:, 2], t)[1:-1] - base.v[1:-1, 2]).max() <= 1e-6
    x_f = mobile_traj.q[:, 0]
    assert x_f[0] == 0 and x_f.max() == pytest.approx(2.0) and abs(x_f[-1]) < 1e-12
    assert mobile_traj.min_singular_value > 0.1


def test_curved_base_path_turns_by_eq31():
    """The heading (RK4 on eq. 31) against scipy's DOP853 at tight tolerances, a second
    integrator; the rates satisfy eq. 31 and the accelerations are the rates' derivative."""
    from scipy.integrate import solve_ivp

    from dlcc_pin.task.base import heading_rate

    t = time_grid(6.0, 0.005)
    path = waypoints([(0, 0), (1, 0.5), (2, -0.5)], [3, 3])
    base = base_motion(path, t, 0.4, theta0=0.3)
    reference = solve_ivp(lambda time, th: heading_rate(th, path(time)[1][0], 0.4), (0, 6.0),
                          [0.3], method="DOP853", t_eval=t, rtol=1e-13, atol=1e-13,
                          max_step=0.01).y[0]
    assert np.abs(base.q[:, 2] - reference).max() <= 1e-10
    assert np.abs(base.constraint_residual(0.4)).max() <= 1e-9
    assert np.abs(base.q[:, 2] - 0.3).max() > 0.1
    check_derivatives(base)


def test_out_of_reach(sixr):
    task = Task(line([0.55, -0.1, 0.5], [1.5, 0.0, 0.5], 5.0), seed=cases.SIXR_SEED)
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
    narrow = cases.sixr_robot()
    model = narrow.model
    model.upperPositionLimit[0] = -0.5  # joint 1 must turn past -0.5 rad (to -1.25)
    with pytest.raises(TaskError, match="joint1.*leaves its limits"):
        desired_trajectory(narrow, cases.sixr_task(narrow), time_grid(10.0, 0.1))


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


def _panda_line(**task):
    from dlcc_pin import load_robot

    panda = load_robot("panda", payload_frame="panda_hand_tcp",
                       locked_joints={"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02})
    seed = [0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.8]
    start = panda.frame_pose(panda.configuration(seed)).translation
    return panda, Task(line(start, start + [0.1, 0.2, -0.1], 1.0), seed=seed, **task)


def test_the_redundant_motion_on_knots_equals_the_integration_at_every_sample(monkeypatch):
    """RK4 on knots REDUNDANT_STEP apart, the samples between on the quintic Hermite
    interpolant, against RK4 at every 1 ms sample."""
    import dlcc_pin.task.ik as ik

    panda, task = _panda_line()
    t = time_grid(1.0, 1e-3)
    coarse = desired_trajectory(panda, task, t)
    monkeypatch.setattr(ik, "REDUNDANT_STEP", 1e-3)
    fine = desired_trajectory(panda, task, t)
    assert np.abs(coarse.q - fine.q).max() < 1e-6 and np.abs(coarse.v - fine.v).max() < 1e-5
    assert np.abs(coarse.x_task - task.path(t)[0]).max() < 1e-7  # on the path, to 0.1 um


def test_the_redundancy_rule_is_recorded_and_the_posture_pull_bounds_the_drift():
    t = time_grid(1.5, 2e-3)
    drift = {}
    for rule in ("posture", "least_acceleration"):
        panda, task = _panda_line(redundancy=rule, hold=0.5)
        info = desired_trajectory(panda, task, t).info["redundancy"]
        assert info["rule"] == rule and info["largest_null_space_drift"] > 0
        drift[rule] = info["largest_null_space_drift"]
    assert drift["posture"] < drift["least_acceleration"]
    with pytest.raises(TaskError, match="redundancy = 'free' is not a rule"):
        _panda_line(redundancy="free")


def test_the_hold_keeps_the_end_pose_at_rest_after_the_path(sixr):
    task = replace(cases.sixr_task(sixr), hold=0.4)
    assert task.duration == pytest.approx(cases.SIXR_DURATION + 0.4)
    d = desired_trajectory(sixr, task, time_grid(task.duration, 2e-3))
    after = d.t >= cases.SIXR_DURATION
    assert after.sum() == 201 and np.abs(d.v[after]).max() < 1e-9
    assert np.abs(d.a[after]).max() < 1e-6 and np.ptp(d.q[after], axis=0).max() < 1e-9
    assert np.allclose(d.x_task[after], cases.SIXR_PF, atol=1e-9)
    assert d.info["motion_s"] == cases.SIXR_DURATION and d.info["hold_s"] == 0.4
    with pytest.raises(TaskError, match="hold must be a time >= 0"):
        replace(task, hold=-1.0)


@pytest.mark.parametrize("guard", [1e-3, 0.0])
def test_a_redundant_arm_pulled_out_straight_is_stopped_with_a_message(guard):
    """The Panda's hand pulled 1.2 m out from the shoulder (its reach is about 0.86 m): the
    resolved motion diverges within one step as the arm straightens, with or without the guard;
    a TaskError that names the last singular value, never NaN or a LinAlgError."""
    from dlcc_pin import load_robot

    panda = load_robot("panda", payload_frame="panda_hand_tcp",
                       locked_joints={"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02})
    seed = [0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.8]
    start = panda.frame_pose(panda.configuration(seed)).translation
    shoulder = np.array([0.0, 0.0, 0.333])
    path = line(start, shoulder + 1.2 * (start - shoulder) / np.linalg.norm(start - shoulder), 1.0)
    task = Task(path, hold_orientation=False, seed=seed, min_singular_value=guard)
    with pytest.raises(TaskError, match=r"diverged: the task Jacobian's smallest singular value "
                       r"fell to \d\.\d\de-\d\d at t = "):
        desired_trajectory(panda, task, time_grid(1.0, 1e-3))


def _ur5_line(law, duration=1.0):
    from dlcc_pin import load_robot

    ur5 = load_robot("ur5", payload_frame="tool0")
    seed = [0.0, -1.2, 1.5, -1.9, -1.57, 0.0]
    start = ur5.frame_pose(ur5.configuration(seed)).translation
    t = time_grid(duration, 1e-3)
    return ur5, Task(line(start, start + [0.0, 0.2, -0.1], duration, law), seed=seed), t


def _mobile_perimeter():
    t = time_grid(cases.MOBILE_DURATION, 2e-3)
    return cases.mobile_robot(), cases.mobile_task(t, "perimeter"), t


@pytest.mark.parametrize("make, interpolated", [
    (lambda: _ur5_line(Quintic()), 0.85), (lambda: _ur5_line(Trapezoid(), 1.013), 0.8),
    (_mobile_perimeter, 0.85)], ids=["ur5 quintic", "ur5 trapezoid", "mobile perimeter"])
def test_poses_between_the_knots_equal_a_pose_solve_at_every_sample(monkeypatch, make,
                                                                     interpolated):
    """The UR5 along a line with its orientation held, and the 2-link arm round the square on its
    moving base (rounded corners, 2 ms samples): solving every KNOT_STRIDE samples and
    interpolating between gives the motion solved at every sample to 1e-8 rad, 1e-6 rad/s and
    1e-4 of the largest acceleration (1e-10 rad on the line). A trapezoid law's acceleration
    jumps (at 0.253 and 0.760 s, off the knots) fail the middle-sample check, so those two
    intervals are solved at every sample, and the result is as exact."""
    from dlcc_pin.task import ik

    robot, task, t = make()
    knots, stride = desired_trajectory(robot, task, t), ik.KNOT_STRIDE
    monkeypatch.setattr(ik, "KNOT_STRIDE", 1)
    every = desired_trajectory(robot, task, t)
    assert every.info["pose_solves"] == len(t)
    assert len(t) / stride <= knots.info["pose_solves"] <= (1 - interpolated) * len(t)
    assert np.abs(knots.q - every.q).max() <= 1e-8
    assert np.abs(knots.v - every.v).max() <= 1e-6
    assert np.abs(knots.a - every.a).max() <= 1e-4 * np.abs(every.a).max()
    assert np.abs(knots.x_task - every.x_task).max() <= 1e-8
    assert np.abs(knots.rotation - every.rotation).max() <= 1e-8


def test_near_the_singularity_guard_every_sample_is_solved_and_guarded():
    """With the guard at 0.6 of the line's smallest singular value, the intervals where it is
    below twice the guard are solved at every sample (more pose solves), and the motion is the
    same; at 1.01 of it the sample that dips below is found and named."""
    robot, task, t = _ur5_line(Quintic())
    loose = desired_trajectory(robot, task, t)
    least = loose.min_singular_value
    near = desired_trajectory(robot, replace(task, min_singular_value=0.6 * least), t)
    assert near.info["pose_solves"] > loose.info["pose_solves"] + 9
    assert np.abs(near.q - loose.q).max() <= 1e-10
    with pytest.raises(TaskError, match="singular value is .* < "):
        desired_trajectory(robot, replace(task, min_singular_value=1.01 * least), t)


# ============================================================ perimeter timing (one law round a path)


def fd_check(path, t, skip=(), eps=1e-5):
    """Central differences (step ``eps`` s) of position and velocity against the exact rates at
    ``t``, away from the times in ``skip`` (sharp corners)."""
    keep = (t > eps) & (t < t[-1] - eps)  # the laws are clipped outside [0, T]
    for tc in skip:
        keep &= np.abs(t - tc) > 2 * eps
    t = t[keep]
    p_plus, v_plus, _ = path(t + eps)
    p_minus, v_minus, _ = path(t - eps)
    _, v, a = path(t)
    assert np.abs((p_plus - p_minus) / (2 * eps) - v).max() <= 1e-7 * np.abs(v).max()
    assert np.abs((v_plus - v_minus) / (2 * eps) - a).max() <= 1e-6 * np.abs(a).max()


def test_perimeter_timing_is_one_quintic_in_arc_length():
    path = square(cases.MOBILE_UPPER_LEFT, 1.0, 12.0, timing="perimeter")
    s = Quintic()(path.starts / 12.0)[0]  # arc-length fraction at the corner times
    assert np.allclose(s, [0, 0.25, 0.5, 0.75], atol=1e-12) and path.duration == pytest.approx(12)
    assert path.starts[1] == pytest.approx(4.3132, abs=1e-4)  # the upper side ends at t = 4.31 s
    p, v, _ = path(path.starts)
    assert np.allclose(p, square(cases.MOBILE_UPPER_LEFT, 1.0, 12.0).points[:4], atol=1e-12)
    speed = np.linalg.norm(v, axis=1)
    assert np.allclose(speed[1:], path.corner_speeds) and speed[0] == 0
    assert np.allclose(path.corner_speeds, [0.5301, 0.625, 0.5301], atol=1e-4)
    t = time_grid(12.0, 1e-3)
    fd_check(path, t, skip=path.starts[1:])
    # the corner is a step in the velocity: just before it the old side's direction, at it the new
    before, at = path(path.starts[1:2] - 1e-9)[1][0], path(path.starts[1:2])[1][0]
    assert np.allclose(before / np.linalg.norm(before), [1, 0]) and np.allclose(at / np.linalg.norm(
        at), [0, -1])
    assert np.linalg.norm(at - before) == pytest.approx(path.corner_speeds[0] * np.sqrt(2), rel=1e-6)


def test_perimeter_blend_rounds_the_corners_with_exact_smooth_derivatives():
    b = 0.09
    sharp = square(cases.MOBILE_UPPER_LEFT, 1.0, 12.0, timing="perimeter")
    round_ = square(cases.MOBILE_UPPER_LEFT, 1.0, 12.0, timing="perimeter", blend=b)
    t = time_grid(12.0, 1e-3)
    fd_check(round_, t)  # C2 everywhere, corners included
    p, v, _ = round_(t)
    assert np.abs(np.diff(v, axis=0)).max() < 1e-2  # no velocity step
    cut = np.linalg.norm(round_(sharp.starts[1:])[0] - sharp.points[1:4], axis=1)
    assert np.allclose(cut, 0.15625 * b * np.sqrt(2), rtol=1e-9)  # the stated corner cut
    # outside +-b of arc length round each corner the path is the square
    arc = Quintic()(t / 12.0)[0] * 4.0
    away = np.all(np.abs(arc[:, None] - np.array([1.0, 2.0, 3.0])) >= b, axis=1)
    assert np.abs(p[away] - sharp(t[away])[0]).max() < 1e-12


def test_out_and_back_turns_round_at_its_far_end():
    path = waypoints([(0, 0), (2, 0)], [12.0], OutAndBack(turn=0.46))
    t = time_grid(12.0, 1e-3)
    p, v, a = path(t)
    fd_check(path, t)
    k = int(np.argmax(p[:, 0]))
    s_turn = Quintic()(np.array([t[k] / 12.0]))[0][0]
    assert p[k, 0] == pytest.approx(2.0, abs=1e-6) and s_turn == pytest.approx(0.46, abs=1e-3)
    assert abs(v[k, 0]) < 2e-3 and a[k, 0] < 0  # turns round (finite deceleration) at (2, 0)
    assert np.abs(p[[0, -1]]).max() < 1e-12 and np.abs(v[[0, -1]]).max() < 1e-12
    assert np.abs(a[[0, -1]]).max() < 1e-12
    assert np.all(p[:, 1] == 0) and np.all(p[:, 0] >= -1e-12)
    plain = OutAndBack(turn=0.5)
    assert plain.beta == 0 and np.allclose(plain(np.array([0.5]))[0], 1.0)


def test_perimeter_options_are_checked():
    with pytest.raises(TaskError, match="unknown timing"):
        polygon([(0, 0), (1, 0), (1, 1)], 3.0, timing="smooth")
    with pytest.raises(TaskError, match="needs timing='perimeter'"):
        polygon([(0, 0), (1, 0), (1, 1)], 3.0, blend=0.1)
    with pytest.raises(TaskError, match="corner blend"):
        polygon([(0, 0), (1, 0), (1, 1)], 3.0, timing="perimeter", blend=0.6)
    with pytest.raises(TaskError, match="turn"):
        OutAndBack(turn=0.2)


def test_mobile_perimeter_task_stays_in_reach(mobile):
    traj = cases.mobile_desired(mobile, 0.01, task="perimeter")
    path = cases.mobile_path("perimeter")
    check_fk(mobile, traj, path, slice(0, 2))
    elbow = np.degrees(traj.q[:, 4])
    assert elbow.min() > 45 and elbow.max() < 146  # 46.7 .. 145.3 deg: far from 0 and 180
    assert traj.min_singular_value > 0.15
    base = cases.mobile_task(traj.t, "perimeter").base
    assert np.abs(base.q[:, 2]).max() == 0 and np.abs(base.constraint_residual(0.4)).max() == 0
    x_f = traj.q[:, 0]
    assert x_f.max() == pytest.approx(2.0, abs=1e-4) and abs(x_f[-1]) < 1e-12  # 10 ms samples
    assert traj.t[np.argmax(x_f)] == pytest.approx(5.74, abs=0.01)
    check_derivatives(traj)  # the blended corners keep q, qdot, qddot consistent
    with pytest.raises(TaskError, match="unknown mobile task"):
        cases.mobile_path("zigzag")


def test_a_joint_path_on_continuous_joints_gives_each_angle_as_cos_and_sin():
    """The Kinova's continuous joints (nq = 9, nv = 6): a joint path's q holds each continuous
    joint's angle as (cos, sin) and the revolute ones as they are (it was once refused), so the
    angles read back and the frame is where Robot.configuration puts it."""
    from dlcc_pin import load_robot

    kinova = load_robot("kinova", payload_frame="j2s6s200_end_effector")
    task = Task(waypoints([[0.0, 3.0, 3.0, 0.0, 3.0, 0.0], [0.1, 3.2, 2.7, -0.4, 3.5, 2.0]], [1.0]),
                joint_space=True)
    traj = desired_trajectory(kinova, task, time_grid(1.0, 1e-2))
    assert traj.q.shape == (101, 9) and traj.v.shape == (101, 6)
    angles = task.path(traj.t)[0]
    for k in (0, 50, 100):
        assert np.allclose(traj.q[k], kinova.configuration(angles[k]), atol=1e-12)
        assert np.allclose(traj.x_task[k], kinova.frame_pose(kinova.configuration(
            angles[k])).translation, atol=1e-12)
    one = kinova.model.idx_qs[kinova.model.getJointId("j2s6s200_joint_1")]
    assert traj.q[-1, one:one + 2] == pytest.approx([np.cos(0.1), np.sin(0.1)], abs=1e-12)
