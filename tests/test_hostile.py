"""Bad and hostile input through the `dlcc` command: every expected failure is exit 2 (or 3 for an
output that exists) and one line naming the key, the file or the path; nothing outside --out is
touched; an interrupted write leaves the old result or none."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import ONE_LINK_CASE, one_link_urdf

from dlcc_pin.cli import main

CASE = ONE_LINK_CASE.replace("tol = 0.05", "tol = 0.5")
LINE = CASE.replace('kind = "joint"\npoints = [[0.0], [-0.01]]\ndurations = [1.0]',
                    'kind = "line"\npoints = [[0.5, 0.0, 0.0], [0.49, 0.0, -0.05]]\n'
                    'duration = 1.0\norientation = "free"')


@pytest.fixture
def folder(tmp_path):
    (tmp_path / "one_link.urdf").write_text(one_link_urdf())
    return tmp_path


def edit(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new)


def urdf_edit(old: str, new: str):
    return lambda folder: (folder / "one_link.urdf").write_text(edit(one_link_urdf(), old, new))


# (id, case-file text, URDF change or None, exit code, text the one stderr line must contain)
CASE_FILES = [
    ("name dotdot", edit(CASE, '"one_link"', '".."'), None, 2, "name = '..' must be one folder"),
    ("name escapes", edit(CASE, '"one_link"', '"../../x"'), None, 2, "must be one folder name"),
    ("name empty", edit(CASE, '"one_link"', '""'), None, 2, "name = '' must be one folder"),
    ("name absolute", edit(CASE, '"one_link"', '"/tmp/x"'), None, 2, "must be one folder name"),
    ("name integer", edit(CASE, '"one_link"', "3"), None, 2, "'name' must be a string"),
    ("not toml", "[robot\nurdf = ", None, 2, "not valid TOML"),
    ("unknown section", CASE + "[extra]\nx = 1\n", None, 2, "unknown key 'extra'"),
    ("unknown key", edit(CASE, "delta = 0.02", "delat = 0.02"), None, 2,
     "unknown key 'constraints.delat'"),
    ("no points", edit(LINE, "points = [[0.5, 0.0, 0.0], [0.49, 0.0, -0.05]]\n", ""), None, 2,
     "a 'line' task needs task.points"),
    ("square without corner", edit(CASE, 'kind = "joint"', 'kind = "square"\nduration = 2.0'),
     None, 2, "a 'square' task needs task.upper_left"),
    ("package_dirs int", edit(CASE, 'payload_frame = "tip"', 'payload_frame = "tip"\n'
                                                             "package_dirs = [42]"), None, 2,
     "'robot.package_dirs[0]' must be a string, got 42"),
    ("payload_com short", edit(CASE, "tol = 0.5", "tol = 0.5\npayload_com = [0.0, 0.1]"), None, 2,
     "'search.payload_com' must be a list of 3"),
    ("locked joint string", edit(CASE, 'payload_frame = "tip"', 'payload_frame = "tip"\n'
                                                                'locked_joints = { j = "x" }'),
     None, 2, "'robot.locked_joints.j' must be a finite number"),
    ("nan point", edit(LINE, "[0.49, 0.0, -0.05]", "[nan, 0.0, -0.05]"), None, 2,
     "'task.points[1][0]' must be a finite number, got nan"),
    ("nan seed", edit(CASE, "durations = [1.0]", "durations = [1.0]\nseed = [nan]"), None, 2,
     "'task.seed[0]' must be a finite number"),
    ("seed length", edit(LINE, "duration = 1.0", "duration = 1.0\nseed = [0.0, 1.0]"), None,
     2, "task.seed has 2 values; give one per controlled joint (1: shoulder)"),
    ("seed on a joint task", edit(CASE, "durations = [1.0]", "durations = [1.0]\nseed = [0.0]"),
     None, 2, "task.seed does not apply to a 'joint' task"),
    ("duration on a joint task", edit(CASE, "durations = [1.0]", "durations = [1.0]\nduration = 1.0"),
     None, 2, "task.duration does not apply to a 'joint' task"),
    ("negative side", edit(CASE, 'kind = "joint"\npoints = [[0.0], [-0.01]]\ndurations = [1.0]',
                           'kind = "square"\nupper_left = [0.3, 0.2]\nside = -0.1\nduration = 1.0'),
     None, 2, "a square's side must be a positive length"),
    ("unknown contact", edit(CASE, "delta = 0.02", 'delta = 0.02\ncontacts = ["a", "b", "c"]'),
     None, 2, "[constraints] no frame 'a' in the model"),
    ("prescribed twice", edit(CASE, 'payload_frame = "tip"', 'payload_frame = "tip"\n'
                                                             'prescribed = ["shoulder", "shoulder"]'),
     None, 2, "joint 'shoulder' is listed twice in prescribed"),
    ("locked outside", edit(CASE, 'payload_frame = "tip"', 'payload_frame = "tip"\n'
                                                           'locked_joints = { shoulder = 5.0 }'),
     None, 2, "locked joint 'shoulder' at 5.0 is outside its limits"),
    ("world frame", edit(CASE, 'payload_frame = "tip"', 'payload_frame = "base"'), None, 2,
     "frame 'base' is fixed to the world"),
    ("mass padded", CASE, urdf_edit('<mass value="2.0"/>', '<mass value=" 2.0 "/>'), 2,
     "is not a number as Pinocchio's URDF parser reads it"),
    ("mass underscore", CASE, urdf_edit('<mass value="2.0"/>', '<mass value="2_0"/>'), 2,
     "is not a number as Pinocchio's URDF parser reads it"),
    ("entity", CASE, lambda folder: (folder / "one_link.urdf").write_text(
        '<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY m "2.0">]>' + one_link_urdf().split(
            "?>", 1)[1].replace('"2.0"', '"&m;"')), 2, "declares XML entities"),
    ("no limit", CASE, urdf_edit('<limit lower="-3" upper="3" effort="20.0" velocity="1000000.0"/>',
                                 ""), 2, "joint 'shoulder' (revolute) needs <limit effort="),
    ("two roots", CASE, urdf_edit('<link name="tip"/>', '<link name="tip"/><link name="lost"/>'),
     2, "2 root links"),
    ("continuous limited", edit(CASE, 'payload_frame = "tip"', 'payload_frame = "tip"\n'
                                                               'joint_limits = { shoulder = [-1.0, 1.0] }'),
     urdf_edit('type="revolute"', 'type="continuous"'), 2,
     "joint 'shoulder' is continuous and has no position range"),
    ("dt inf", edit(CASE, "dt = 2e-3", "dt = inf"), None, 2,
     "'simulation.dt' must be a finite number, got inf"),
    ("min singular negative", edit(LINE, 'orientation = "free"',
                                   'orientation = "free"\nmin_singular_value = -1.0'), None, 2,
     "min_singular_value must be a number >= 0"),
    ("min singular nan", edit(LINE, 'orientation = "free"',
                              'orientation = "free"\nmin_singular_value = nan'), None, 2,
     "'task.min_singular_value' must be a finite number"),
    ("delta zero", edit(CASE, "delta = 0.02", "delta = 0.0"), None, 2, "delta must be a positive"),
    ("tol negative", edit(CASE, "tol = 0.5", "tol = -1.0"), None, 2, "tol must be a positive"),
    ("controller kind", CASE + '[controller]\nkind = "pid"\n', None, 2,
     "'controller.kind' must be one of \"exact\""),
    ("order string", CASE + '[controller]\norder = "one"\n', None, 2,
     "'controller.order' must be a whole number"),
    ("bool as number", edit(CASE, "delta = 0.02", "delta = true"), None, 2,
     "'constraints.delta' must be a finite number, got True"),
    ("motor field", CASE + "[robot.motors.shoulder]\nenvelope = \"box\"\ntorque = 3.0\n", None, 2,
     "unknown key 'robot.motors.shoulder.torque'; valid keys here: envelope"),
    ("motor kind", CASE + "[robot.motors.shoulder]\nenvelope = \"ac\"\n", None, 2,
     "'robot.motors.shoulder.envelope' must be one of \"dc\", \"box\", \"datasheet\""),
    ("motor short list", CASE + "[robot.motors]\nshoulder = [20.0]\n", None, 2,
     "'robot.motors.shoulder' must be a list of 2"),
    ("motor unknown joint", CASE + "[robot.motors]\nelbow = [20.0, 3.0]\n", None, 2,
     "no joint 'elbow'"),
    ("box without size", CASE + "[payload]\nshape = \"box\"\n", None, 2,
     "a box payload needs size > 0"),
    ("payload shape", CASE + "[payload]\nshape = \"cone\"\n", None, 2,
     "'payload.shape' must be one of \"point\""),
    ("payload inertia", CASE + "[payload]\nmass = 1.0\ninertia = [1.0, 0, 0, 0.1, 0, 0.1]\n",
     None, 2, "not a rigid body's"),
    ("inertia without mass", CASE + "[payload]\ninertia = [1e-3, 0, 0, 1e-3, 0, 1e-3]\n", None,
     2, "[payload] inertia needs the mass"),
    ("two coms", edit(CASE, "tol = 0.5", "tol = 0.5\npayload_com = [0.0, 0.0, 0.1]") +
     "[payload]\ncom = [0.0, 0.0, 0.1]\n", None, 2, "centre of mass once"),
    ("negative dwell", CASE + "[duty]\ndwell = -1.0\n", None, 2, "dwell must be a time >= 0"),
    ("endless task", edit(CASE, "durations = [1.0]", "durations = [1e6]"), None, 2,
     "needs about"),
    ("urdf missing", edit(CASE, '"one_link.urdf"', '"missing.urdf"'), None, 2, "not found"),
    ("urdf folder", edit(CASE, '"one_link.urdf"', '"sub.urdf"'),
     lambda folder: (folder / "sub.urdf").mkdir(), 2, "is a folder, not a URDF file"),
    ("urdf binary", CASE, lambda folder: (folder / "one_link.urdf").write_bytes(b"\xff\xfe<x"), 2,
     "cannot read the URDF"),
    ("mass inf", CASE, urdf_edit('<mass value="2.0"/>', '<mass value="inf"/>'), 2,
     "link 'arm': <mass value=\"inf\"> is not finite"),
    ("mass overflow", CASE, urdf_edit('<mass value="2.0"/>', '<mass value="1e400"/>'), 2,
     "<mass value=\"1e400\"> is not finite"),
    ("mass negative", CASE, urdf_edit('<mass value="2.0"/>', '<mass value="-2"/>'), 2,
     "is below 0"),
    ("inertia text", CASE, urdf_edit('ixx="0.001"', 'ixx="abc"'), 2,
     "<inertia ixx=\"abc\"> is not a number"),
    ("origin short", CASE, urdf_edit('<origin xyz="0.5 0 0"/>', '<origin xyz="0.5 0"/>'), 2,
     "joint 'tip_fixed': <origin xyz=\"0.5 0\"> has 2 number(s); give 3"),
    ("effort negative", CASE, urdf_edit('effort="20.0"', 'effort="-20"'), 2,
     "joint 'shoulder': <limit effort=\"-20\"> is below 0"),
    ("axis zero", CASE, urdf_edit('<axis xyz="0 1 0"/>', '<axis xyz="0 0 0"/>'), 2,
     "joint 'shoulder': <axis xyz=\"0 0 0\"> has no direction"),
    ("crossed limits", CASE, urdf_edit('lower="-3" upper="3"', 'lower="3" upper="-3"'), 2,
     "joint 'shoulder': lower limit 3.0 >= upper limit -3.0"),
    ("field of another envelope", CASE + '[robot.motors.shoulder]\nenvelope = "dc"\n'
                                         "effort = 5.0\nvelocity = 100.0\n", None, 2,
     "effort belongs to the 'box' envelope, but this motor's envelope is 'dc'"),
    ("friction above the motor", CASE + "[robot.motors.shoulder]\ncoulomb_friction = 25.0\n",
     None, 2, "coulomb_friction 25 N m is above the motor's torque at rest (20 N m"),
    ("gear ratio slip", CASE + "[robot.motors.shoulder]\ngear_ratio = 1e300\n", None, 2,
     "gear_ratio = 1e+300 is outside [0, 100000], beyond any drive"),
    ("sphere radius slip", CASE + '[payload]\nshape = "sphere"\nradius = 1e300\n', None, 2,
     "radius 1e+300 m is over 100 m"),
    ("payload far away", CASE + "[payload]\ncom = [0, 0, 1e10]\n", None, 2,
     "more than 100 m from the payload frame"),
    ("inertia of a tiny mass", CASE + "[payload]\nmass = 1e-300\n"
                                      "inertia = [1e-3, 0, 0, 1e-3, 0, 1e-3]\n", None, 2,
     "radius of gyration"),
]


@pytest.mark.parametrize("text,prepare,code,message", [c[1:] for c in CASE_FILES],
                         ids=[c[0] for c in CASE_FILES])
def test_bad_case_file_is_one_line_with_its_exit_code(folder, capsys, text, prepare, code,
                                                      message):
    if prepare is not None:
        prepare(folder)
    (folder / "case.toml").write_text(text)
    out = folder / "out"
    assert main(["run", str(folder / "case.toml"), "--out", str(out), "--force"]) == code
    err = capsys.readouterr().err
    assert message in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists() or not any(out.iterdir())  # nothing written


@pytest.mark.parametrize("argv,message", [
    (["run", "{folder}"], "is a folder, not a file"),
    (["run", "{folder}/absent.toml"], "not found"),
    (["run", "{case}", "--out", "{case}"], "is a file, not a folder"),
    (["run", "{case}", "--out", "{case}/sub"], "cannot create --out"),
    (["plot", "{folder}"], "not a result folder written by dlcc"),
    (["play", "{folder}/absent"], "not a result folder written by dlcc"),
    (["study", "{folder}/absent.toml"], "study file"),
    (["info", "{folder}/absent.urdf"], "not found"),
], ids=["case folder", "case missing", "out is a file", "out under a file", "plot non-result",
        "play missing", "study missing", "info missing"])
def test_bad_paths_name_the_path(folder, capsys, argv, message):
    (folder / "case.toml").write_text(CASE)
    args = [a.format(folder=folder, case=folder / "case.toml") for a in argv]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


@pytest.mark.parametrize("argv,code,message", [
    (["compare", "{case}", "--controllers", "exact,exact"], 2, "lists exact twice"),
    (["robust", "{case}", "--seed", "-1"], 2, "--seed: must be >= 0"),
    (["optimize", "{case}", "--samples", "1"], 2, "at least 2 collocation samples"),
    (["optimize", "{case}", "--intervals", "10000"], 2, "GiB budget; give fewer --intervals"),
], ids=["compare twice", "robust seed", "optimize samples", "optimize too large"])
def test_analysis_commands_refuse_bad_options_in_one_line(folder, capsys, argv, code, message):
    (folder / "case.toml").write_text(CASE)
    args = [a.format(case=folder / "case.toml") for a in argv] + ["--out", str(folder / "out")]
    try:
        assert main(args) == code
    except SystemExit as exc:  # the parser's refusal
        assert exc.code == code
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err, err
    assert not (folder / "out").exists() or not any((folder / "out").iterdir())


def test_a_study_table_behind_a_link_is_refused(folder, capsys):
    """A chart's table folder that is a link to elsewhere: nothing is written through it."""
    (folder / "case.toml").write_text(CASE)
    elsewhere = folder / "elsewhere"
    elsewhere.mkdir()
    (folder / "out").mkdir()
    (folder / "out" / "one_link_chart").symlink_to(elsewhere)
    assert main(["chart", str(folder / "case.toml"), "--out", str(folder / "out"), "--grid", "2",
                 "--workers", "1"]) == 3
    assert "is a link" in capsys.readouterr().err and not any(elsewhere.iterdir())


def test_bad_cli_numbers_are_refused_by_the_parser(folder, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["play", str(folder), "--fps", "0"])
    assert exc.value.code == 2 and "--fps" in capsys.readouterr().err


def test_dotdot_name_with_force_leaves_the_parent_untouched(folder, capsys):
    out = folder / "nested" / "out"
    out.mkdir(parents=True)
    (folder / "nested" / "keep.txt").write_text("mine")
    (folder / "case.toml").write_text(edit(CASE, '"one_link"', '".."'))
    before = sorted(p.relative_to(folder) for p in folder.rglob("*"))
    assert main(["run", str(folder / "case.toml"), "--out", str(out), "--force"]) == 2
    assert sorted(p.relative_to(folder) for p in folder.rglob("*")) == before
    assert (folder / "nested" / "keep.txt").read_text() == "mine"


def test_force_replaces_only_this_tools_results(folder, capsys):
    (folder / "case.toml").write_text(CASE)
    out = folder / "out"
    (out / "one_link").mkdir(parents=True)
    (out / "one_link" / "notes.txt").write_text("user data")
    assert main(["run", str(folder / "case.toml"), "--out", str(out), "--force"]) == 3
    assert "not a result of this tool" in capsys.readouterr().err
    assert (out / "one_link" / "notes.txt").read_text() == "user data"


def test_force_never_replaces_the_folder_that_holds_the_case_file(folder, capsys):
    """A case file kept inside an earlier result (as dlcc optimize writes optimized.toml) and
    run into that same folder: --force would delete the input, so it is refused."""
    (folder / "case.toml").write_text(CASE)
    out = folder / "out"
    assert main(["run", str(folder / "case.toml"), "--out", str(out), "--figures", "none",
                 "--tol", "0.3"]) == 0
    inside = out / "one_link" / "again.toml"
    inside.write_text(CASE.replace("one_link.urdf", str(folder / "one_link.urdf")))
    capsys.readouterr()
    assert main(["run", str(inside), "--out", str(out), "--force"]) == 3
    assert "which this command reads; --force would delete it" in capsys.readouterr().err
    assert inside.read_text().startswith(CASE[:20])


def test_truncated_run_is_a_clear_error(folder, capsys):
    (folder / "case.toml").write_text(CASE)
    out = folder / "out"
    assert main(["run", str(folder / "case.toml"), "--out", str(out)]) == 0
    npz = out / "one_link" / "run.npz"
    npz.write_bytes(npz.read_bytes()[:100])
    capsys.readouterr()
    assert main(["plot", str(out / "one_link")]) == 2
    assert "cannot read run.npz" in capsys.readouterr().err


def test_joint_names_that_are_mathtext_still_plot(folder, capsys):
    urdf = one_link_urdf().replace('name="shoulder"', r'name="j2_$\bad$"')
    (folder / "one_link.urdf").write_text(urdf)
    (folder / "case.toml").write_text(CASE)
    assert main(["run", str(folder / "case.toml"), "--out", str(folder / "out")]) == 0
    assert main(["plot", str(folder / "out" / "one_link")]) == 0
    assert len(list((folder / "out" / "one_link" / "figures").glob("*.png"))) == 5
    page = (folder / "out" / "one_link" / "report.html").read_text()
    assert r'j2_$\\bad$' in page  # the page's charts show the name as written


def _dlcc(*args, **kwargs):
    return subprocess.Popen([sys.executable, "-m", "dlcc_pin.cli", *map(str, args)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, **kwargs)


def _wait_for(predicate, timeout=120.0):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return False


def test_sigterm_while_writing_keeps_the_old_result_and_leaves_no_half_folder(folder):
    (folder / "case.toml").write_text(CASE)
    out = folder / "out"
    assert main(["run", str(folder / "case.toml"), "--out", str(out)]) == 0
    old = (out / "one_link" / "dlcc.json").read_text()
    proc = _dlcc("run", folder / "case.toml", "--out", out, "--force", "--tol", "0.3")

    def writing():  # the work folder has started to receive the result's files
        return any((work / "robot.urdf").exists() for work in out.glob(".one_link.tmp-*"))

    assert _wait_for(writing)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 128 + signal.SIGTERM
    assert (out / "one_link" / "dlcc.json").read_text() == old  # the old result, whole
    assert json.loads((out / "one_link" / "dlcc-result.json").read_text())["complete"] is True
    assert not list(out.glob(".one_link.*"))  # no half folder left
    assert main(["plot", str(out / "one_link")]) == 0  # the old result still reads
    assert main(["run", str(folder / "case.toml"), "--out", str(out), "--force"]) == 0


def test_killed_run_leaves_nothing_that_blocks_a_rerun(folder):
    (folder / "case.toml").write_text(CASE)
    out = folder / "out"
    proc = _dlcc("run", folder / "case.toml", "--out", out)
    assert _wait_for(lambda: bool(list(out.glob(".one_link.tmp-*"))))
    proc.kill()
    proc.wait()
    assert not (out / "one_link").exists()
    assert main(["run", str(folder / "case.toml"), "--out", str(out)]) == 0  # not refused
    assert not list(out.glob(".one_link.*"))  # the stale work folder was cleaned


STUDY = """
name = "grid"
base = "case.toml"
[axes]
"motors.scale" = [1.0, 1.5]
"""


def test_study_figures_draw_any_axis_values(folder, capsys):
    (folder / "case.toml").write_text(CASE)
    (folder / "study.toml").write_text(STUDY + '"controller.kind" = ["lqr", "1"]\n')
    assert main(["study", str(folder / "study.toml"), "--out", str(folder / "out"),
                 "--workers", "1"]) == 0
    assert len(list((folder / "out" / "grid" / "figures").glob("*.png"))) == 2


def test_a_bad_point_is_an_error_row_and_the_study_goes_on(folder, capsys):
    (folder / "case.toml").write_text(CASE)
    (folder / "study.toml").write_text(STUDY + '"constraints.delta" = [0.02, "wide"]\n')
    assert main(["study", str(folder / "study.toml"), "--out", str(folder / "out"),
                 "--workers", "1"]) == 0
    rows = (folder / "out" / "grid" / "results.csv").read_text().splitlines()
    assert len(rows) == 5 and sum("error: " in r for r in rows) == 2
    assert any("'constraints.delta' must be a finite number, got 'wide'" in r for r in rows)
    assert "2 failed" in capsys.readouterr().out


@pytest.mark.parametrize("text,message", [
    ('name = 3\nbase = "case.toml"\n[axes]\n"motors.scale" = [1.0]\n', "name = 3 must be one"),
    ('base = 3\n[axes]\n"motors.scale" = [1.0]\n', "needs base"),
    ('name = ".."\nbase = "case.toml"\n[axes]\n"motors.scale" = [1.0]\n', "must be one folder"),
    ('base = "case.toml"\n[axes]\n"controller.gain" = [1.0]\n', "unknown axis 'controller.gain'"),
    ('base = "case.toml"\n[axes]\n"motors.scale" = "big"\n', "needs a non-empty list"),
], ids=["name int", "base int", "name dotdot", "unknown axis", "axis not a list"])
def test_bad_study_files(folder, capsys, text, message):
    (folder / "case.toml").write_text(CASE)
    (folder / "study.toml").write_text(text)
    assert main(["study", str(folder / "study.toml"), "--out", str(folder / "out")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


def test_unreachable_scheduler_is_one_line_within_the_timeout(folder, capsys):
    pytest.importorskip("distributed")
    (folder / "case.toml").write_text(CASE)
    (folder / "study.toml").write_text(STUDY)
    start = time.time()
    assert main(["study", str(folder / "study.toml"), "--out", str(folder / "out"),
                 "--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert time.time() - start < 30
    err = capsys.readouterr().err
    assert "no Dask scheduler answers at tcp://127.0.0.1:9" in err and err.count("\n") == 1


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


@pytest.mark.skipif(not Path("/proc").exists(), reason="needs /proc to find the workers")
def test_kill_9_of_a_two_worker_study_leaves_no_worker_behind(folder):
    (folder / "case.toml").write_text(CASE)
    (folder / "study.toml").write_text(STUDY + '"constraints.delta" = [0.01, 0.02, 0.03]\n')
    proc = _dlcc("study", folder / "study.toml", "--out", folder / "out", "--workers", "2")
    assert _wait_for(lambda: len(_children(proc.pid)) >= 2)
    workers = _children(proc.pid)
    proc.kill()
    proc.wait()

    def gone():
        return not any(Path(f"/proc/{pid}").exists() and "Z" not in _state(pid) for pid in workers)

    assert _wait_for(gone, timeout=15)


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "Z"


def test_dask_workers_in_another_folder_get_absolute_paths(folder, tmp_path_factory, monkeypatch):
    distributed = pytest.importorskip("distributed")
    from dlcc_pin.files.study import executor, read_study, run_study

    (folder / "case.toml").write_text(CASE)
    (folder / "study.toml").write_text(STUDY)
    elsewhere = tmp_path_factory.mktemp("elsewhere")
    monkeypatch.chdir(elsewhere)  # the workers start here, far from the case and its URDF
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None, host="127.0.0.1") as cluster:
        monkeypatch.chdir(folder)
        with executor(scheduler=cluster.scheduler_address) as pool:
            rows = run_study(read_study(Path("study.toml")), Path("out") / "grid", pool)
    assert [r["status"] for r in rows] == ["ok", "ok"]


def test_torn_row_is_discarded_and_recomputed_on_resume(folder):
    from dlcc_pin.files.study import executor, read_study, run_study

    (folder / "case.toml").write_text(CASE)
    (folder / "study.toml").write_text(STUDY)
    study = read_study(folder / "study.toml")
    table = folder / "out" / "grid"
    first = run_study(study, table, executor(workers=1))
    lines = (table / "rows.jsonl").read_text().splitlines(keepends=True)
    assert len(lines) == 3  # header and two rows
    (table / "rows.jsonl").write_text("".join(lines[:2]) + lines[2][: len(lines[2]) // 2])
    again = run_study(study, table, executor(workers=1))
    assert [r["dlcc_kg"] for r in again] == [r["dlcc_kg"] for r in first]
    assert len((table / "rows.jsonl").read_text().splitlines()) == 3  # torn line replaced
    assert all(json.loads(line) for line in (table / "rows.jsonl").read_text().splitlines())


def test_rerun_with_other_axes_is_refused_and_failed_rows_are_retried(folder, capsys):
    (folder / "case.toml").write_text(CASE)
    (folder / "study.toml").write_text(STUDY.replace("[1.0, 1.5]", "[1.0, -1.0]"))
    out, rows = ["--out", str(folder / "out"), "--workers", "1"], folder / "out" / "grid" / "rows.jsonl"
    assert main(["study", str(folder / "study.toml"), *out]) == 0
    assert len(rows.read_text().splitlines()) == 3  # header, one ok row, one error row
    assert main(["study", str(folder / "study.toml"), *out]) == 0
    assert len(rows.read_text().splitlines()) == 4  # the failed point ran again, the ok one not
    assert main(["study", str(folder / "study.toml"), *out, "--keep-failed"]) == 0
    assert len(rows.read_text().splitlines()) == 4
    (folder / "study.toml").write_text(STUDY.replace('"motors.scale"', '"controller.r_scale"'))
    capsys.readouterr()
    assert main(["study", str(folder / "study.toml"), *out]) == 2
    assert "holds a study over the axes ['motors.scale']" in capsys.readouterr().err
