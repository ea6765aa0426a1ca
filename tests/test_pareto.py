"""Payload against duration: the closed-form time scaling against brute force, the DLCC along
shorter durations, the shortest duration for a payload, the command end to end."""

import json
import math

import numpy as np
import pytest
from conftest import one_link_case_toml, one_link_urdf

from dlcc_pin import load_robot
from dlcc_pin.analyses.pareto import pareto, shortest_duration
from dlcc_pin.analyses.timescale import TimeScaling, first_root, scaled_data, snap
from dlcc_pin.capacity.bounds import OpenLoop
from dlcc_pin.capacity.constraints import Thermal
from dlcc_pin.capacity.dlcc import Case, run
from dlcc_pin.cli import main
from dlcc_pin.files import config
from dlcc_pin.model.motors import MotorSpec
from dlcc_pin.sim.simulate import SimSettings
from dlcc_pin.task.ik import Task, desired_trajectory
from dlcc_pin.task.trajectory import time_grid, waypoints

T0, DWELL, LIFT = 1.0, 0.5, -1.5


def lift_case(rated: float):
    """The one-link arm lifting 1.5 rad from the horizontal in T0, on a DC line with viscous
    friction and a rated torque (thermal constraint over a cycle with a dwell)."""
    spec = MotorSpec("dc", stall_torque=20.0, no_load_speed=6.0, viscous_friction=0.5,
                     rated_torque=rated)
    robot = load_robot(one_link_urdf(2.0, 0.5), payload_frame="tip", motors={"shoulder": spec})
    s = time_grid(T0, 1e-2) / T0

    def desired(T):  # the same path fractions at every duration
        return desired_trajectory(robot, Task(waypoints([[0.0], [LIFT]], [T]), joint_space=True),
                                  s * T)

    return Case(robot, desired(T0), 0.02, sim=SimSettings(1e-2, 1e-2), dwell=DWELL), desired


def open_loop_feasible(case, desired, mass: float, T: float) -> bool:
    """Every open-loop constraint along the path re-solved at duration T, sample by sample."""
    robot, motors = case.robot, case.robot.motors
    loaded, smoothing = robot.with_payload(mass), robot.friction_smoothing(case.sim.dt)
    d = desired(T)
    tau = np.array([loaded.inverse_dynamics(q, v, a) for q, v, a in zip(d.q, d.v, d.a)])
    tau = tau + motors.friction(d.v, smoothing)
    lower, upper = motors.bounds(d.v)
    if (tau > upper).any() or (tau < lower).any() or (np.abs(d.v) > motors.speed_limit).any():
        return False
    heat = np.sum(0.5 * np.diff(d.t)[:, None] * (tau[1:] ** 2 + tau[:-1] ** 2), axis=0)
    return bool((np.sqrt(heat / (T + case.dwell)) <= motors.rated_torque).all())


@pytest.mark.parametrize("rated, binds", [(9.0, "torque"), (7.3, "thermal")])
def test_open_loop_duration_bound_equals_a_brute_force_scan(rated, binds):
    case, desired = lift_case(rated)
    mass = 1.0
    bound = TimeScaling(case).duration_bound(mass)
    assert bound.binding.constraint == binds and bound.binding.joint == "shoulder"
    coarse = np.linspace(0.5, 2.0, 61)  # every duration re-solved and checked, no scaling used
    ok = [open_loop_feasible(case, desired, mass, T) for T in coarse]
    first = max(i for i, good in enumerate(ok) if not good) + 1
    assert all(ok[first:])  # feasible at every longer duration
    fine = np.linspace(coarse[first - 1], coarse[first], 41)
    ok = [open_loop_feasible(case, desired, mass, T) for T in fine]
    first = max(i for i, good in enumerate(ok) if not good) + 1
    assert fine[first - 1] < bound.duration <= fine[first]  # within 6e-4 s


def test_payload_bound_for_a_duration_equals_the_bound_of_the_path_re_solved_at_it():
    case, desired = lift_case(7.6)
    scaling = TimeScaling(case)
    for T in (0.8, 1.0, 1.7):
        at = Case(case.robot, desired(T), case.delta, sim=case.sim, dwell=case.dwell)
        direct = OpenLoop(at, at.constraints()).bounds()
        expected = min(b.mass for b in direct.values())
        found = scaling.mass_bound(T)
        assert found.mass == pytest.approx(expected, rel=1e-9)
        assert found.binding.constraint == min(direct.items(), key=lambda kv: kv[1].mass)[0]
        for name in ("torque", "speed", "thermal"):
            constraint = next(c for c in at.constraints() if c.name == name)
            margin = constraint.open_loop(OpenLoop(at, at.constraints())).margin(0.7)
            assert scaling.margin(name, 0.7, T0 / T) == pytest.approx(margin, rel=1e-9, abs=1e-12)
    assert isinstance(next(c for c in case.constraints() if c.name == "thermal"), Thermal)


def test_time_scaling_carries_a_prescribed_base_and_the_zmp():
    from pathlib import Path

    folder = Path(__file__).resolve().parents[1] / "examples" / "cases"
    data = config.load_toml(folder / "mobile_square.toml")
    data["simulation"] = {"dt": 0.02, "control_period": 0.02}
    case = config.build(data, folder).case
    scaling = TimeScaling(case)
    direct = OpenLoop(case, case.constraints()).bounds()
    assert scaling.mass_bound(12.0).mass == pytest.approx(direct["zmp"].mass, rel=1e-12)
    assert scaling.margin("zmp", 3.0, 1.0) == pytest.approx(
        OpenLoop(case, case.constraints()).margin("zmp", 3.0), rel=1e-12)
    for T in (9.6, 14.4):  # the arm and the base re-solved at T (other samples of the path)
        at = config.build(config.checked(scaled_data(data, T), "test"), folder).case
        bounds = OpenLoop(at, at.constraints()).bounds()
        found = scaling.mass_bound(T)
        assert found.binding.constraint == "zmp"
        assert found.mass == pytest.approx(bounds["zmp"].mass, rel=1e-4)


def test_first_root_of_each_kind_of_quadratic():
    A = np.array([1.0, -1.0, -1.0, 0.0, 0.0, 1.0, 2.0, 1.0])
    B = np.array([0.0, 3.0, -1.0, 2.0, -1.0, 1.0, 0.0, -1.0])
    C = np.array([-4.0, -2.0, -1.0, -1.0, -1.0, 1.0, 0.0, 0.0])
    r = first_root(A, B, C)
    assert r.tolist() == pytest.approx([2.0, 1.0, math.inf, 0.5, math.inf, 0.0, 0.0, 1.0])


CASE = one_link_case_toml(points="[[0.0], [-1.0]]", tol=0.02)


@pytest.fixture
def lift(tmp_path):
    (tmp_path / "one_link.urdf").write_text(one_link_urdf())
    (tmp_path / "case.toml").write_text(CASE)
    return tmp_path, config.load_toml(tmp_path / "case.toml")


def test_torque_bound_dlcc_does_not_increase_when_the_duration_shrinks(lift):
    folder, data = lift
    result = pareto(data, folder, folder / "table", [0.5, 0.7, 1.0, 1.4])
    rows = sorted(result.rows, key=lambda r: r["duration_s"])
    assert [r["duration_s"] for r in rows] == [0.5, 0.7, 1.0, 1.4]
    assert all(r["status"] == "ok" and r["binding"] == "torque" for r in rows)
    dlcc = [r["dlcc_kg"] for r in rows]
    assert all(a < b for a, b in zip(dlcc, dlcc[1:]))
    for r in rows:  # closed loop carries no more than perfect tracking does (closed form)
        assert 0 < r["dlcc_kg"] <= r["open_loop_bound_kg"] + 0.02
    assert result.own["duration_s"] == 1.0
    assert np.all(np.diff(result.curve["mass_kg"]) >= -1e-12)  # the bound too


def test_shortest_duration_is_feasible_and_one_percent_less_is_not(lift):
    folder, data = lift
    found = shortest_duration(data, folder, 1.5, tol_time=0.004)
    assert math.isfinite(found.duration) and found.duration - found.infeasible_below <= 0.004 + 1e-9
    assert found.open_loop.duration <= found.duration <= 1.0
    assert found.simulations <= 6 and found.binding.constraint == "torque"
    step = 2e-3

    def feasible(T):
        case = config.build(config.checked(scaled_data(data, snap(T, step)), "test"), folder).case
        return run(case, 1.5).feasible

    assert feasible(found.duration)
    assert not feasible(0.99 * found.duration)


def test_pareto_command_end_to_end(lift, capsys):
    folder, _ = lift
    out = folder / "out"
    args = ["pareto", str(folder / "case.toml"), "--out", str(out), "--scales", "0.6,1",
            "--payload", "1.0", "--tol-time", "0.01", "--workers", "1"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "<- the case file" in printed and "shortest duration" in printed
    record = json.loads((out / "one_link_pareto" / "pareto.json").read_text())
    assert [r["duration_s"] for r in record["durations"]] == [0.6, 1.0]
    assert record["shortest"]["payload_kg"] == 1.0 and record["simulations"] >= 3
    assert (out / "one_link_pareto" / "results.csv").exists()
    assert (out / "one_link_pareto" / "figures" / "pareto.png").stat().st_size > 10_000
    assert main(["pareto", str(folder / "case.toml"), "--out", str(out), "--range", "1:2"]) == 2
    assert "lo:hi:n" in capsys.readouterr().err
    assert main(["pareto", str(folder / "case.toml"), "--out", str(out), "--payload", "1",
                 "--tol-time", "1e-4", "--scales", "1", "--workers", "1"]) == 2
    assert "control period" in capsys.readouterr().err
