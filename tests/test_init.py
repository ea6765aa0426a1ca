"""`dlcc init`: a ready case file for robots nobody tuned for, and what it refuses."""

import contextlib
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import named_arm
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dlcc_pin.cli import main
from dlcc_pin.files import case_build, case_read
from dlcc_pin.files.scaffold import CONTROL_PERIOD, SPEED_SHARE, NotAnArm, scaffold

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def read(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return case_read.read(path).case


def test_init_writes_a_case_that_runs_and_never_replaces_one(tmp_path, capsys):
    case_file = tmp_path / "ur5.toml"
    assert main(["init", "ur5", "--out", str(case_file)]) == 0
    assert "run it: dlcc run" in capsys.readouterr().out
    text = case_file.read_text()
    for said in ("payload_frame = \"tool0\"  # ", "orientation = \"hold\"  # 6 controlled joints",
                 "relative = true", "hold = 0.5"):
        assert said in text
    case = read(case_file)
    d, robot = case.desired, case.robot
    assert d.info["motion_s"] == 1.5 and d.info["hold_s"] == 0.5
    assert np.abs(d.v[:, robot.ic] / robot.motors.speed_limit).max() <= SPEED_SHARE + 1e-9
    assert d.min_singular_value > 1e-2  # far from the singularity guard (1e-3)
    before = case_file.read_text()
    assert main(["init", "ur5", "--out", str(case_file)]) == 3  # never replaced unasked
    assert case_file.read_text() == before
    assert main(["run", str(case_file), "--out", str(tmp_path), "--figures", "none",
                 "--tol", "0.1"]) == 0
    assert "DLCC = " in capsys.readouterr().out


def test_init_chooses_the_discrete_design_when_its_case_goes_unstable_empty(tmp_path,
                                                                          monkeypatch):
    """The continuous design stays where the empty run holds (the UR5); where it goes unstable
    (a loop the check at the desired states cannot see, as pybullet's iiwa at t = 1.366 s: made
    here by a run that reports it), the case gets the discrete design, with the time, and that
    case reads back with it."""
    from dlcc_pin.capacity.constraints import unstable as diverged
    from dlcc_pin.capacity.trial import Trial
    from dlcc_pin.files import scaffold as init
    from dlcc_pin.files.scaffold import write

    plan = scaffold("ur5")
    held = write(plan, tmp_path / "held.toml", "dlcc init ur5")
    assert "[controller]" not in held.read_text() and plan.design == "continuous"
    assert init.run(read(held), 0.0).feasible  # the UR5's loop holds: nothing to change
    monkeypatch.setattr(init, "run", lambda case, mass: Trial(mass, diverged(1.366, "x"), None))
    plan = scaffold("ur5")
    changed = write(plan, tmp_path / "changed.toml", "dlcc init ur5")
    assert plan.design == "discrete" and "t = 1.366 s" in plan.design_why
    assert read(changed).controller.design == "discrete"


def test_init_locks_grippers_joints_without_motors_and_other_limbs(tmp_path):
    z1 = scaffold("z1")
    assert "jointGripper" in z1.locked and "gripper" in z1.locked["jointGripper"][1]
    bravo = scaffold("bravo7_no_ee")
    for joint in ("joint1", "joint4", "joint6"):  # continuous joints without <limit>
        assert "no motor data" in bravo.locked[joint][1]
    assert bravo.orientation == "free" or bravo.kind == "joint"  # three joints left
    baxter = scaffold("baxter")
    side = "left" if "right" in baxter.robot.payload_frame else "right"
    assert {j for j in baxter.locked if j.startswith(side)} and all(
        "off the chain" in why for j, (_, why) in baxter.locked.items() if j.startswith(side))
    assert baxter.orientation == "hold" and len(baxter.robot.controlled) == 7


def test_init_picks_a_step_rk4_can_follow_with_stiff_friction(tmp_path):
    xarm = scaffold("xarm7")
    robot = xarm.robot
    inertia = np.diag(robot.mass_matrix(robot.neutral()))[robot.ic]
    largest = robot.motors.largest_viscous_step(inertia)
    assert largest < CONTROL_PERIOD and xarm.dt <= largest
    assert round(CONTROL_PERIOD / xarm.dt) * xarm.dt == pytest.approx(CONTROL_PERIOD)
    assert "[simulation]" in xarm.text("dlcc init xarm7", tmp_path / "x.toml")
    assert "viscous friction" in xarm.dt_why


def test_init_caps_damping_no_drive_has_and_says_so(tmp_path):
    """A simulator's numerical damping (5000 N m s/rad on a 0.17 kg m^2 arm brakes it in 33 us,
    and RK4 would need steps of 93 us): written as the friction a 0.1 ms step follows, with the
    URDF's value beside it."""
    from conftest import one_link_urdf

    from dlcc_pin.files.scaffold import CAP_SHARE, MIN_STEP
    from dlcc_pin.model.motors import RK4_REAL_LIMIT

    urdf = one_link_urdf().replace('<axis xyz="0 1 0"/>', '<axis xyz="0 1 0"/><dynamics '
                                   'damping="5000"/>')
    (tmp_path / "damped.urdf").write_text(urdf)
    plan = scaffold(str(tmp_path / "damped.urdf"))
    values, why = plan.motors["shoulder"]
    inertia = plan.robot.mass_matrix(plan.robot.neutral())[0, 0]
    follows = RK4_REAL_LIMIT * inertia / MIN_STEP  # what a MIN_STEP step follows
    assert values["viscous_friction"] == pytest.approx(CAP_SHARE * follows, rel=1e-3)
    assert "damping 5000 N m s/rad" in why and plan.dt == pytest.approx(MIN_STEP)
    case = read(write_case(plan, tmp_path / "damped.toml"))
    assert case.robot.motors.viscous[0] == pytest.approx(values["viscous_friction"])
    assert case.sim.dt == pytest.approx(MIN_STEP)


def write_case(plan, path):
    from dlcc_pin.files.scaffold import write

    return write(plan, path, "dlcc init")


@pytest.mark.parametrize("name, what", [("allegro_right_hand", "not one arm"),
                                        ("solo12", "not a fixed-base arm"),
                                        ("solo8", "not a fixed-base arm")])  # two-joint legs
def test_what_is_not_an_arm_is_refused_with_its_reason(name, what, tmp_path, capsys):
    with pytest.raises(NotAnArm, match=what):
        scaffold(name)
    assert main(["init", name, "--out", str(tmp_path / "x.toml")]) == 2
    assert what in capsys.readouterr().err


def bare_arm(links=True):
    """A ros-industrial-like two-link arm: effort="0" velocity="0" on both joints, no
    <inertial> on any link (``links`` False: each link a 2 kg, 0.4 m rod), a tool0 frame."""
    def link(name):
        return (f'<link name="{name}"><inertial><origin xyz="0 0 0.2"/><mass value="2"/><inertia '
                'ixx="0.03" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="1e-4"/></inertial></link>'
                if not links and name.startswith("link") else f'<link name="{name}"/>')

    def joint(name, parent, child, z, axis="0 1 0"):
        return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child '
                f'link="{child}"/><origin xyz="0 0 {z}"/><axis xyz="{axis}"/><limit lower="-2" '
                'upper="2" effort="0" velocity="0"/></joint>')

    return ('<robot name="bare">' + "".join(link(n) for n in ("base", "link_1", "link_2",
                                                               "tool0"))
            + joint("joint_a1", "base", "link_1", 0.0, "0 0 1")
            + joint("joint_a2", "link_1", "link_2", 0.4)
            + '<joint name="to_tool" type="fixed"><parent link="link_2"/><child link="tool0"/>'
            '<origin xyz="0 0 0.4"/></joint></robot>')


def test_init_writes_a_case_to_fill_in_for_a_robot_without_motor_or_inertia_data(tmp_path,
                                                                                  capsys):
    """Nothing locked, every joint's motor a commented table, the links named; exit 4; once
    filled in (the inertials in the URDF, the tables uncommented) the case reads back."""
    urdf, case_file = tmp_path / "bare.urdf", tmp_path / "bare.toml"
    urdf.write_text(bare_arm())
    assert main(["init", str(urdf), "--out", str(case_file)]) == 4
    said = capsys.readouterr().out
    assert "a case to fill in: add the <inertial> of link_1, link_2 to the robot file; give " \
           "[robot.motors.<joint>] for joint_a1, joint_a2" in said
    text = case_file.read_text()
    data = case_read.read_toml(case_file, "case file")
    assert data["robot"]["locked_joints"] == {} and "motors" not in data["robot"]
    for joint in ("joint_a1", "joint_a2"):
        assert f"# [robot.motors.{joint}]\n# effort = ...  # N m, the peak torque" in text
    assert "no <inertial> on link_1, link_2" in text and "once it is filled in" in text
    assert main(["run", str(case_file), "--out", str(tmp_path), "--figures", "none"]) == 2
    assert "moves no mass" in capsys.readouterr().err
    urdf.write_text(bare_arm(links=False))
    filled = re.sub(r"^# (\[robot\.motors\.\w+\])$", r"\1", text, flags=re.M)
    filled = filled.replace("# effort = ...", "effort = 40.0").replace(
        "# velocity = ...", "velocity = 2.0").replace("# rated_torque = ...", "rated_torque = 20.0")
    case_file.write_text(filled)
    robot = read(case_file).robot
    assert list(robot.motors.torque_scale) == [40.0, 40.0] and robot.total_mass == 4.0
    assert main(["init", "double_pendulum", "--out", str(tmp_path / "dp.toml")]) == 4
    assert "give [robot.motors.<joint>] for joint1, joint2" in capsys.readouterr().out


def test_init_writes_a_catalogued_robots_motors_with_their_source(tmp_path, capsys):
    from dlcc_pin.model.catalogue import datasheet
    from dlcc_pin.model.survey import limit_warnings

    sheet = datasheet("ur5")
    case_file = tmp_path / "ur5.toml"
    assert main(["init", "ur5", "--out", str(case_file)]) == 0
    said = capsys.readouterr().out
    assert said.startswith("datasheet ur5: Universal Robots UR5 (CB3); rated payload 5 kg (UR5/CB3 "
                           "User Manual")
    text = case_file.read_text()
    assert "[robot.motors.wrist_3_joint] # datasheet ur5 (Universal Robots UR5 (CB3)): effort, " \
           "velocity, sources above" in text
    assert f"#   effort (peak torque, N m): {sheet.peak_torque_nm.source}" in text
    robot = read(case_file).robot
    assert list(robot.motors.torque_scale) == list(sheet.peak_torque_nm.value)
    assert list(robot.motors.speed_limit) == list(sheet.speed_limit_rad_s.value)
    assert robot.source["motors_given"] == list(sheet.joints)
    assert limit_warnings(robot) == []  # every speed alike, but the datasheet's: not a placeholder
    assert main(["init", "ur5", "--datasheet", "panda", "--out", str(tmp_path / "p.toml")]) == 2
    err = capsys.readouterr().err
    assert "--datasheet panda (Franka Robotics (Franka Emika) Panda (FER)) is for joints " \
           "panda_joint1" in err and "its joints are shoulder_pan_joint, shoulder_lift_joint" in err
    assert not (tmp_path / "p.toml").exists()
    with pytest.warns(UserWarning, match=r"ur5 is the catalogue's ur5 .*; the datasheet given, "
                      "ur10, is used"):  # another robot with the same joints: its numbers, said
        plan = scaffold("ur5", datasheet="ur10")
    assert plan.motors["shoulder_pan_joint"][0] == {"effort": 330.0, "velocity": 2.0944}


def test_init_takes_xacro_arguments_and_writes_them(tmp_path, capsys):
    xacro = Path(__file__).parent / "xacro_ws" / "src" / "two_link_description" / "urdf" / \
        "two_link.urdf.xacro"
    case_file = tmp_path / "two.toml"
    assert main(["init", str(xacro), "--xacro-arg", "length:=0.25", "--out", str(case_file)]) == 0
    assert case_read.read_toml(case_file, "case file")["robot"]["xacro_args"] == {
        "length": "0.25"}
    robot = read(case_file).robot
    assert np.allclose(robot.frame_pose(np.zeros(2)).translation, [0, 0, 0.5], atol=1e-12)
    longer = case_read.read(case_file, {"robot": {"xacro_args": {"length": "0.3"}}}).case.robot
    assert np.allclose(longer.frame_pose(np.zeros(2)).translation, [0, 0, 0.6], atol=1e-12)
    rod = (xacro.parents[2] / "rod_parts" / "urdf" / "rod.xacro").resolve()
    assert rod in case_read.inputs(case_file)  # the file its macro comes from
    assert main(["init", str(xacro), "--out", str(rod), "--force"]) == 3  # never replaced
    assert main(["init", str(xacro), "--xacro-arg", "lenght:=1", "--out",
                 str(tmp_path / "x.toml")]) == 2
    assert "xacro argument 'lenght' is not one it declares" in capsys.readouterr().err


def test_init_takes_the_move_and_refuses_one_out_of_reach(tmp_path, capsys):
    plan = scaffold("ur5", move=[0.0, 0.0, -0.05], duration=2.0)
    assert plan.points[1] == [0.0, 0.0, -0.05] and plan.duration == 2.0
    assert main(["init", "ur5", "--move", "0,0,5", "--out", str(tmp_path / "far.toml")]) == 2
    assert "--move" in capsys.readouterr().err
    assert main(["init", "ur5", "--move", "0,nope", "--out", str(tmp_path / "bad.toml")]) == 2
    assert main(["init", "ur5", "--orientation", "hold", "--out", str(tmp_path / "h.toml")]) == 0


def test_the_sweep_script_runs_init_and_run_on_a_few_arms(tmp_path):
    """The fast subset of examples/sweep_arms.py: the paper's 6R and a hand."""
    done = subprocess.run([sys.executable, str(EXAMPLES / "sweep_arms.py"), str(tmp_path),
                           "sixr", "allegro_right_hand"], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr
    table = (tmp_path / "sweep.md").read_text()
    assert "| sixr | " in table and "| allegro_right_hand | — | not an arm |" in table
    row = next(line for line in table.splitlines() if line.startswith("| sixr"))
    assert float(row.split("|")[2]) > 0  # a DLCC


# ============================================================ what init writes, and over what




def hidden(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def test_force_never_replaces_a_device_a_fifo_or_the_urdf_it_reads(tmp_path, capsys):
    import os
    import stat

    urdf = named_arm(tmp_path)
    os.mkfifo(tmp_path / "fifo")
    os.link(urdf, tmp_path / "same.urdf")  # the URDF under another name
    refused = {"fifo": stat.S_ISFIFO, "arm.urdf": stat.S_ISREG, "same.urdf": stat.S_ISREG}
    if os.geteuid() == 0:  # /dev/null's numbers, in a folder of the test's own
        os.mknod(tmp_path / "null", 0o666 | stat.S_IFCHR, os.makedev(1, 3))
        refused["null"] = stat.S_ISCHR
    before = urdf.read_bytes()
    for name, kind in refused.items():
        assert main(["init", str(urdf), "--out", str(tmp_path / name), "--force"]) == 3, name
        err = capsys.readouterr().err
        assert f"--out {tmp_path / name}" in err and "--force" in err, err
        assert kind(os.lstat(tmp_path / name).st_mode) and urdf.read_bytes() == before
    assert hidden(tmp_path) == []


def test_a_link_at_a_work_file_name_is_not_followed(tmp_path):
    import os

    urdf = named_arm(tmp_path)
    victim = tmp_path / "victim.txt"
    victim.write_text("the user's")
    for name in (".case.toml.init", ".case.toml.tmp", ".case.toml"):
        (tmp_path / name).symlink_to(victim)
    assert main(["init", str(urdf), "--out", str(tmp_path / "case.toml")]) == 0
    assert victim.read_text() == "the user's" and not (tmp_path / "case.toml").is_symlink()
    assert hidden(tmp_path) == [".case.toml", ".case.toml.init", ".case.toml.tmp"]
    (tmp_path / "link.toml").symlink_to(victim)  # --force replaces the link, not the file
    assert main(["init", str(urdf), "--out", str(tmp_path / "link.toml"), "--force"]) == 0
    assert victim.read_text() == "the user's" and not os.path.islink(tmp_path / "link.toml")
    read(tmp_path / "link.toml")


@pytest.mark.parametrize("stop", [SystemExit(143), KeyboardInterrupt()])
def test_every_way_out_removes_the_work_file_and_keeps_the_old_case(tmp_path, monkeypatch,
                                                                    stop):
    """SIGTERM (SystemExit, as the command turns it) or Ctrl-C as the new case is written."""
    from dlcc_pin import atomic

    urdf = named_arm(tmp_path)
    case_file = tmp_path / "case.toml"
    case_file.write_text("old")

    def stopped(fd):
        raise stop

    monkeypatch.setattr(atomic.os, "fsync", stopped)
    with pytest.raises(SystemExit) if isinstance(stop, SystemExit) else contextlib.nullcontext():
        assert main(["init", str(urdf), "--out", str(case_file), "--force"]) == 130
    assert case_file.read_text() == "old" and hidden(tmp_path) == []


def test_errors_name_the_out_path_never_a_work_file(tmp_path, capsys):
    urdf = named_arm(tmp_path)
    assert main(["init", str(urdf), "--out", "/proc/self/x.toml"]) == 2
    err = capsys.readouterr().err
    assert "/proc/self/x.toml" in err and "/proc/self/." not in err, err
    assert main(["init", str(urdf), "--out", str(tmp_path / "new" / "x.toml"), "--frame",
                 "nope"]) == 2
    assert not (tmp_path / "new").exists()  # the folder made for it is removed again


def test_out_ending_in_a_slash_or_an_existing_folder_is_the_folder_of_the_case(tmp_path):
    urdf = named_arm(tmp_path)
    assert main(["init", str(urdf), "--out", f"{tmp_path / 'new'}/"]) == 0
    assert (tmp_path / "new" / "one_link.toml").is_file() and read(tmp_path / "new" /
                                                                   "one_link.toml")
    (tmp_path / "there").mkdir()
    assert main(["init", str(urdf), "--out", str(tmp_path / "there")]) == 0
    assert read(tmp_path / "there" / "one_link.toml")


XML_TEXT = st.characters(blacklist_categories=("Cs", "Co"), blacklist_characters="\ufffe\uffff"
                         + "".join(map(chr, [*range(9), 11, 12, *range(14, 32)])))
FILE_TEXT = st.characters(blacklist_categories=("Cs",), blacklist_characters="/\x00")
OTHER_NAMES = {"shoulder", "base", "arm", "tip", "flap_link", "universe"}


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(joint=st.text(XML_TEXT, min_size=1, max_size=24).filter(
           lambda j: j not in OTHER_NAMES),
       robot=st.text(XML_TEXT, min_size=1, max_size=160),
       urdf_dir=st.text(FILE_TEXT, min_size=1, max_size=12).filter(lambda d: d not in (".", "..")),
       case_dir=st.text(FILE_TEXT, min_size=1, max_size=12).filter(lambda d: d not in (".", "..")))
def test_whatever_init_writes_the_case_reader_reads_back(tmp_path_factory, joint, robot,
                                                         urdf_dir, case_dir):
    """Any joint name (newlines, quotes, '#', '[', non-ASCII), any robot name and any folders
    (emoji, spaces, backslashes): the case reads back with the same joint locked, a name that
    is a folder name and the same URDF file."""
    import os
    import warnings

    from dlcc_pin.files.results import check_name
    from dlcc_pin.files.scaffold import write

    folder = tmp_path_factory.mktemp("names")
    urdf = named_arm(folder, joint, robot, f"{urdf_dir}/arm.urdf")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plan = scaffold(str(urdf))
    assert plan.locked[joint][0] == 0.0
    path = write(plan, folder / case_dir / "case.toml", f"dlcc init {urdf}\n[controller]")
    data = case_read.read_toml(path, "case file")
    assert set(data) <= {"name", "robot", "task", "constraints", "simulation"}
    assert data["name"] == plan.name == check_name(plan.name)
    assert os.path.samefile(case_build.urdf_file(data["robot"]["urdf"], path.parent), urdf)
    case = read(path)
    assert case.robot.source["locked_joints"] == {joint: 0.0}
