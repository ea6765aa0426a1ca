"""Bad and hostile input through the `dlcc` command: every expected failure is exit 2 (or 3 for an
output that exists) and one line naming the key, the file or the path; nothing outside --out is
touched; an interrupted write leaves the old result or none."""

import contextlib
import csv
import functools
import hashlib
import io
import json
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path
from stat import S_IFCHR, S_ISFIFO, S_ISREG

import numpy as np
import pytest
import tomllib
from conftest import ONE_LINK_CASE, named_arm, one_link_urdf

from dlcc_pin import parallel
from dlcc_pin.cli import main
from dlcc_pin.files import case_build, case_read
from dlcc_pin.files.results import check_name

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
    err = capsys.readouterr().err
    assert "cannot read" in err and "run.npz" in err and err.count("\n") == 1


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
    (folder / "study.toml").write_text(STUDY + '"controller.kind" = ["lqr", "exact"]\n')
    assert main(["study", str(folder / "study.toml"), "--out", str(folder / "out"),
                 "--workers", "1"]) == 0
    assert len(list((folder / "out" / "grid" / "figures").glob("*.png"))) == 2


def test_a_bad_point_is_refused_before_anything_runs(folder, capsys):
    """A value of the wrong type at one grid point: exit 2 naming the point and the key, and
    nothing written (issue 27: a 10,000-point study would find out at the end)."""
    (folder / "case.toml").write_text(CASE)
    (folder / "study.toml").write_text(STUDY + '"constraints.delta" = [0.02, ["0.02"]]\n')
    assert main(["study", str(folder / "study.toml"), "--out", str(folder / "out"),
                 "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'constraints.delta': ['0.02']" in err, err
    assert "'constraints.delta' must be a finite number" in err
    assert not (folder / "out" / "grid").exists()


def test_a_point_that_fails_when_it_runs_is_an_error_row_and_the_study_goes_on(folder, capsys):
    (folder / "case.toml").write_text(CASE)
    (folder / "study.toml").write_text(STUDY + '"search.max_mass" = [10.0, 0.6]\n')
    assert main(["study", str(folder / "study.toml"), "--out", str(folder / "out"),
                 "--workers", "1"]) == 0
    rows = (folder / "out" / "grid" / "results.csv").read_text().splitlines()
    assert len(rows) == 5 and sum("error: " in r for r in rows) == 2
    assert sum("still feasible at max_mass = 0.6 kg" in r for r in rows) == 2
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
    said = [line for line in capsys.readouterr().err.splitlines()
            if not line.startswith("  working:")]  # the heartbeat, when the 10 s wait meets it
    assert len(said) == 1 and "no Dask scheduler answers at tcp://127.0.0.1:9" in said[0]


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


@pytest.mark.skipif(not Path("/proc").exists(), reason="needs /proc to find the workers")
def test_a_two_point_study_starts_at_most_two_workers_however_many_are_asked(folder):
    """Issue 38: ``--workers 100000`` on a 2-point study forked more than 1,500 processes; the
    workers are capped by the cores (the cap said) and by the points, started as needed."""
    (folder / "case.toml").write_text(CASE)
    (folder / "study.toml").write_text(STUDY)  # two points
    proc = subprocess.Popen([sys.executable, "-m", "dlcc_pin.cli", "study", folder / "study.toml",
                             "--out", folder / "out", "--workers", "100000"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    seen = set()
    while proc.poll() is None:
        seen.update(_children(proc.pid))
        time.sleep(0.01)
    with proc.stderr:
        err = proc.stderr.read()
    assert proc.returncode == 0, err
    assert 1 <= len(seen) <= 2
    assert f"100000 worker processes asked, but this process may run on {parallel.cores()} " \
           "cores" in err


@pytest.mark.skipif(not Path("/proc").exists(), reason="needs /proc to find the workers")
def test_sigterm_of_a_two_worker_study_ends_its_workers(folder):
    (folder / "case.toml").write_text(CASE)
    (folder / "study.toml").write_text(STUDY + '"constraints.delta" = [0.01, 0.02, 0.03]\n')
    proc = _dlcc("study", folder / "study.toml", "--out", folder / "out", "--workers", "2")
    assert _wait_for(lambda: len(_children(proc.pid)) >= 2)
    workers = _children(proc.pid)
    proc.terminate()
    assert proc.wait(timeout=60) == 128 + signal.SIGTERM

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
    from dlcc_pin.files.study import read_study
    from dlcc_pin.files.study_run import run_study
    from dlcc_pin.parallel import executor

    (folder / "case.toml").write_text(CASE)
    (folder / "study.toml").write_text(STUDY)
    elsewhere = tmp_path_factory.mktemp("elsewhere")
    monkeypatch.chdir(elsewhere)  # the workers start here, far from the case and its URDF
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=":0", host="127.0.0.1") as cluster:
        monkeypatch.chdir(folder)
        with executor(scheduler=cluster.scheduler_address) as pool:
            rows = run_study(read_study(Path("study.toml")), Path("out") / "grid", pool)
    assert [r["status"] for r in rows] == ["ok", "ok"]


def test_torn_row_is_discarded_and_recomputed_on_resume(folder):
    from dlcc_pin.files.study import read_study
    from dlcc_pin.files.study_run import run_study
    from dlcc_pin.parallel import executor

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
    (folder / "study.toml").write_text(STUDY.replace('"motors.scale" = [1.0, 1.5]',
                                                     '"search.max_mass" = [10.0, 0.6]'))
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
    assert "holds a study over the axes ['search.max_mass']" in capsys.readouterr().err


# ============================================================================== the audit table
# Issue 27's audit: hostile inputs over every command, each run in this process and classified
# (:func:`classify`): good (the expected exit code, one line on stderr naming what the
# expectation says, nothing outside --out touched), weak (handled without a traceback, but the
# line does not name it, or accepted silently: a setting that does nothing, a tampered value
# shown) or bad (a traceback, a hang, a wrong answer a check catches, a write through a link,
# data lost). A FILL_IN row expects exit 4 (init wrote a case to fill in: its check reads the
# case's text), no error line; any other exit is weak or, out of 0, 2, 3, 130, bad. `python
# tests/hostile_audit.py` prints the counts per class; the test below holds every row good.


@dataclass
class Ctx:
    """The folder a row runs in: its case file, --out, a copy of a finished result (``res``),
    a user's folder that nothing may touch, and the base result's folder."""

    folder: Path
    base: Path | None = None

    @property
    def case(self) -> Path:
        return self.folder / "case.toml"

    @property
    def out(self) -> Path:
        return self.folder / "out"

    @property
    def res(self) -> Path:  # where CASE's result goes with --out {folder}
        return self.folder / "one_link"

    @property
    def user(self) -> Path:
        return self.folder / "user"


@dataclass
class Row:
    """One hostile input: ``argv`` (``{case}``, ``{out}``, ``{res}``, ``{folder}``, ``{user}``
    filled in), what must happen (``expect``), what to set up first and what to check after
    (``check(ctx)``: None when nothing was lost, else what was)."""

    kind: str
    name: str
    argv: tuple
    expect: tuple
    prepare: object = None
    check: object = None
    case: str = CASE


def refuse(code: int, *fragments: str) -> tuple:
    return ("refuse", code, fragments)


def warn(*fragments: str) -> tuple:
    return ("warn", 0, fragments)


OK, CLEAN = ("ok", 0, ()), ("clean", 0, ())
FILL_IN = ("fill", 4, ())  # exit 4: `dlcc init` wrote a case to fill in (the check reads it)
RUN = ("run", "{case}", "--out", "{out}", "--figures", "none")


def _case_row(name: str, text: str, *fragments: str, code: int = 2, expect=None, prepare=None,
              argv=RUN, check=None) -> Row:
    return Row("case-file keys", name, argv, expect or refuse(code, *fragments), prepare, check,
               text)


def _set_case(key: str, value: str, text: str = CASE) -> str:
    """``text`` with ``key = value`` in its section (``section.key``; a new section is added)."""
    section, name = key.rsplit(".", 1)
    lines, header = text.splitlines(), f"[{section}]"
    if header not in lines:
        return text + f"\n{header}\n{name} = {value}\n"
    start = lines.index(header) + 1
    end = next((i for i in range(start, len(lines)) if lines[i].startswith("[")), len(lines))
    body = [line for line in lines[start:end] if not line.startswith(f"{name} =")]
    return "\n".join(lines[:start] + body + [f"{name} = {value}"] + lines[end:]) + "\n"


DEEP_ARRAY = "[" * 100000 + "]" * 100000
CASE_ROWS = [
    _case_row("deep array", _set_case("task.points", DEEP_ARRAY), "nest"),
    _case_row("70-deep array", _set_case("task.points", "[" * 70 + "]" * 70), "nest"),
    _case_row("deep inline table", CASE + "[extra]\nx = " + "{a = " * 400 + "1" + "}" * 400 + "\n",
              "nest"),
    _case_row("400-digit delta", _set_case("constraints.delta", "1" * 400), "constraints.delta"),
    _case_row("400-digit dt", _set_case("simulation.dt", "1" * 400), "simulation.dt"),
    _case_row("400-digit negative tol", _set_case("search.tol", "-" + "9" * 400), "search.tol"),
    _case_row("delta string", _set_case("constraints.delta", '"0.02"'), "constraints.delta"),
    _case_row("delta list", _set_case("constraints.delta", "[0.02]"), "constraints.delta"),
    _case_row("delta table", _set_case("constraints.delta", "{a = 1}"), "constraints.delta"),
    _case_row("delta underflow", _set_case("constraints.delta", "1e-400"), "delta"),
    _case_row("delta overflow", _set_case("constraints.delta", "1e400"), "constraints.delta"),
    _case_row("delta negative zero", _set_case("constraints.delta", "-0.0"), "delta"),
    _case_row("delta a km", _set_case("constraints.delta", "1e4"), "delta"),
    _case_row("dt zero", _set_case("simulation.dt", "0.0"), "dt"),
    _case_row("dt negative", _set_case("simulation.dt", "-1e-3"), "dt"),
    _case_row("dt a picosecond", _set_case("simulation.control_period", "1e-12",
                                           _set_case("simulation.dt", "1e-12")), "budget"),
    _case_row("period not a multiple", _set_case("simulation.control_period", "3e-3"),
              "whole number"),
    _case_row("period below dt", _set_case("simulation.control_period", "1e-3"), "whole number"),
    _case_row("duration zero", edit(CASE, "durations = [1.0]", "durations = [0.0]"), "duration"),
    _case_row("duration negative", edit(CASE, "durations = [1.0]", "durations = [-1.0]"),
              "duration"),
    _case_row("durations empty", edit(CASE, "durations = [1.0]", "durations = []"), "durations"),
    _case_row("duration 1e300", edit(CASE, "durations = [1.0]", "durations = [1e300]"),
              "budget"),
    _case_row("duration below a step", edit(CASE, "durations = [1.0]", "durations = [1e-9]"),
              "duration"),
    _case_row("points empty", edit(CASE, "points = [[0.0], [-0.01]]", "points = []"), "points"),
    _case_row("one point", edit(CASE, "points = [[0.0], [-0.01]]", "points = [[0.0]]"),
              "points"),
    _case_row("points of two joints", edit(CASE, "points = [[0.0], [-0.01]]",
                                           "points = [[0.0, 1.0], [0.0, 1.0]]"), "joint"),
    _case_row("points ragged", edit(CASE, "points = [[0.0], [-0.01]]",
                                    "points = [[0.0], [-0.01, 0.0]]"), "points"),
    _case_row("point inf", edit(CASE, "[-0.01]]", "[inf]]"), "task.points[1][0]"),
    _case_row("point outside the limits", edit(CASE, "[-0.01]]", "[-5.0]]"), "limit"),
    _case_row("timing unknown", _set_case("task.timing", '"cubic"'), "task.timing"),
    _case_row("timing a number", _set_case("task.timing", "3"), "task.timing"),
    _case_row("kind unknown", edit(CASE, 'kind = "joint"', 'kind = "circle"'), "task.kind"),
    _case_row("kind missing", edit(CASE, 'kind = "joint"\n', ""), "kind"),
    _case_row("no robot section", CASE.replace("[robot]\n", "[robotx]\n"), "robotx"),
    _case_row("urdf empty", edit(CASE, '"one_link.urdf"', '""'), "urdf"),
    _case_row("urdf a number", edit(CASE, '"one_link.urdf"', "42"), "robot.urdf"),
    _case_row("urdf a folder name", edit(CASE, '"one_link.urdf"', '"."'), "folder"),
    _case_row("frame unknown", edit(CASE, '"tip"', '"nope"'), "nope"),
    _case_row("frame a number", edit(CASE, '"tip"', "7"), "robot.payload_frame"),
    _case_row("locked nan", _set_case("robot.locked_joints", "{ shoulder = nan }"),
              "robot.locked_joints.shoulder"),
    _case_row("limits one number", _set_case("robot.joint_limits", "{ shoulder = [1.0] }"),
              "robot.joint_limits.shoulder"),
    _case_row("limits crossed", _set_case("robot.joint_limits", "{ shoulder = [2.0, 1.0] }"),
              "shoulder"),
    _case_row("limits of no joint", _set_case("robot.joint_limits", "{ nope = [0.0, 1.0] }"),
              "nope"),
    _case_row("inertia_check unknown", _set_case("robot.inertia_check", '"maybe"'),
              "robot.inertia_check"),
    _case_row("package_dirs a string", _set_case("robot.package_dirs", '"x"'),
              "robot.package_dirs"),
    _case_row("prescribed unknown", _set_case("robot.prescribed", '["nope"]'), "nope"),
    _case_row("motor a word", CASE + "[robot.motors]\nshoulder = \"big\"\n",
              "robot.motors.shoulder"),
    _case_row("motor pair nan", CASE + "[robot.motors]\nshoulder = [20.0, nan]\n",
              "robot.motors.shoulder"),
    _case_row("effort negative", _set_case("robot.motors.shoulder.effort", "-1.0"), "effort"),
    _case_row("efficiency just above 1", _set_case("robot.motors.shoulder.efficiency",
                                                   "1.0000001"), "1.0000001"),
    _case_row("efficiency zero", _set_case("robot.motors.shoulder.efficiency", "0.0"),
              "efficiency"),
    _case_row("gear ratio zero", _set_case("robot.motors.shoulder.gear_ratio", "0.0"),
              "gear_ratio"),
    _case_row("rotor inertia a ton", _set_case("robot.motors.shoulder.rotor_inertia", "1e9"),
              "rotor_inertia"),
    _case_row("viscous too stiff", _set_case("robot.motors.shoulder.viscous_friction", "1e6"),
              "viscous"),
    _case_row("coulomb negative", _set_case("robot.motors.shoulder.coulomb_friction", "-1.0"),
              "coulomb_friction"),
    _case_row("side unknown", _set_case("robot.motors.shoulder.side", '"left"'),
              "robot.motors.shoulder.side"),
    _case_row("speed limit zero", _set_case("robot.motors.shoulder.speed_limit", "0.0"),
              "speed_limit"),
    _case_row("rated torque zero", _set_case("robot.motors.shoulder.rated_torque", "0.0"),
              "rated_torque"),
    _case_row("datasheet without rated speed", CASE + "[robot.motors.shoulder]\nenvelope = "
              "\"datasheet\"\npeak_torque = 20.0\nno_load_speed = 10.0\n", "rated_speed"),
    _case_row("datasheet rated above no-load", CASE + "[robot.motors.shoulder]\nenvelope = "
              "\"datasheet\"\npeak_torque = 20.0\nrated_speed = 20.0\nno_load_speed = 10.0\n",
              "rated_speed"),
    _case_row("stall torque 1e8", CASE + "[robot.motors.shoulder]\nenvelope = \"dc\"\n"
              "stall_torque = 1e8\nno_load_speed = 10.0\n", "stall_torque"),
    _case_row("order 9", _set_case("controller.order", "9", _set_case("controller.kind",
                                                                       '"series"')), "order"),
    _case_row("order negative", _set_case("controller.order", "-1", _set_case(
        "controller.kind", '"series"')), "order"),
    _case_row("q_scale zero", _set_case("controller.q_scale", "0.0"), "q_scale"),
    _case_row("r_scale 1e13", _set_case("controller.r_scale", "1e13"), "r_scale"),
    _case_row("payload_error -1", _set_case("controller.payload_error", "-1.0"), "payload_error"),
    _case_row("feedforward unknown", _set_case("controller.feedforward", '"magic"'),
              "controller.feedforward"),
    _case_row("feedforward against the law", _set_case("controller.feedforward", '"none"',
                                                       _set_case("controller.kind",
                                                                 '"computed_torque"')),
              "feedforward"),
    _case_row("Q in a file", _set_case("controller.Q", "[1.0]"), "controller.Q"),
    _case_row("nodes zero", _set_case("controller.nodes", "0"), "nodes"),
    _case_row("solver unknown", _set_case("controller.solver", '"lapack"'), "controller.solver"),
    _case_row("max_mass 1e7", _set_case("search.max_mass", "1e7"), "max_mass"),
    _case_row("max_simulations 1", _set_case("search.max_simulations", "1"), "max_simulations"),
    _case_row("sensitivities unknown", _set_case("search.sensitivities", '"some"'),
              "search.sensitivities"),
    _case_row("long a word", _set_case("search.long", '"yes"'), "search.long"),
    _case_row("payload_com nan", _set_case("search.payload_com", "[0.0, 0.0, nan]"),
              "search.payload_com"),
    _case_row("box of two edges", CASE + "[payload]\nshape = \"box\"\nsize = [0.1, 0.1]\n",
              "payload.size"),
    _case_row("box edge negative", CASE + "[payload]\nshape = \"box\"\nsize = [0.1, 0.1, -0.1]\n",
              "size"),
    _case_row("cylinder without length", CASE + "[payload]\nshape = \"cylinder\"\nradius = 0.1\n",
              "length"),
    _case_row("inertia of three", CASE + "[payload]\nmass = 1.0\ninertia = [1.0, 2.0, 3.0]\n",
              "inertia"),
    _case_row("inertia asymmetric", CASE + "[payload]\nmass = 1.0\ninertia = [[1e-3, 1e-4, 0], "
              "[0, 1e-3, 0], [0, 0, 1e-3]]\n", "symmetric"),
    _case_row("com a word", CASE + "[payload]\ncom = \"x\"\n", "payload.com"),
    _case_row("dwell nan", CASE + "[duty]\ndwell = nan\n", "duty.dwell"),
    _case_row("delta_angle zero", _set_case("constraints.delta_angle", "0.0"), "delta_angle"),
    _case_row("delta_angle negative", _set_case("constraints.delta_angle", "-1.0"),
              "delta_angle"),
    _case_row("contacts a word", _set_case("constraints.contacts", '"abc"'),
              "constraints.contacts"),
    _case_row("orientation unknown", edit(LINE, 'orientation = "free"', 'orientation = "sideways"'),
              "task.orientation"),
    _case_row("relative without seed", _set_case("task.relative", "true", LINE), "seed"),
    _case_row("base of a fixed robot", CASE + "[task.base]\npoints = [[0.0, 0.0], [1.0, 0.0]]\n"
              "durations = [1.0]\nL0 = 0.1\n", "base"),
    _case_row("name unicode", edit(CASE, '"one_link"', '"\u00e9t\u00e9"'), "folder name"),
    _case_row("name 200 letters", edit(CASE, '"one_link"', '"' + "a" * 200 + '"'), "folder name"),
    _case_row("name with a slash", edit(CASE, '"one_link"', '"a/b"'), "folder name"),
    _case_row("name hidden", edit(CASE, '"one_link"', '".hidden"'), "folder name"),
    _case_row("memory budget tiny", _set_case("simulation.memory_budget_gib", "1e-9"), "budget"),
    _case_row("max joint error zero", _set_case("simulation.max_joint_error", "0.0"),
              "max_joint_error"),
    _case_row("check every zero", _set_case("simulation.check_every", "0"), "check_every"),
    _case_row("saturate a number", _set_case("simulation.saturate", "1"), "simulation.saturate"),
    _case_row("duplicate key", CASE + "[search]\ntol = 0.5\n", "TOML"),
    _case_row("a 10^4 s motion", edit(CASE, "durations = [1.0]", "durations = [10000.0]"),
              "budget"),
]


def _write_file(name: str, data):
    def prepare(ctx):
        path = ctx.folder / name
        path.write_bytes(data if isinstance(data, bytes) else data.encode())
    return prepare


def _fifo(ctx):
    ctx.case.unlink()
    os.mkfifo(ctx.case)


FILE_ROWS = [
    _case_row("case file 20 MB", CASE + "#" * (20 * 2**20) + "\n", "MiB"),
    _case_row("case file binary", CASE, "case.toml", prepare=_write_file("case.toml",
                                                                          b"\x00\xff\xfe" * 100)),
    _case_row("case file UTF-16", CASE, "case.toml", prepare=_write_file(
        "case.toml", CASE.encode("utf-16"))),
    _case_row("case file a FIFO", CASE, "not a regular file", prepare=_fifo),
    _case_row("case file with a BOM", CASE, expect=OK, prepare=_write_file(
        "case.toml", "\ufeff" + CASE)),
    _case_row("study file 100000 deep", CASE, "nest", prepare=_write_file(
        "study.toml", STUDY + '"constraints.delta" = ' + DEEP_ARRAY + "\n"),
        argv=("study", "{folder}/study.toml", "--out", "{out}", "--workers", "1")),
    _case_row("study file 20 MB", CASE, "MiB", prepare=_write_file(
        "study.toml", STUDY + "#" * (20 * 2**20) + "\n"),
        argv=("study", "{folder}/study.toml", "--out", "{out}", "--workers", "1")),
    _case_row("info of a 100000-deep case file", _set_case("task.points", DEEP_ARRAY), "nest",
              argv=("info", "{case}")),
    Row("command-line flags", "robots with an argument", ("robots", "ur5"),
        refuse(2, "unrecognized")),
]


def _urdf(old: str, new: str):
    change = urdf_edit(old, new)
    return lambda ctx: change(ctx.folder)


def _urdf_row(name: str, prepare, *fragments: str, expect=None, argv=RUN, check=None,
              case: str = CASE) -> Row:
    return Row("URDF contents", name, argv, expect or refuse(2, *fragments), prepare, check, case)


def _chain(n: int, mass: str = "1.0") -> str:
    links = ['<?xml version="1.0"?>\n<robot name="chain">\n<link name="base"/>']
    for i in range(n):
        parent = "base" if i == 0 else f"l{i - 1}"
        links.append(f'<link name="l{i}"><inertial><mass value="{mass}"/><inertia ixx="0.01" '
                     f'iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>'
                     f'<joint name="j{i}" type="revolute"><parent link="{parent}"/><child '
                     f'link="l{i}"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/><limit lower="-3" '
                     'upper="3" effort="100" velocity="10"/></joint>')
    return "\n".join(links) + "\n</robot>\n"


def _chain_file(n: int):
    return lambda ctx: (ctx.folder / "chain.urdf").write_text(_chain(n))


INFO_CHAIN = ("info", "{folder}/chain.urdf")
URDF_ROWS = [
    _urdf_row("mass 1e300", _urdf('<mass value="2.0"/>', '<mass value="1e300"/>'), "mass"),
    _urdf_row("mass 1e6", _urdf('<mass value="2.0"/>', '<mass value="1e6"/>'), "mass"),
    _urdf_row("inertia 1e300", _urdf('ixx="0.001"', 'ixx="1e300"'), "ixx"),
    _urdf_row("origin 1e300", _urdf('<origin xyz="0.5 0 0"/>', '<origin xyz="1e300 0 0"/>'),
              "xyz"),
    _urdf_row("rpy 1e300", _urdf('<origin xyz="0.5 0 0"/>', '<origin xyz="0.5 0 0" '
                                                            'rpy="1e300 0 0"/>'), "rpy"),
    _urdf_row("axis 1e300", _urdf('<axis xyz="0 1 0"/>', '<axis xyz="0 1e300 0"/>'), "axis"),
    _urdf_row("limits 1e300", _urdf('lower="-3" upper="3"', 'lower="-1e300" upper="1e300"'),
              "lower"),
    _urdf_row("effort 1e300", _urdf('effort="20.0"', 'effort="1e300"'), "effort"),
    _urdf_row("velocity 1e300", _urdf('velocity="1000000.0"', 'velocity="1e300"'), "velocity"),
    _urdf_row("damping 1e300", _urdf("<axis xyz=\"0 1 0\"/>", '<axis xyz="0 1 0"/><dynamics '
                                                              'damping="1e300"/>'), "damping"),
    _urdf_row("friction 1e300", _urdf("<axis xyz=\"0 1 0\"/>", '<axis xyz="0 1 0"/><dynamics '
                                                               'friction="1e300"/>'), "friction"),
    _urdf_row("200000-deep elements", _urdf('<link name="tip"/>', '<link name="tip"/>' + "<a>"
                                            * 200000 + "</a>" * 200000), "nest"),
    _urdf_row("250-joint chain", _chain_file(250), "moving joints", argv=INFO_CHAIN),
    _urdf_row("1500-joint chain", _chain_file(1500), "moving joints", argv=INFO_CHAIN),
    _urdf_row("201-joint chain", _chain_file(201), "moving joints", argv=INFO_CHAIN),
    _urdf_row("40-joint chain", _chain_file(40), expect=OK, argv=INFO_CHAIN),
    _urdf_row("mass 1e-300", _urdf('<mass value="2.0"/>', '<mass value="1e-300"/>'),
              expect=CLEAN),
    _urdf_row("mass underflows to 0", _urdf('<mass value="2.0"/>', '<mass value="1e-400"/>'),
              expect=CLEAN),
    _urdf_row("URDF 70 MB", lambda ctx: (ctx.folder / "one_link.urdf").write_text(
        one_link_urdf() + "<!--" + "x" * (70 * 2**20) + "-->"), "MiB"),
    _urdf_row("URDF all zero bytes", lambda ctx: (ctx.folder / "one_link.urdf").write_bytes(
        b"\x00" * 1000), "URDF"),
    _urdf_row("URDF empty", lambda ctx: (ctx.folder / "one_link.urdf").write_text(""), "URDF"),
    _urdf_row("root not robot", lambda ctx: (ctx.folder / "one_link.urdf").write_text(
        "<sdf/>"), "<robot>"),
    _urdf_row("external entity", lambda ctx: (ctx.folder / "one_link.urdf").write_text(
        '<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
        + one_link_urdf().split("?>", 1)[1]), "entities"),
    _urdf_row("negative inertia", _urdf('iyy="', 'iyy="-'), "rigid body"),
    _urdf_row("floating joint", _urdf('type="revolute"', 'type="floating"'), "floating"),
    _urdf_row("planar joint", _urdf('type="revolute"', 'type="planar"'), "planar"),
    _urdf_row("joint without a type", _urdf('type="revolute"', ""), "type"),
    _urdf_row("lower a word", _urdf('lower="-3"', 'lower="abc"'), "lower"),
    _urdf_row("effort empty", _urdf('effort="20.0"', 'effort=""'), "effort"),
    _urdf_row("origin of four", _urdf('<origin xyz="0.5 0 0"/>', '<origin xyz="0.5 0 0 1"/>'),
              "xyz"),
    _urdf_row("axis of two", _urdf('<axis xyz="0 1 0"/>', '<axis xyz="0 1"/>'), "axis"),
    _urdf_row("velocity zero", _urdf('velocity="1000000.0"', 'velocity="0"'), "velocity"),
    _urdf_row("effort zero", _urdf('effort="20.0"', 'effort="0"'), "effort"),
    _urdf_row("mimic joint", _urdf('<axis xyz="0 1 0"/>', '<axis xyz="0 1 0"/><mimic '
                                                          'joint="x"/>'), "mimic"),
    _urdf_row("joint to no link", _urdf('<child link="arm"/>', '<child link="nope"/>'), "nope"),
    _urdf_row("mesh outside", _urdf('<link name="tip"/>', '<link name="tip"><visual><geometry>'
                                    '<mesh filename="/etc/passwd"/></geometry></visual></link>'),
              expect=CLEAN),
    _urdf_row("latin-1 with its declaration", lambda ctx: (ctx.folder / "one_link.urdf")
              .write_bytes(one_link_urdf().replace('<?xml version="1.0"?>', '<?xml version="1.0" '
                                                   'encoding="ISO-8859-1"?>').replace(
                  '<robot name="one_link">', '<robot name="one_link"><!-- \u00e9 -->').encode(
                      "latin-1")), expect=OK),
]


def _json_at(ctx, name: str, path: tuple, value=None, delete: bool = False):
    """Set (or delete) the value at ``path`` (keys and indices) of the result's JSON ``name``."""
    file = ctx.res / name
    data = json.loads(file.read_text())
    place = data
    for key in path[:-1]:
        place = place[key]
    if delete:
        del place[path[-1]]
    else:
        place[path[-1]] = value
    file.write_text(json.dumps(data))


def _tamper(name: str, path: tuple, value=None, delete: bool = False):
    return lambda ctx: _json_at(ctx, name, path, value, delete)


def _replace(name: str, data):
    return lambda ctx: (ctx.res / name).write_bytes(data if isinstance(data, bytes)
                                                    else data.encode())


def _npz_edit(name: str, change):
    """``change(arrays)`` on the result's ``name`` (.npz), saved back."""
    def prepare(ctx):
        with np.load(ctx.res / name) as z:
            arrays = {k: z[k] for k in z.files}
        change(arrays)
        np.savez(ctx.res / name, **arrays)
    return prepare


def _with_sha(text_of):
    """Replace robot.urdf by ``text_of(old text)`` and robot.json's sha256 with its own."""
    def prepare(ctx):
        text = text_of((ctx.res / "robot.urdf").read_text())
        (ctx.res / "robot.urdf").write_text(text)
        _json_at(ctx, "robot.json", ("urdf_sha256",), hashlib.sha256(text.encode()).hexdigest())
    return prepare


def _lying_header(ctx):
    """run.npz whose 'error' array claims 10^12 rows."""
    with np.load(ctx.res / "run.npz") as z:
        arrays = {k: z[k] for k in z.files}
    buffer = io.BytesIO()
    np.lib.format.write_array(buffer, arrays["error"])
    raw = buffer.getvalue().replace(f"({len(arrays['error'])},)".encode(), b"(1000000000000,)")
    with zipfile.ZipFile(ctx.res / "run.npz", "w") as z:
        for k, v in arrays.items():
            if k != "error":
                with z.open(f"{k}.npy", "w") as f:
                    np.lib.format.write_array(f, v)
        z.writestr("error.npy", raw)


REPORT, PLOT, PLAY = ("report", "{res}", "--no-playback"), ("plot", "{res}"), ("play", "{res}")
FORCE = ("run", "{case}", "--out", "{folder}", "--force", "--figures", "none", "--tol", "0.5")


def _tampered(name: str, prepare, *fragments: str, argv=REPORT, expect=None, check=None) -> Row:
    return Row("tampered result folders", name, argv, expect or refuse(2, *fragments), prepare,
               check)


def _record_rows(file: str, cases: list) -> list[Row]:
    return [_tampered(f"{file} {label}", _tamper(file, path, value), *fragments)
            for label, path, value, *fragments in cases]


DLCC_CASES = [  # (label, key path, value, what the line names)
    ("dlcc_kg a word", ("dlcc_kg",), "abc", "dlcc_kg"),
    ("dlcc_kg -5", ("dlcc_kg",), -5, "dlcc_kg"),
    ("dlcc_kg nan", ("dlcc_kg",), "nan", "dlcc_kg"),
    ("dlcc_kg inf", ("dlcc_kg",), "inf", "dlcc_kg"),
    ("dlcc_kg 1e300", ("dlcc_kg",), 1e300, "dlcc_kg"),
    ("dlcc_kg true", ("dlcc_kg",), True, "dlcc_kg"),
    ("tol_kg a word", ("tol_kg",), "x", "tol_kg"),
    ("tol_kg zero", ("tol_kg",), 0, "tol_kg"),
    ("binding a word", ("binding",), "torque", "binding"),
    ("binding.time a word", ("binding", "time"), "abc", "binding.time"),
    ("binding.constraint a number", ("binding", "constraint"), 5, "binding.constraint"),
    ("binding.joint null", ("binding", "joint"), None, "binding.joint"),
    ("margins a list", ("margins_at_dlcc",), [1], "margins_at_dlcc"),
    ("margin a word", ("margins_at_dlcc", "torque"), "x", "margins_at_dlcc.torque"),
    ("fails_above_with a word", ("fails_above_with",), "x", "fails_above_with"),
    ("fails_above_with a bad row", ("fails_above_with",), [{"a": 1}], "fails_above_with[0]"),
    ("bounds.torque a number", ("bounds", "torque"), 5, "bounds.torque"),
    ("bounds.torque.mass a word", ("bounds", "torque", "mass"), "x", "bounds.torque.mass"),
    ("simulations a word", ("simulations",), "3", "simulations"),
    ("simulations negative", ("simulations",), -1, "simulations"),
    ("history a word", ("history",), "x", "history"),
    ("history of strings", ("history",), ["abc"], "history[0]"),
    ("history mass a word", ("history", 0, "mass"), "x", "history[0].mass"),
    ("history mass negative", ("history", 0, "mass"), -1.0, "history[0]"),
    ("case a number", ("case",), 5, "case"),
    ("delta_m zero", ("delta_m",), 0, "delta_m"),
    ("delta_m a word", ("delta_m",), "x", "delta_m"),
    ("controller a word", ("controller",), "x", "controller"),
    ("controller.kind unknown", ("controller", "kind"), "pid", "controller.kind"),
    ("controller.r_scale a word", ("controller", "r_scale"), "x", "controller.r_scale"),
    ("sim a word", ("sim",), "x", "sim"),
    ("sim.dt a word", ("sim", "dt"), "x", "sim.dt"),
    ("payload_com short", ("payload_com",), [0], "payload_com"),
    ("dwell_s negative", ("dwell_s",), -1, "dwell_s"),
    ("motors a word", ("motors",), "x", "motors"),
    ("motor effort a word", ("motors", "shoulder", "effort"), "x", "motors.shoulder.effort"),
    ("provenance a word", ("provenance",), "abc", "provenance"),
    ("provenance.versions a word", ("provenance", "versions"), "x", "provenance.versions"),
    ("provenance.robot a number", ("provenance", "robot"), 5, "provenance.robot"),
    ("provenance.payload a word", ("provenance", "payload"), "x", "provenance.payload"),
    ("sensitivities a word", ("sensitivities",), "x", "sensitivities"),
    ("delta_angle_rad a word", ("delta_angle_rad",), "x", "delta_angle_rad"),
    ("orientation_tolerance_rad a word", ("orientation_tolerance_rad",), "x",
     "orientation_tolerance_rad"),
]
MARKER_CASES = [
    ("complete a word", ("complete",), "yes", "complete"),
    ("version a word", ("version",), "1", "version"),
    ("version 2", ("version",), 2, "format 2"),
    ("kind a number", ("kind",), 5, "kind"),
    ("pid a word", ("pid",), "x", "pid"),
    ("a collection without primary", ("kind",), "collection", "primary"),
]
ROBOT_CASES = [
    ("motor effort nan", ("motors", "shoulder", "effort"), "nan", "motors.shoulder.effort"),
    ("motor effort negative", ("motors", "shoulder", "effort"), -1.0, "effort"),
    ("motor envelope unknown", ("motors", "shoulder", "envelope"), "ac", "envelope"),
    ("urdf outside", ("urdf",), "../case.toml", "urdf"),
    ("urdf a number", ("urdf",), 5, "urdf"),
    ("sha256 wrong", ("urdf_sha256",), "0" * 64, "sha256"),
    ("payload frame unknown", ("payload_frame",), "nope", "nope"),
    ("package_dirs a word", ("package_dirs",), "x", "package_dirs"),
    ("joint_limits of one", ("joint_limits",), {"shoulder": [1.0]}, "joint_limits.shoulder"),
    ("prescribed a word", ("prescribed",), "x", "prescribed"),
]
RUN_CASES = [
    ("status a number", ("status",), 5, "status"),
    ("info a word", ("info",), "x", "info"),
    ("provenance a word", ("info", "provenance"), "x", "provenance"),
    ("payload a word", ("info", "provenance", "payload"), "x", "payload"),
    ("payload mass nan", ("info", "provenance", "payload", "mass"), "nan", "payload"),
    ("payload far away", ("info", "provenance", "payload", "com"), [1e9, 0, 0], "payload"),
]
DEEP_JSON = "[" * 200000 + "]" * 200000


def _whole_file_rows(file: str, argv=REPORT) -> list[Row]:
    return [_tampered(f"{file} {label}", _replace(file, data), file, argv=argv)
            for label, data in (("200000 deep", DEEP_JSON), ("100 deep", "[" * 100 + "]" * 100),
                                ("not JSON", "{oops"), ("empty", ""), ("a list", "[1, 2]"),
                                ("binary", b"\xff\xfe\x00\x01" * 64),
                                ("20 MB", "{" + " " * (20 * 2**20) + "}"))]


def _missing(name: str):
    return lambda ctx: (ctx.res / name).unlink()


TAMPER_ROWS = [
    *_whole_file_rows("dlcc.json"), *_record_rows("dlcc.json", DLCC_CASES),
    _tampered("dlcc.json without dlcc_kg", _tamper("dlcc.json", ("dlcc_kg",), delete=True),
              "dlcc_kg"),
    _tampered("dlcc.json without binding.constraint", _tamper(
        "dlcc.json", ("binding", "constraint"), delete=True), "constraint"),
    _tampered("dlcc.json with a key of a newer writer", _tamper("dlcc.json", ("hold_s",), 0.2),
              expect=OK),
    _tampered("dlcc.json without a static bound", _tamper("dlcc.json", ("bounds", "static"),
                                                          delete=True), expect=CLEAN),
    *_whole_file_rows("dlcc-result.json", PLOT), *_record_rows("dlcc-result.json", MARKER_CASES),
    _tampered("marker of another format", _tamper("dlcc-result.json", ("format",), "other"),
              "not a result folder", argv=PLOT),
    _tampered("marker primary outside", lambda ctx: (
        _json_at(ctx, "dlcc-result.json", ("kind",), "collection"),
        _json_at(ctx, "dlcc-result.json", ("primary",), "../x")), "primary", argv=PLOT),
    _tampered("marker a folder", lambda ctx: ((ctx.res / "dlcc-result.json").unlink(),
                                              (ctx.res / "dlcc-result.json").mkdir()),
              "not a result folder", argv=PLOT),
    _tampered("marker missing", _missing("dlcc-result.json"), "not a result folder", argv=PLOT),
    *_whole_file_rows("robot.json", PLOT), *_record_rows("robot.json", ROBOT_CASES),
    _tampered("robot.json without motors", _tamper("robot.json", ("motors",), delete=True),
              "motors"),
    _tampered("robot.urdf 200000 deep", _with_sha(lambda t: t.replace(
        "</robot>", "<a>" * 200000 + "</a>" * 200000 + "</robot>")), "nest"),
    _tampered("robot.urdf mass 1e300", _with_sha(lambda t: t.replace('value="2.0"',
                                                                     'value="1e300"')), "mass"),
    _tampered("robot.urdf missing", _missing("robot.urdf"), "robot.urdf"),
    *_whole_file_rows("run.json", PLOT), *_record_rows("run.json", RUN_CASES),
    _tampered("run.npz random bytes", _replace("run.npz", os.urandom(4096)), "run.npz"),
    _tampered("run.npz q of two columns", _npz_edit("run.npz", lambda a: a.update(
        q=np.hstack([a["q"], a["q"]]))), "'q'"),
    _tampered("run.npz tau nan", _npz_edit("run.npz", lambda a: a["tau"].fill(np.nan)), "'tau'"),
    _tampered("run.npz t backwards", _npz_edit("run.npz", lambda a: a.update(t=a["t"][::-1])),
              "'t'"),
    _tampered("run.npz t of two columns", _npz_edit("run.npz", lambda a: a.update(
        t=np.c_[a["t"], a["t"]])), "'t'"),
    _tampered("run.npz an extra array", _npz_edit("run.npz", lambda a: a.update(
        evil=np.zeros(3))), "evil"),
    _tampered("run.npz without tau", _npz_edit("run.npz", lambda a: a.pop("tau")), "tau"),
    _tampered("run.npz error too short", _npz_edit("run.npz", lambda a: a.update(
        error=a["error"][:-1])), "error"),
    _tampered("run.npz of objects", _npz_edit("run.npz", lambda a: a.update(
        error=np.array([{"x": 1}] * len(a["error"]), dtype=object))), "error"),
    _tampered("run.npz header claims 10^12 rows", _lying_header, "error"),
    _tampered("run.npz a folder", lambda ctx: ((ctx.res / "run.npz").unlink(),
                                               (ctx.res / "run.npz").mkdir()), "run.npz"),
    _tampered("run.npz missing", _missing("run.npz"), "run.npz"),
    _tampered("desired.npz q of two columns", _npz_edit("desired.npz", lambda a: a.update(
        q=np.hstack([a["q"], a["q"]]))), "desired.npz", argv=PLOT),
    _tampered("desired.npz random bytes", _replace("desired.npz", os.urandom(512)),
              "desired.npz", argv=PLOT),
    _tampered("desired.npz missing", _missing("desired.npz"), expect=OK, argv=PLOT),
    _tampered("case.toml of the result 40 MB", _replace("case.toml", "#" * (40 * 2**20)),
              expect=OK, check=lambda ctx: None if (ctx.res / "report.html").stat().st_size
              < 5 * 2**20 else "the page holds the whole file"),
    _tampered("case.toml of the result not UTF-8", _replace("case.toml", b"\xff\xfe" * 50),
              expect=OK),
    _tampered("run --force over a 200000-deep marker", _replace("dlcc-result.json", DEEP_JSON),
              "marker", argv=FORCE, expect=refuse(3, "dlcc-result.json")),
    _tampered("run --force over a deep dlcc.json", _replace("dlcc.json", DEEP_JSON),
              argv=FORCE, expect=OK),
    _tampered("run --force over a broken robot.json", _replace("robot.json", "{"), argv=FORCE,
              expect=OK),
    _tampered("run --force over a broken run.npz", _replace("run.npz", b"PK\x03\x04"),
              argv=FORCE, expect=OK),
]


SUMMARY = {"case": "one_link", "paper": {"dlcc_kg": 1.0},
           "paper_faithful": {"dlcc_kg": 1.0, "binding": {"constraint": "torque", "joint": "",
                                                           "time": 0.1, "reason": ""},
                              "weight_scale": 1.0, "status": "converged"}, "predictions": []}


def _collection(ctx) -> Path:
    """``{folder}/coll``: a collection of the result (member ``a``), as `dlcc paper` writes."""
    coll = ctx.folder / "coll"
    coll.mkdir()
    shutil.copytree(ctx.res, coll / "a")
    (coll / "dlcc-result.json").write_text(json.dumps({
        "format": "dlcc_pin result", "version": 1, "kind": "collection", "name": "coll",
        "complete": True, "primary": "a"}))
    (coll / "summary.json").write_text(json.dumps(SUMMARY))
    return coll


def _summary(change):
    def prepare(ctx):
        summary = json.loads(json.dumps(SUMMARY))
        change(summary)
        (_collection(ctx) / "summary.json").write_text(json.dumps(summary))
    return prepare


def _user_file(ctx) -> Path:
    ctx.user.mkdir(exist_ok=True)
    keep = ctx.user / "keep.txt"
    keep.write_text("the user's")
    return keep


def _user_untouched(ctx):
    """None when the user's folder holds only its file, unchanged."""
    files = sorted(p.name for p in ctx.user.iterdir())
    if files != ["keep.txt"] or (ctx.user / "keep.txt").read_bytes() != b"the user's":
        return f"the user's folder now holds {files}, its file {(ctx.user / 'keep.txt').stat()}"
    return None


def _link(at: str, to_user_file: bool = False):
    """A link at ``res/at`` to the user's folder (or its file)."""
    def prepare(ctx):
        keep = _user_file(ctx)
        target = ctx.res / at
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target)
        elif target.exists():
            target.unlink()
        target.symlink_to(keep if to_user_file else ctx.user)
    return prepare


def _member_link(ctx):
    coll = _collection(ctx)
    _user_file(ctx)
    shutil.copy(ctx.res / "dlcc-result.json", ctx.user / "dlcc-result.json")
    (coll / "b").symlink_to(ctx.user)


def _user_untouched_but_marker(ctx):
    files = sorted(p.name for p in ctx.user.iterdir())
    return None if files == ["dlcc-result.json", "keep.txt"] else f"the user's folder holds {files}"


def _inside_target(urdf_line: str = "", urdf_from=None, mesh: bool = False):
    """A case reading a file inside the finished result it would replace with --force."""
    def prepare(ctx):
        text = CASE
        if urdf_from:
            text = edit(text, '"one_link.urdf"', urdf_from)
        if urdf_line:
            text = edit(text, 'payload_frame = "tip"', 'payload_frame = "tip"\n' + urdf_line)
        if mesh:
            (ctx.res / "m.stl").write_text("solid x\nendsolid x\n")
            (ctx.folder / "one_link.urdf").write_text(edit(
                one_link_urdf(), '<link name="tip"/>', '<link name="tip"><visual><geometry><mesh '
                'filename="one_link/m.stl"/></geometry></visual></link>'))
        ctx.case.write_text(text)
    return prepare


def _chart_link(at: str, file: bool = False):
    def prepare(ctx):
        keep = _user_file(ctx)
        table = ctx.out / "one_link_chart"
        (table / "figures").mkdir(parents=True)
        (table / "rows.jsonl").write_text("")
        target = table / at
        if target.is_dir():
            target.rmdir()
        target.symlink_to(keep if file else ctx.user)
    return prepare


def _study_figures_link(ctx):
    """A study written once, its figures then a link to the user's folder."""
    (ctx.folder / "study.toml").write_text(STUDY)
    _user_file(ctx)
    main(["study", str(ctx.folder / "study.toml"), "--out", str(ctx.out), "--workers", "1"])
    shutil.rmtree(ctx.out / "grid" / "figures")
    (ctx.out / "grid" / "figures").symlink_to(ctx.user)


CHART = ("chart", "{case}", "--out", "{out}", "--grid", "2", "--workers", "1", "--range",
         "0:0.05")
LINK_ROWS = [
    Row("links and --force", "figures a link to the user's folder", PLOT, OK, _link("figures"),
        _user_untouched),
    Row("links and --force", "figures a dangling link", PLOT, OK,
        lambda ctx: (ctx.res / "figures").symlink_to(ctx.folder / "nowhere")),
    Row("links and --force", "figures a file", PLOT, OK,
        lambda ctx: (ctx.res / "figures").write_text("x")),
    Row("links and --force", "report.html a link to the user's file", REPORT, OK,
        _link("report.html", True), _user_untouched),
    Row("links and --force", "playback.html a link to the user's file", PLAY, OK,
        _link("playback.html", True), _user_untouched),
    Row("links and --force", "a collection member that is a link", ("report", "{folder}/coll",
                                                                     "--no-playback"),
        OK, _member_link, _user_untouched_but_marker),
    Row("links and --force", "a collection primary that is a link", ("plot", "{folder}/coll"),
        refuse(2, "primary"), lambda ctx: (_collection(ctx), shutil.rmtree(
            ctx.folder / "coll" / "a"), (ctx.folder / "coll" / "a").symlink_to(ctx.res))),
    Row("links and --force", "summary.json 200000 deep", ("report", "{folder}/coll",
                                                          "--no-playback"),
        refuse(2, "summary.json"), lambda ctx: (_collection(ctx), (
            ctx.folder / "coll" / "summary.json").write_text(DEEP_JSON))),
    Row("links and --force", "summary.json paper_faithful a word",
        ("report", "{folder}/coll", "--no-playback"), refuse(2, "paper_faithful"),
        _summary(lambda s: s.update(paper_faithful="x"))),
    Row("links and --force", "summary.json prediction of a number",
        ("report", "{folder}/coll", "--no-playback"), refuse(2, "predictions[0]"),
        _summary(lambda s: s.update(predictions=[{"statement": 5}]))),
    Row("links and --force", "the result a link, --force", FORCE, refuse(3, "not a folder"),
        lambda ctx: (_user_file(ctx), shutil.rmtree(ctx.res), ctx.res.symlink_to(ctx.user)),
        _user_untouched),
    Row("links and --force", "the URDF inside the result, --force", FORCE,
        refuse(3, "robot.urdf"), _inside_target(urdf_from='"one_link/robot.urdf"')),
    Row("links and --force", "the mesh folder inside the result, --force", FORCE,
        refuse(3, "meshes"), lambda ctx: ((ctx.res / "meshes").mkdir(), _inside_target(
            'package_dirs = ["one_link/meshes"]')(ctx))),
    Row("links and --force", "a mesh inside the result, --force", FORCE, refuse(3, "m.stl"),
        _inside_target(mesh=True)),
    Row("links and --force", "the case file a link into the result, --force",
        ("run", "{folder}/link.toml", "--out", "{folder}", "--force", "--figures", "none"),
        refuse(3, "link.toml"), lambda ctx: (
            (ctx.res / "again.toml").write_text(edit(CASE, '"one_link.urdf"',
                                                     f'"{ctx.folder / "one_link.urdf"}"')),
            (ctx.folder / "link.toml").symlink_to(ctx.res / "again.toml"))),
    Row("links and --force", "--out a link to a folder", ("run", "{case}", "--out",
                                                          "{folder}/outlink", "--figures",
                                                          "none"), OK,
        lambda ctx: (ctx.out.mkdir(), (ctx.folder / "outlink").symlink_to(ctx.out))),
    Row("links and --force", "a chart's figures a link", CHART, OK, _chart_link("figures"),
        _user_untouched),
    Row("links and --force", "a chart's chart.png a link", CHART, OK,
        _chart_link("figures/chart.png", True), _user_untouched),
    Row("links and --force", "a study's figures a link", ("study", "{folder}/study.toml",
                                                          "--out", "{out}", "--workers", "1"),
        OK, _study_figures_link, _user_untouched),
]


def _flag_row(name: str, argv: tuple, *fragments: str, code: int = 2) -> Row:
    return Row("command-line flags", name, argv, refuse(code, *fragments))


def _run(*flags: str) -> tuple:
    return (*RUN, *flags)


def _on_case(command: str, *flags: str) -> tuple:
    return (command, "{case}", "--out", "{out}", *flags)


FLAG_ROWS = [
    *[_flag_row(f"run --tol {v}", _run("--tol", v), "--tol") for v in ("-1", "nan", "0", "x")],
    _flag_row("run --tol 1e9", _run("--tol", "1e9"), "--tol"),
    *[_flag_row(f"run --payload-max {v}", _run("--payload-max", v), "--payload-max")
      for v in ("-3", "0.01", "1e7", "inf")],
    *[_flag_row(f"run --order {v}", _run("--order", v), "--order") for v in ("-1", "99", "x")],
    _flag_row("run --order with lqr", _run("--controller", "lqr", "--order", "2"), "--order"),
    _flag_row("run --expansion with exact", _run("--expansion", "split"), "--expansion"),
    _flag_row("run --controller unknown", _run("--controller", "pid"), "pid"),
    _flag_row("run --figures unknown", _run("--figures", "some"), "--figures"),
    _flag_row("run --out empty", ("run", "{case}", "--out", ""), "--out"),
    *[_flag_row(f"optimize --duration {v}", _on_case("optimize", "--duration", v), "--duration")
      for v in ("-1", "nan", "0")],
    _flag_row("optimize --duration 1e9", _on_case("optimize", "--duration", "1e9"), "budget"),
    *[_flag_row(f"optimize --reserve {v}", _on_case("optimize", "--reserve", v), "--reserve")
      for v in ("1", "-0.1", "nan")],
    _flag_row("optimize --intervals 0", _on_case("optimize", "--intervals", "0"), "--intervals"),
    _flag_row("optimize --max-iter 0", _on_case("optimize", "--max-iter", "0"), "--max-iter"),
    _flag_row("optimize --tol -1", _on_case("optimize", "--tol", "-1"), "--tol"),
    _flag_row("compare --controllers empty", _on_case("compare", "--controllers", ","),
              "--controllers"),
    _flag_row("compare --controllers unknown", _on_case("compare", "--controllers", "pid"),
              "pid"),
    _flag_row("compare --tol -1", _on_case("compare", "--tol", "-1"), "--tol"),
    _flag_row("compare --feedforward unknown", _on_case("compare", "--feedforward", "x"),
              "--feedforward"),
    *[_flag_row(f"robust --{k} {v}", _on_case("robust", f"--{k}", v), f"--{k}")
      for k, v in (("payload", "100"), ("payload", "-1"), ("links", "nan"), ("friction", "1e9"))],
    _flag_row("robust --samples -1", _on_case("robust", "--samples", "-1"), "--samples"),
    _flag_row("robust --workers 0", _on_case("robust", "--workers", "0"), "--workers"),
    _flag_row("robust --tol 0", _on_case("robust", "--tol", "0"), "--tol"),
    *[_flag_row(f"size --payload {v}", ("size", "{case}", "--out", "{out}", "--payload", v),
                "--payload") for v in ("0", "-1", "nan")],
    _flag_row("size --joints unknown", ("size", "{case}", "--out", "{out}", "--payload", "1",
                                        "--joints", "nope"), "nope"),
    *[_flag_row(f"pareto --scales {v}", _on_case("pareto", "--scales", v), "--scales")
      for v in ("a", "-1", "0", "nan")],
    *[_flag_row(f"pareto --range {v}", _on_case("pareto", "--range", v), "--range")
      for v in ("1:0:3", "x", "0.5:2:0")],
    _flag_row("pareto --payload -1", _on_case("pareto", "--payload", "-1"), "--payload"),
    _flag_row("pareto --tol-time 0", _on_case("pareto", "--tol-time", "0"), "--tol-time"),
    *[_flag_row(f"chart --grid {v}", _on_case("chart", "--grid", v), "--grid")
      for v in ("1", "1000", "0")],
    *[_flag_row(f"chart --range {v}", _on_case("chart", "--range", v), "--range")
      for v in ("1:0", "nan:1", "0:1,0:1,0:1", "a")],
    *[_flag_row(f"chart --axes {v}", _on_case("chart", "--axes", v), "--axes")
      for v in ("w,z", "z,z", "z")],
    _flag_row("chart --workers 0", _on_case("chart", "--workers", "0"), "--workers"),
    _flag_row("study --workers 0", ("study", "{case}", "--workers", "0"), "--workers"),
    _flag_row("study --scheduler empty", ("study", "{case}", "--scheduler", " "), "--scheduler"),
    _flag_row("paper --controller unknown", ("paper", "sixr", "--out", "{out}", "--controller",
                                             "x"), "--controller"),
    *[_flag_row(f"paper --dt {v}", ("paper", "sixr", "--out", "{out}", "--dt", v), "--dt")
      for v in ("0", "nan", "-1")],
    _flag_row("paper --tol -1", ("paper", "sixr", "--out", "{out}", "--tol", "-1"), "--tol"),
    _flag_row("play --fps -1", ("play", "{res}", "--fps", "-1"), "--fps"),
    _flag_row("report --fps 0", ("report", "{res}", "--fps", "0"), "--fps"),
    _flag_row("plot --figures unknown", ("plot", "{res}", "--figures", "x"), "--figures"),
    _flag_row("info --q words", ("info", "{case}", "--q", "a,b"), "--q"),
    _flag_row("info --q 1e999", ("info", "{case}", "--q", "1e999"), "--q"),
    _flag_row("info --q too many", ("info", "{case}", "--q", "0,0,0"), "--q"),
    _flag_row("info --frame unknown", ("info", "{case}", "--frame", "nope"), "nope"),
]


def _nothing_row(name: str, text: str, *fragments: str, argv=RUN) -> Row:
    return Row("settings that do nothing", name, argv, warn(*fragments), case=text)


NOTHING_ROWS = [
    _nothing_row("a size on a cylinder", CASE + "[payload]\nshape = \"cylinder\"\nradius = 0.1\n"
                 "length = 0.2\nsize = [0.1, 0.1, 0.1]\n", "size"),
    _nothing_row("a length on a sphere", CASE + "[payload]\nshape = \"sphere\"\nradius = 0.1\n"
                 "length = 0.2\n", "length"),
    _nothing_row("a radius on a box", CASE + "[payload]\nshape = \"box\"\nsize = [0.1, 0.1, 0.1]"
                 "\nradius = 0.1\n", "radius"),
    _nothing_row("a size on a point", CASE + "[payload]\nsize = [0.1, 0.1, 0.1]\n", "size"),
    _nothing_row("[payload] mass without an inertia", CASE + "[payload]\nmass = 2.0\n", "mass"),
    _nothing_row("payload_error with knows_payload = false", CASE + "[controller]\n"
                 "knows_payload = false\npayload_error = 0.2\n", "payload_error"),
    _nothing_row("dwell with no rated_torque", CASE + "[duty]\ndwell = 2.0\n", "dwell"),
    _nothing_row("order with lqr", CASE + "[controller]\nkind = \"lqr\"\norder = 2\n", "order"),
    _nothing_row("expansion with exact", CASE + "[controller]\nexpansion = \"split\"\n",
                 "expansion"),
    _nothing_row("spacing on the split series", CASE + "[controller]\nkind = \"series\"\n"
                 "expansion = \"split\"\nspacing = 0.05\n", "spacing"),
    _nothing_row("split_tol on the exact split", CASE + "[controller]\nkind = \"series\"\n"
                 "expansion = \"split\"\nsplit_tol = 0.01\n", "split_tol"),
    _nothing_row("anchors with exact", CASE + "[controller]\nanchors = 4\n", "anchors"),
    _nothing_row("max_residual on the trajectory series", CASE + "[controller]\nkind = "
                 "\"series\"\nmax_residual = 0.5\n", "max_residual"),
    Row("settings that do nothing", "every series key at its default on exact", RUN, OK,
        case=CASE + "[controller]\nkind = \"exact\"\norder = 1\nexpansion = \"trajectory\"\n"
        "spacing = 0.02\nsplit = \"exact\"\nanchors = 16\npayload_error = 0.0\n[duty]\n"
        "dwell = 0.0\n"),
]


def _record_of(ctx) -> dict:
    return json.loads((ctx.out / "one_link" / "dlcc.json").read_text())


def _bound_by(constraint: str):
    def check(ctx):
        found = _record_of(ctx)["binding"]["constraint"]
        return None if found == constraint else f"bound by {found}, not {constraint}"
    return check


def _hud_whole(ctx):
    """The playback's heads-up script is whole: no '<!--' or '</script' inside its data."""
    page = (ctx.out / "one_link" / "playback.html").read_text()
    hud = page[page.index('<div id="hud">'):]
    script = hud[hud.index("<script>") + 8:hud.index("</script>")]
    return None if "<!--" not in script and "info.text" in script else "the HUD script is cut"


def _charts_whole(ctx):
    """The report's chart data is one JSON block that holds the joint's name."""
    page = (ctx.out / "one_link" / "report.html").read_text()
    block = re.search(r'id="dlcc-charts">(.*?)</script>', page, re.S)
    if block is None:
        return "no chart data in the page"
    try:
        data = json.loads(block.group(1))
    except ValueError as exc:
        return f"the chart data is cut: {exc}"
    return None if "a<!--<script>b" in json.dumps(data, ensure_ascii=False) else "no joint name"


def _then_play(ctx):
    assert main(["run", str(ctx.case), "--out", str(ctx.out), "--figures", "none"]) == 0


NEAR_LIMIT = one_link_urdf(stall=6.0).replace('lower="-3"', 'lower="-0.505"')
FAST = edit(CASE, "points = [[0.0], [-0.01]]", "points = [[0.0], [-0.5]]")
BEHAVIOUR_ROWS = [
    Row("answers", "Coulomb friction just under the torque on a slow lift", RUN,
        warn("smoothing"), case=CASE + "[robot.motors.shoulder]\ncoulomb_friction = 19.0\n"),
    Row("answers", "a DLCC of 0 names what fails above it", RUN, OK,
        lambda ctx: (ctx.folder / "one_link.urdf").write_text(NEAR_LIMIT), _bound_by("torque"),
        FAST),
    Row("answers", "a speed limit below the task's speed", RUN, OK, None, _bound_by("speed"),
        FAST + "[robot.motors.shoulder]\nspeed_limit = 0.05\n"),
    Row("answers", "a speed limit below the task's speed, saturated", RUN, OK, None,
        _bound_by("speed"), _set_case("simulation.saturate", "true", FAST)
        + "[robot.motors.shoulder]\nspeed_limit = 0.05\n"),
    Row("answers", "'<!--' in a joint name", ("play", "{out}/one_link"), OK,
        lambda ctx: ((ctx.folder / "one_link.urdf").write_text(
            one_link_urdf().replace('name="shoulder"', 'name="a&lt;!--b"')), _then_play(ctx)),
        _hud_whole),
    Row("answers", "'<!--<script>' in a joint name, the report's charts", (
        "run", "{case}", "--out", "{out}"), OK, lambda ctx: (ctx.folder / "one_link.urdf").write_text(
            one_link_urdf().replace('name="shoulder"', 'name="a&lt;!--&lt;script&gt;b"')),
        _charts_whole),
    Row("answers", "'</script>' in a joint name", ("play", "{out}/one_link"), OK,
        lambda ctx: ((ctx.folder / "one_link.urdf").write_text(
            one_link_urdf().replace('name="shoulder"', 'name="a&lt;/script&gt;b"')),
            _then_play(ctx)), _hud_whole),
]


def _signal_row(name: str, argv_of, sig, when, check, prepare=None) -> Row:
    """``argv_of(ctx)`` run as a process, ``sig`` sent once ``when(ctx)``; ``check(ctx, code)``."""
    def run(ctx):
        proc = _dlcc(*argv_of(ctx))
        if not _wait_for(lambda: when(ctx)):
            proc.kill()
            return "the work never started"
        proc.send_signal(sig)
        return check(ctx, proc.wait(timeout=60))
    return Row("signals", name, None, OK, prepare, run)


def _old_result_whole(ctx, code):
    if code not in (128 + signal.SIGTERM, 130, 2):
        return f"exit {code}"
    if list(ctx.folder.glob(".one_link.*")) or not (ctx.res / "dlcc.json").is_file():
        return "a half folder, or the old result lost"
    return None


def _figures_whole(ctx, code):
    """The old figures whole; a hidden half-drawn folder (when the signal lands as the new one
    is removed, as a kill -9 would leave it) goes at the next redraw."""
    figures = sorted(p.name for p in (ctx.res / "figures").glob("*.png"))
    if len(figures) < 5:
        return f"figures now {figures}"
    if list(ctx.res.glob(".figures.tmp-*")) and (main(["plot", str(ctx.res)]) != 0 or list(
            ctx.res.glob(".figures.*"))):
        return "a half-drawn folder the next redraw did not remove"
    return None


SIGNAL_ROWS = [
    _signal_row("SIGINT while a run writes", lambda ctx: (
        "run", ctx.case, "--out", ctx.folder, "--force", "--tol", "0.3"), signal.SIGINT,
        lambda ctx: any((w / "robot.urdf").exists() for w in ctx.folder.glob(".one_link.tmp-*")),
        _old_result_whole),
    _signal_row("SIGTERM while plot draws", lambda ctx: ("plot", ctx.res), signal.SIGTERM,
                lambda ctx: any(w.is_dir() for w in ctx.res.glob(".figures.tmp-*")),
                _figures_whole, lambda ctx: main(["plot", str(ctx.res)])),
]



# ------------------------------------------------------------ init's case file and --force
def _init(*flags: str, urdf: str = "{folder}/one_link.urdf") -> tuple:
    return ("init", urdf, *flags)


def _named_urdf(ctx, joint: str = "", robot: str = "one_link", at: str = "one_link.urdf") -> Path:
    """:func:`conftest.named_arm` in the row's folder."""
    return named_arm(ctx.folder, joint, robot, at)


def _reads_back(file: str, name: str | None = None, joint: str | None = None, planted=()):
    """A check: ``folder/file`` is a regular file `dlcc run` reads (named ``name``, ``joint``
    locked), with no key but init's and no work file beside it (but those ``planted``)."""
    def check(ctx):
        path = ctx.folder / file
        if path.is_symlink() or not path.is_file():
            return f"{file} is not a regular file"
        data = case_read.read_toml(path, "case file")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            case = case_read.read(path)
        check_name(data["name"])  # as `dlcc run` takes it for its result folder
        if set(data) - {"name", "robot", "task", "constraints", "simulation"}:
            return f"{file} has the keys {sorted(data)}"
        if name is not None and data["name"] != name:
            return f"named {data['name']!r}, not {name!r}"
        if joint is not None and joint not in case.case.robot.source["locked_joints"]:
            return f"{joint!r} is not locked: {case.case.robot.source['locked_joints']}"
        hidden = [p.name for p in path.parent.iterdir() if p.name.startswith(f".{path.name}")
                  and p.name not in planted]
        return f"work files left: {hidden}" if hidden else None
    return check


def _device(ctx):
    """A character device (/dev/null's numbers) in the row's folder; a FIFO where this user may
    not make a device."""
    try:
        os.mknod(ctx.folder / "null", 0o666 | S_IFCHR, os.makedev(1, 3))
    except PermissionError:
        os.mkfifo(ctx.folder / "null")


def _still(name: str, test):
    def check(ctx):
        return None if test(os.lstat(ctx.folder / name).st_mode) else f"{name} was replaced"
    return check


def _urdf_whole(ctx):
    return None if (ctx.folder / "one_link.urdf").read_text() == one_link_urdf() else \
        "the URDF was overwritten"


def _work_link(ctx):
    (ctx.folder / "victim.txt").write_text("the user's")
    (ctx.folder / ".init.toml.init").symlink_to(ctx.folder / "victim.txt")


def _victim_whole(ctx):
    if (ctx.folder / "victim.txt").read_text() != "the user's":
        return "init wrote through the planted link"
    if os.readlink(ctx.folder / ".init.toml.init") != str(ctx.folder / "victim.txt"):
        return "the planted link was changed"
    return _reads_back("init.toml", planted=(".init.toml.init",))(ctx)


INJECTED = "flap\n[controller]\nr_scale = 1e4\n#"
LONG_NAME = "a" * 150
INIT = "init and --force"
INIT_ROWS = [
    Row(INIT, "--out a device node, --force", _init("--out", "{folder}/null", "--force"),
        refuse(3, "null", "--force"), _device, _still("null", lambda m: not S_ISREG(m))),
    Row(INIT, "--out a FIFO, --force", _init("--out", "{folder}/fifo", "--force"),
        refuse(3, "fifo", "FIFO"), lambda ctx: os.mkfifo(ctx.folder / "fifo"),
        _still("fifo", S_ISFIFO)),
    Row(INIT, "--out its own URDF, --force", _init("--out", "{folder}/one_link.urdf", "--force"),
        refuse(3, "one_link.urdf", "reads"), None, _urdf_whole),
    Row(INIT, "a link planted at the old work-file name", _init("--out", "{folder}/init.toml"),
        OK, _work_link, _victim_whole),
    Row(INIT, "--out newdir/ (a folder not there yet)", _init("--out", "{folder}/newdir/"), OK,
        None, _reads_back("newdir/one_link.toml", "one_link")),
    Row(INIT, "--out in a folder nobody can write", _init("--out", "/proc/self/x.toml"),
        refuse(2, "/proc/self/x.toml")),
    Row(INIT, "a joint name that breaks out of its comment", _init("--out", "{folder}/init.toml"),
        OK, lambda ctx: _named_urdf(ctx, INJECTED), _reads_back("init.toml", joint=INJECTED)),
    Row(INIT, "a non-ASCII locked joint", _init("--out", "{folder}/init.toml"), OK,
        lambda ctx: _named_urdf(ctx, "handgelenk_ä"), _reads_back("init.toml",
                                                                  joint="handgelenk_ä")),
    Row(INIT, "a joint named with quotes and a backslash", _init("--out", "{folder}/init.toml"),
        OK, lambda ctx: _named_urdf(ctx, 'a"b\\c\'d'), _reads_back("init.toml",
                                                                    joint='a"b\\c\'d')),
    Row(INIT, "an emoji path", _init("--out", "{folder}/🤖 out/init.toml",
                                     urdf="{folder}/🦾/one_link.urdf"),
        OK, lambda ctx: _named_urdf(ctx, at="🦾/one_link.urdf"), _reads_back("🤖 out/init.toml")),
    Row(INIT, "a URDF named without a suffix", _init("--out", "{folder}/cases/init.toml",
                                                     urdf="{folder}/robots/arm3"),
        OK, lambda ctx: _named_urdf(ctx, at="robots/arm3"), _reads_back("cases/init.toml")),
    *[Row(INIT, f"robot name {shown}", _init("--out", "{folder}/init.toml"),
          warn("not a folder name", mapped), lambda ctx, n=name: _named_urdf(ctx, robot=n),
          _reads_back("init.toml", mapped))
      for shown, name, mapped in (("été", "été", "ete"), ("of 150 letters", LONG_NAME,
                                                           "a" * 100),
                                  ("-rm", "-rm", "rm"), ("...", "...", "robot"))],
]


def _stale_work(marker, when=None):
    """A work folder of the result left by a killed run, its marker holding ``marker`` (a
    dict, or text); ``when(ctx)`` fills in what depends on the row (a live pid)."""
    def prepare(ctx):
        work = ctx.out / ".one_link.tmp-abcd1234"
        work.mkdir(parents=True)
        record = when(ctx) if when else marker
        (work / "dlcc-result.json").write_text(record if isinstance(record, str) else json.dumps(
            {"format": "dlcc_pin result", "version": 1, "kind": "run", "name": "one_link",
             "complete": False, **record}))
    return prepare


def _result_written(ctx):
    return None if (ctx.out / "one_link" / "dlcc.json").is_file() else "no result written"


def _stale_gone(ctx):
    left = [p.name for p in ctx.out.glob(".one_link.*")]
    return f"the stale work folder is still there: {left}" if left else _result_written(ctx)


def _started(pid: int) -> int:
    """When ``pid`` started: /proc/<pid>/stat's 22nd field (clock ticks after boot)."""
    return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19])


def _reused_pid(ctx):
    """The marker of a writer whose pid is now another process's (this one's parent: alive,
    started at another time)."""
    return {"pid": os.getppid(), "started": _started(os.getppid()) + 1}


def _live_writer(ctx):
    """The marker of a writer that still runs (a process started for the row)."""
    ctx.writer = subprocess.Popen(["sleep", "60"])
    return {"pid": ctx.writer.pid, "started": _started(ctx.writer.pid)}


def _writer_kept(ctx):
    ctx.writer.kill()
    ctx.writer.wait()
    return None if list(ctx.out.glob(".one_link.tmp-*")) else "the live writer's folder was removed"


def _study_lock(text: str):
    def prepare(ctx):
        import socket

        (ctx.folder / "study.toml").write_text(STUDY)
        (ctx.out / "grid").mkdir(parents=True)
        (ctx.out / "grid" / "study.lock").write_text(text.replace("HOST", socket.gethostname()))
    return prepare


def _as_the_umask_makes(where: str):
    """A check: the folder ``where`` (a path from the row's folder) has the mode mkdir gives."""
    def check(ctx):
        mask = os.umask(0)
        os.umask(mask)
        mode = (ctx.folder / where).stat().st_mode & 0o777
        return None if mode == 0o777 & ~mask else f"{where} is {oct(mode)}, not {oct(0o777 & ~mask)}"
    return check


STUDY_RUN = ("study", "{folder}/study.toml", "--out", "{out}", "--workers", "1")
STALE = "markers and locks read back"
STALE_ROWS = [
    *[Row(STALE, f"a stale work folder's marker pid {shown}", RUN, OK, _stale_work({"pid": pid}),
          _result_written)
      for shown, pid in (("99999999999", 99999999999), ("1e30", 1e30), ("True", True),
                         ("None", None), ("-1", -1), ("a list", [1]))],
    Row(STALE, "a stale work folder's marker of 4000 '['", RUN, OK, _stale_work("[" * 4000),
        _result_written),
    Row(STALE, "a stale work folder's marker 10000 digits long", RUN, OK,
        _stale_work('{"format": "dlcc_pin result", "pid": ' + "9" * 10000 + "}"),
        _result_written),
    Row(STALE, "a stale work folder whose pid is now another process's", RUN, OK,
        _stale_work(None, _reused_pid), _stale_gone),
    Row(STALE, "a work folder whose writer still runs", RUN, refuse(3, "another dlcc"),
        _stale_work(None, _live_writer), _writer_kept),
    Row(STALE, "a result's marker of 4000 '['", REPORT, refuse(2, "dlcc-result.json"),
        _replace("dlcc-result.json", "[" * 4000)),
    Row(STALE, "a result's marker of 4000 '[', --force", FORCE, refuse(3, "dlcc-result.json"),
        _replace("dlcc-result.json", "[" * 4000)),
    Row(STALE, "a result's marker pid 99999999999", REPORT, OK,
        _tamper("dlcc-result.json", ("pid",), 99999999999)),
    Row(STALE, "a result folder of the mode the umask gives folders", RUN, OK, None,
        _as_the_umask_makes("out/one_link")),
    Row(STALE, "a figures folder of the mode the umask gives folders", PLOT, OK, None,
        _as_the_umask_makes("one_link/figures")),
    Row(STALE, "a study lock of pid 99999999999", STUDY_RUN, warn("taken over"),
        _study_lock('{"pid": 99999999999, "host": "HOST"}')),
    Row(STALE, "a study lock of pid True", STUDY_RUN, warn("taken over"),
        _study_lock('{"pid": true, "host": "HOST"}')),
]


def _init_killed(ctx, code):
    """No work file left, and the case whole or not there (the signal may land after main()
    returned, when SIGTERM is Python's again: exit -15)."""
    if code not in (0, 128 + signal.SIGTERM, -signal.SIGTERM):
        return f"exit {code}"
    hidden = [p.name for p in ctx.folder.iterdir() if p.name.startswith(".")]
    if hidden:
        return f"work files left: {hidden}"
    return None if not (ctx.folder / "init.toml").exists() else _reads_back("init.toml")(ctx)


SIGNAL_ROWS.append(_signal_row(
    "SIGTERM while init writes", lambda ctx: ("init", "ur5", "--out", ctx.folder / "init.toml"),
    signal.SIGTERM, lambda ctx: any(p.name.startswith((".init.toml", "init.toml"))
                                    for p in ctx.folder.iterdir()), _init_killed))



# ------------------------------------------- issue 38: read-back, numbers in range, environment
@functools.cache
def _study_table() -> Path:
    """A finished 2-point STUDY table (``grid``, of CASE), made once per process: rows tamper it."""
    folder = Path(tempfile.mkdtemp(prefix="dlcc-hostile-study-"))
    (folder / "one_link.urdf").write_text(one_link_urdf())
    (folder / "case.toml").write_text(CASE)
    (folder / "study.toml").write_text(STUDY)
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        assert main(["study", str(folder / "study.toml"), "--out", str(folder / "out"),
                     "--workers", "1"]) == 0
    return folder / "out" / "grid"


def _row_edit(change):
    """The study table copied into the row's --out, its first row's ``row`` dict changed by
    ``change(row)`` (returns the new dict, or None after changing it in place)."""
    def prepare(ctx):
        (ctx.folder / "study.toml").write_text(STUDY)
        shutil.copytree(_study_table(), ctx.out / "grid")
        path = ctx.out / "grid" / "rows.jsonl"
        lines = path.read_text().splitlines()
        record = json.loads(lines[1])
        record["row"] = change(record["row"]) or record["row"]
        lines[1] = json.dumps(record)
        path.write_text("\n".join(lines) + "\n")
    return prepare


def _without(key: str):
    return lambda row: {k: v for k, v in row.items() if k != key}


READ = "read-back of study rows and records"
STUDY_ROWS = [
    *[Row(READ, f"a study row {label}", STUDY_RUN, refuse(2, "rows.jsonl line 2", key),
          _row_edit(change))
      for label, key, change in (
          ("with simulations 'x'", "simulations", lambda r: r.update(simulations="x")),
          ("without dlcc_kg", "dlcc_kg", _without("dlcc_kg")),
          ("of only status ok", "dlcc_kg", lambda r: {"status": "ok"}),
          ("with dlcc_kg a word", "dlcc_kg", lambda r: r.update(dlcc_kg="abc")),
          ("with dlcc_kg -5", "dlcc_kg", lambda r: r.update(dlcc_kg=-5)),
          ("with dlcc_kg NaN", "dlcc_kg", lambda r: r.update(dlcc_kg=float("nan"))),
          ("with simulations true", "simulations", lambda r: r.update(simulations=True)),
          ("with status a number", "status", lambda r: r.update(status=3)),
          ("with a lone surrogate", "binding", lambda r: r.update(binding="\ud800")),
          ("with static_kg -1", "static_kg", lambda r: r.update(static_kg=-1.0)))],
    Row(READ, "a failed study row of empty columns", STUDY_RUN, OK,
        _row_edit(lambda r: {k: "" for k in r} | {"status": "error: x"})),
]


def _dlcc_text(change):
    """dlcc.json of the result, its text changed by ``change(text, record)``."""
    def prepare(ctx):
        path = ctx.res / "dlcc.json"
        text = path.read_text()
        path.write_text(change(text, json.loads(text)))
    return prepare


def _huge_integer(text, record):
    return text.replace(f'"simulations": {record["simulations"]}', '"simulations": ' + "9" * 4000)


def _surrogate_case(text, record):
    return json.dumps({**record, "case": "\ud800one_link"})


def _npy_header_torn(ctx):
    """run.npz whose 'error' header reads ``'shape': (751, }`` (a tokenize error in numpy)."""
    with np.load(ctx.res / "run.npz") as z:
        arrays = {k: z[k] for k in z.files}
    buffer = io.BytesIO()
    np.lib.format.write_array(buffer, arrays["error"])
    raw = re.sub(rb"\(\d+,\)", b"(751, }", buffer.getvalue())
    with zipfile.ZipFile(ctx.res / "run.npz", "w") as z:
        for k, v in arrays.items():
            if k != "error":
                with z.open(f"{k}.npy", "w") as f:
                    np.lib.format.write_array(f, v)
        z.writestr("error.npy", raw)


RECORD_ROWS = [
    Row(READ, "dlcc.json with a 4000-digit integer", REPORT, refuse(2, "dlcc.json",
                                                                  "simulations"),
        _dlcc_text(_huge_integer)),
    Row(READ, "dlcc.json with a lone surrogate, report", REPORT, refuse(2, "dlcc.json", "case"),
        _dlcc_text(_surrogate_case)),
    Row(READ, "dlcc.json with a lone surrogate, plot", PLOT, refuse(2, "dlcc.json", "case"),
        _dlcc_text(_surrogate_case)),
    Row(READ, "dlcc.json with a lone surrogate in a key", REPORT, refuse(2, "dlcc.json",
                                                                       "binding"),
        _dlcc_text(lambda t, r: json.dumps({**r, "binding": {**r["binding"], "\udfff": 1}}))),
    Row(READ, "run.npz with the header 'shape': (751, }", REPORT, refuse(2, "run.npz"),
        _npy_header_torn),
]

RANGE = "numbers in range"
TIMES = 'kind = "joint"\npoints = [[0.0], [-0.01]]\ndurations = [1.0]'
RANGE_ROWS = [
    _case_row("durations [5e-324]", edit(CASE, "durations = [1.0]", "durations = [5e-324]"),
              "task.durations[0]", "control period"),
    _case_row("durations [1.0, 1e-300]", edit(CASE, TIMES, 'kind = "joint"\npoints = [[0.0], '
                                              '[-0.01], [0.0]]\ndurations = [1.0, 1e-300]'),
              "task.durations[1]"),
    _case_row("hold 1e-300", _set_case("task.hold", "1e-300"), "task.hold"),
    _case_row("a line's duration 1e-12", _set_case("task.duration", "1e-12", LINE),
              "task.duration"),
    _case_row("motor effort 1e-300", _set_case("robot.motors.shoulder.effort", "1e-300"),
              "shoulder", "N m"),
    _case_row("motor pair of 5e-324", CASE + "[robot.motors]\nshoulder = [5e-324, 3.0]\n",
              "shoulder", "N m"),
    _urdf_row("URDF effort 1e-300", _urdf('effort="20.0"', 'effort="1e-300"'), "shoulder",
              "N m"),
    _case_row("delta 5e-324", _set_case("constraints.delta", "5e-324"), "constraints.delta"),
    _case_row("delta_angle 1e-12", _set_case("constraints.delta_angle", "1e-12"),
              "constraints.delta_angle"),
    Row(RANGE, "hold 0 (allowed)", RUN, OK, case=_set_case("task.hold", "0.0")),
]
for _row in RANGE_ROWS:
    _row.kind = RANGE


def _process_row(kind: str, name: str, argv: tuple, check, env=None, preexec=None,
                 stdout=None, prepare=None, case: str = CASE, timeout: float = 300) -> Row:
    """``dlcc argv`` (``{case}`` ... filled in) as a process, ``env`` added to its environment,
    ``preexec`` run in it first, its stdout the file ``stdout``; ``check(ctx, code, stderr)``;
    past ``timeout`` s it hangs (and is killed: a hang in this process would leave its state)."""
    def run(ctx):
        args = [a.format(case=ctx.case, out=ctx.out, res=ctx.res, folder=ctx.folder)
                for a in argv]
        with open(stdout or os.devnull, "w") as out:
            try:
                proc = subprocess.run([sys.executable, "-m", "dlcc_pin.cli", *args], stdout=out,
                                      stderr=subprocess.PIPE, text=True, timeout=timeout,
                                      env={**os.environ, **(env or {})}, preexec_fn=preexec)
            except subprocess.TimeoutExpired:
                return f"hangs: over {timeout:g} s"
        return check(ctx, proc.returncode, proc.stderr)
    return Row(kind, name, None, OK, prepare, run, case)


def _exit(code: int, *fragments: str, written: bool = True):
    """A check: exit ``code``, stderr naming ``fragments``, and the result whole (``written``)."""
    def check(ctx, got, err):
        if got != code or not all(f in err for f in fragments):
            return f"exit {got}: {err.strip()[-300:]}"
        if written and not (ctx.out / "one_link" / "dlcc.json").is_file():
            return "the finished result was not written"
        return None
    return check


def _address_space(gib: float):
    return lambda: resource.setrlimit(resource.RLIMIT_AS, (int(gib * 2**30), resource.RLIM_INFINITY))


ENV = "environment"
LONG_TASK = edit(CASE, "durations = [1.0]", "durations = [8000.0]")
ENV_ROWS = [
    _process_row(ENV, "MPLBACKEND=nonsense, plot", ("plot", "{res}"), _exit(
        0, written=False), env={"MPLBACKEND": "nonsense"}),
    _process_row(ENV, "MPLBACKEND=nonsense, run with figures", ("run", "{case}", "--out",
                                                                "{out}"), _exit(0),
                 env={"MPLBACKEND": "nonsense"}),
    _process_row(ENV, "stderr closed", RUN, _exit(0), preexec=lambda: os.close(2)),
    _process_row(ENV, "stdout on /dev/full", RUN, _exit(2, "stdout", "No space left"),
                 stdout="/dev/full"),
    _process_row(ENV, "stdout on /dev/full, --json", (*RUN, "--json"), _exit(2, "stdout"),
                 stdout="/dev/full"),
    _process_row(ENV, "an 8000 s task under ulimit -v 2.5 GiB", (*RUN, "--long"),
                 _exit(2, "GiB", "ulimit -v", written=False), preexec=_address_space(2.5),
                 case=LONG_TASK),
]



# ------------------------------------------------ a fifth audit: this round's new surface
# xacro files and their arguments, init on descriptions without inertials, the discrete
# design, the datasheet catalogue, parallel workers.
ARM_XACRO = one_link_urdf().replace(
    '<robot name="one_link">', '<robot name="one_link" xmlns:xacro="http://www.ros.org/wiki/xacro">'
    '<xacro:arg name="length" default="0.5"/>').replace('<origin xyz="0.5 0 0"/>',
                                                        '<origin xyz="$(arg length) 0 0"/>')
XACRO_CASE = edit(CASE, '"one_link.urdf"', '"arm.urdf.xacro"')


def _xacro(text: str | bytes | None = None, old: str = "", new: str = ""):
    """``arm.urdf.xacro`` in the row's folder: ARM_XACRO (``old`` replaced by ``new``) or
    ``text``."""
    def prepare(ctx):
        body = text if text is not None else edit(ARM_XACRO, old, new) if old else ARM_XACRO
        path = ctx.folder / "arm.urdf.xacro"
        path.write_bytes(body if isinstance(body, bytes) else body.encode())
    return prepare


def _xacro_args(value: str) -> str:
    return _set_case("robot.xacro_args", value, XACRO_CASE)


def _no_file(name: str):
    def check(ctx):
        return f"{name} was made: the xacro ran code" if (ctx.folder / name).exists() else None
    return check


def _xacro_row(name: str, expect, prepare=None, case: str = XACRO_CASE, argv=RUN,
               check=None) -> Row:
    return Row("xacro files and args", name, argv, expect, prepare or _xacro(), check, case)


def _fifo_xacro(ctx):
    os.mkfifo(ctx.folder / "arm.urdf.xacro")


ORIGIN = '<origin xyz="$(arg length) 0 0"/>'
XACRO_ROWS = [
    _xacro_row("a xacro with its default", OK),
    _xacro_row("a xacro argument given", OK, case=_xacro_args("{ length = 0.3 }")),
    _xacro_row("an argument it does not declare", refuse(2, "'size'", "declares"),
               case=_xacro_args("{ size = 0.3 }")),
    _xacro_row("an argument of a list", refuse(2, "xacro_args"),
               case=_xacro_args("{ length = [0.3] }")),
    _xacro_row("an argument of a table", refuse(2, "xacro_args"),
               case=_xacro_args("{ length = { a = 1 } }")),
    _xacro_row("xacro_args a word", refuse(2, "robot.xacro_args"), case=_xacro_args('"x"')),
    _xacro_row("an argument nan", refuse(2, "nan"), case=_xacro_args("{ length = nan }")),
    _xacro_row("an argument a word where a length goes", refuse(2, "abc"),
               case=_xacro_args('{ length = "abc" }')),
    _xacro_row("an argument 1e300", refuse(2, "xyz"), case=_xacro_args("{ length = 1e300 }")),
    _xacro_row("an argument true where a length goes", refuse(2, "xyz"),
               case=_xacro_args("{ length = true }")),
    _xacro_row("an argument of an empty string", refuse(2, "xyz"),
               case=_xacro_args('{ length = "" }')),
    _xacro_row("an argument name with a space", refuse(2, "'a b'"),
               case=_xacro_args('{ "a b" = 1 }')),
    _xacro_row("xacro_args on a plain URDF", refuse(2, "xacro_args"),
               case=_set_case("robot.xacro_args", "{ length = 0.3 }")),
    _xacro_row("Python's __import__ in an expression", refuse(2, "arm.urdf.xacro"),
               _xacro(old=ORIGIN, new='<origin xyz="${__import__(\'os\').system(\'touch '
                      'PWNED\')} 0 0"/>'), check=_no_file("PWNED")),
    _xacro_row("open() in an expression", refuse(2, "arm.urdf.xacro"),
               _xacro(old=ORIGIN, new='<origin xyz="${open(\'/etc/hostname\').read()} 0 0"/>')),
    _xacro_row("a class walk to the subclasses", refuse(2, "arm.urdf.xacro"),
               _xacro(old=ORIGIN, new='<origin xyz="${().__class__.__base__.__subclasses__()}'
                      ' 0 0"/>')),
    _xacro_row("$(env HOME) for a length", refuse(2, "xyz"),
               _xacro(old=ORIGIN, new='<origin xyz="$(env HOME) 0 0"/>')),
    _xacro_row("an include of /etc/passwd", refuse(2, "passwd"),
               _xacro(old="<link name=\"base\"/>", new='<xacro:include filename="/etc/passwd"/>'
                      '<link name="base"/>')),
    _xacro_row("an include of itself", refuse(2, "arm.urdf.xacro"),
               _xacro(old="<link name=\"base\"/>", new='<xacro:include filename="arm.urdf.xacro"'
                      '/><link name="base"/>')),
    _xacro_row("an include of a file not there", refuse(2, "missing.xacro"),
               _xacro(old="<link name=\"base\"/>", new='<xacro:include filename="missing.xacro"'
                      '/><link name="base"/>')),
    _xacro_row("$(find) of a package not there", refuse(2, "no_such_pkg"),
               _xacro(old="<link name=\"base\"/>", new='<xacro:include filename="$(find '
                      'no_such_pkg)/x.xacro"/><link name="base"/>')),
    _xacro_row("a macro that calls itself", refuse(2, "arm.urdf.xacro"),
               _xacro(old="<link name=\"base\"/>", new='<xacro:macro name="m"><xacro:m/>'
                      '</xacro:macro><xacro:m/><link name="base"/>')),
    _xacro_row("properties that double 26 times", refuse(2, "arm.urdf.xacro"),
               _xacro(old="<link name=\"base\"/>", new="".join(
                   f'<xacro:property name="p{i + 1}" value="${{p{i}}}${{p{i}}}"/>'
                   for i in range(26)).replace("${p0}${p0}", "xx") + '<link name="base" '
                   'type="${p26}"/>')),
    _process_row("xacro files and args", "10**10**10 in an expression", RUN, _exit(
        2, "arm.urdf.xacro", "10 s of CPU time", written=False), prepare=_xacro(
            old=ORIGIN, new='<origin xyz="${10**10**10} 0 0"/>'), case=XACRO_CASE, timeout=60),
    _xacro_row("a division by zero", refuse(2, "arm.urdf.xacro"),
               _xacro(old=ORIGIN, new='<origin xyz="${1/0} 0 0"/>')),
    _xacro_row("$(arg) of an argument it does not declare", refuse(2, "nope"),
               _xacro(old=ORIGIN, new='<origin xyz="$(arg nope) 0 0"/>')),
    _xacro_row("the old <property> tag", refuse(2, "property"),
               _xacro(old="<link name=\"base\"/>", new='<property name="x" value="1"/>'
                      '<link name="base"/>')),
    _xacro_row("an empty xacro", refuse(2, "arm.urdf.xacro"), _xacro("")),
    _xacro_row("a binary xacro", refuse(2, "arm.urdf.xacro"), _xacro(b"\xff\xfe\x00" * 50)),
    _xacro_row("a xacro declaring entities", refuse(2, "entit"), _xacro(
        '<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY m "2.0">]>' + ARM_XACRO.split("?>", 1)[1]
        .replace('"2.0"', '"&m;"'))),
    _xacro_row("a xacro that is a FIFO", refuse(2, "arm.urdf.xacro"), _fifo_xacro),
    _process_row("xacro files and args", "a xacro of 70 MB", RUN, _exit(2, "MiB", written=False),
                 prepare=_xacro(ARM_XACRO + "<!--" + "x" * (70 * 2**20) + "-->"),
                 case=XACRO_CASE, timeout=30),
    _xacro_row("info of a xacro", OK, argv=("info", "{folder}/arm.urdf.xacro")),
    _xacro_row("init of a xacro", OK, argv=_init("--out", "{folder}/init.toml",
                                                  urdf="{folder}/arm.urdf.xacro"),
               check=_reads_back("init.toml")),
]


def _no_inertials(text: str) -> str:
    return re.sub(r"<inertial>.*?</inertial>", "", text, flags=re.S)


def _chain_edit(n: int, change):
    return lambda ctx: (ctx.folder / "chain.urdf").write_text(change(_chain(n)))


def _written_reads_back(ctx):
    """init.toml reads back when init wrote it (a refusal is judged by its exit code)."""
    return _reads_back("init.toml")(ctx) if os.path.lexists(ctx.folder / "init.toml") else None


def _to_fill_in(*fragments: str):
    """A check: init.toml, a case to fill in, is a regular TOML file whose text names each of
    ``fragments`` (the links, the fix), with no work file beside it."""
    def check(ctx):
        path = ctx.folder / "init.toml"
        if path.is_symlink() or not path.is_file():
            return "init.toml is not a regular file"
        text = path.read_text()
        tomllib.loads(text)
        missing = [f for f in fragments if f not in text]
        hidden = [p.name for p in ctx.folder.iterdir() if p.name.startswith(".init.toml")]
        return (f"init.toml does not name {missing}" if missing else
                f"work files left: {hidden}" if hidden else None)
    return check


INIT_CHAIN = _init("--out", "{folder}/init.toml", urdf="{folder}/chain.urdf")
BARE = "init on descriptions without inertials"
BARE_ROWS = [
    Row(BARE, "a chain of 3 (it has inertials)", INIT_CHAIN, OK, _chain_edit(3, str),
        _reads_back("init.toml")),
    Row(BARE, "no inertial anywhere", INIT_CHAIN, FILL_IN, _chain_edit(3, _no_inertials),
        _to_fill_in("no <inertial> (mass and inertia) on links l0, l1, l2", "kinematics only",
                    "TO FILL IN: the robot file has no <inertial> on l0, l1, l2")),
    Row(BARE, "no inertial on the middle link", INIT_CHAIN, OK, _chain_edit(
        3, lambda t: re.sub(r'(<link name="l1">)<inertial>.*?</inertial>', r"\1", t)),
        _written_reads_back),
    Row(BARE, "an inertial with a mass and no inertia", INIT_CHAIN, OK, _chain_edit(
        3, lambda t: re.sub(r"<inertia [^>]*/>", "", t)), _reads_back("init.toml")),
    Row(BARE, "masses of zero", INIT_CHAIN, FILL_IN, _chain_edit(
        3, lambda t: t.replace('<mass value="1.0"/>', '<mass value="0"/>')), _to_fill_in(
            "a mass of 0 in the <inertial> of links l0, l1, l2", "gives l0, l1, l2 a mass of 0")),
    Row(BARE, "inertias of zero", INIT_CHAIN, OK, _chain_edit(
        3, lambda t: t.replace('ixx="0.01" iyy="0.01" izz="0.01"', 'ixx="0" iyy="0" izz="0"')),
        _reads_back("init.toml")),
    Row(BARE, "the one-link arm without its inertial", _init("--out", "{folder}/init.toml"),
        FILL_IN, lambda ctx: (ctx.folder / "one_link.urdf").write_text(
            _no_inertials(one_link_urdf())), _to_fill_in("no <inertial> (mass and inertia) on "
                                                         "link arm", "on arm; add")),
    Row(BARE, "only fixed joints", INIT_CHAIN, refuse(2, "no joint moves"), _chain_edit(
        3, lambda t: t.replace('type="revolute"', 'type="fixed"'))),
    Row(BARE, "every origin 0 0 0 (a chain of no length)", INIT_CHAIN, OK, _chain_edit(
        3, lambda t: t.replace('<origin xyz="0 0 0.1"/>', '<origin xyz="0 0 0"/>')),
        _written_reads_back),
    Row(BARE, "prismatic joints", INIT_CHAIN, OK, _chain_edit(
        3, lambda t: t.replace('type="revolute"', 'type="prismatic"').replace(
            'lower="-3" upper="3"', 'lower="-0.2" upper="0.2"')), _reads_back("init.toml")),
    Row(BARE, "continuous joints", INIT_CHAIN, OK, _chain_edit(
        3, lambda t: t.replace('type="revolute"', 'type="continuous"')), _written_reads_back),
    *[Row(BARE, f"init --{flag} {value}", (*INIT_CHAIN, f"--{flag}", value),
          refuse(2, f"--{flag}"), _chain_edit(3, str))
      for flag, value in (("move", "1e300,0,0"), ("move", "nan,0,0"), ("move", "a,b,c"),
                          ("move", "0.1,0"), ("duration", "1e-300"), ("duration", "nan"))],
    Row(BARE, "init --duration 1e9", (*INIT_CHAIN, "--duration", "1e9"), refuse(2, "budget"),
        _chain_edit(3, str)),
    Row(BARE, "init --frame of no frame", (*INIT_CHAIN, "--frame", "nope"), refuse(2, "nope"),
        _chain_edit(3, str)),
    Row(BARE, "init --frame the world's", (*INIT_CHAIN, "--frame", "base"), refuse(2, "base"),
        _chain_edit(3, str)),
]


def _design(**keys) -> str:
    text = CASE
    for key, value in keys.items():
        text = _set_case(f"controller.{key}", value, text)
    return text


DESIGN = "controller.design"
DESIGN_ROWS = [
    Row(DESIGN, "discrete exact", RUN, OK, case=_design(design='"discrete"')),
    Row(DESIGN, "discrete lqr", RUN, OK, case=_design(kind='"lqr"', design='"discrete"')),
    Row(DESIGN, "discrete series", RUN, refuse(2, "design"),
        case=_design(kind='"series"', design='"discrete"')),
    Row(DESIGN, "discrete computed torque", RUN, refuse(2, "design"),
        case=_design(kind='"computed_torque"', design='"discrete"')),
    Row(DESIGN, "design 'Discrete'", RUN, refuse(2, "controller.design"),
        case=_design(design='"Discrete"')),
    Row(DESIGN, "design a number", RUN, refuse(2, "controller.design"), case=_design(design="3")),
    Row(DESIGN, "design empty", RUN, refuse(2, "controller.design"), case=_design(design='""')),
    Row(DESIGN, "discrete at a 0.1 s control period", RUN, CLEAN, case=_set_case(
        "simulation.control_period", "0.1", _design(design='"discrete"'))),
    Row(DESIGN, "discrete with r_scale 1e-9", RUN, CLEAN,
        case=_design(design='"discrete"', r_scale="1e-9")),
    Row(DESIGN, "discrete with q_scale 1e9", RUN, CLEAN,
        case=_design(design='"discrete"', q_scale="1e9")),
    Row(DESIGN, "discrete without feedforward", RUN, CLEAN,
        case=_design(design='"discrete"', feedforward='"none"')),
    Row(DESIGN, "discrete, dt of a tenth of the period", RUN, CLEAN, case=_set_case(
        "simulation.dt", "2e-4", _design(design='"discrete"'))),
]


def _catalogue_row(name: str, call, *fragments: str) -> Row:
    """A library row: ``call()`` raises a DlccError naming ``fragments`` (else: what it did)."""
    def check(ctx):
        from dlcc_pin.errors import DlccError

        try:
            got = call()
        except DlccError as exc:
            text = str(exc)
            return None if all(f in text for f in fragments) and "\n" not in text else \
                f"the error does not name {fragments}: {text[:200]}"
        except Exception as exc:  # a traceback for the user
            return f"{type(exc).__name__}: {str(exc)[:200]}"
        return f"accepted: {str(got)[:200]}"
    return Row("datasheet catalogue", name, None, OK, None, check)


def _sheet(**facts) -> str:
    """A catalogue of one robot, ``facts`` (key = TOML value) besides its maker and model."""
    body = "".join(f"{k} = {v}\n" for k, v in facts.items())
    return f'schema = 1\n[robot.x]\nmaker = "m"\nmodel = "x"\njoints = ["a", "b"]\n{body}'


def _parse(text: str):
    from dlcc_pin.model.catalogue import parse

    return lambda: parse(text)


def _sheet_of(name: str):
    from dlcc_pin.model.catalogue import datasheet

    return lambda: datasheet(name)


SRC = 'source = "s"'
CATALOGUE_ROWS = [
    _catalogue_row("a robot it does not have", _sheet_of("nope"), "nope"),
    _catalogue_row("an empty robot name", _sheet_of(""), "''"),
    _catalogue_row("a robot name that is a path", _sheet_of("../../etc/passwd"), "passwd"),
    _catalogue_row("an empty catalogue", _parse(""), "schema"),
    _catalogue_row("schema 2", _parse("schema = 2\n"), "schema"),
    _catalogue_row("not TOML", _parse("[robot\n"), "TOML"),
    _catalogue_row("a negative rated payload", _parse(_sheet(
        rated_payload_kg=f"{{ value = -1.0, {SRC} }}")), "rated_payload_kg"),
    _catalogue_row("a payload of 1e300 kg", _parse(_sheet(
        rated_payload_kg=f"{{ value = 1e300, {SRC} }}")), "rated_payload_kg"),
    _catalogue_row("a payload nan", _parse(_sheet(
        rated_payload_kg=f"{{ value = nan, {SRC} }}")), "rated_payload_kg"),
    _catalogue_row("a payload true", _parse(_sheet(
        rated_payload_kg=f"{{ value = true, {SRC} }}")), "rated_payload_kg"),
    _catalogue_row("a value without a source", _parse(_sheet(
        rated_payload_kg="{ value = 3.0 }")), "rated_payload_kg"),
    _catalogue_row("an empty source", _parse(_sheet(
        rated_payload_kg='{ value = 3.0, source = " " }')), "source"),
    _catalogue_row("a bare number", _parse(_sheet(rated_payload_kg="3.0")), "rated_payload_kg"),
    _catalogue_row("three torques for two joints", _parse(_sheet(
        peak_torque_nm=f"{{ value = [1.0, 2.0, 3.0], {SRC} }}")), "peak_torque_nm"),
    _catalogue_row("a torque of 1e9 N m", _parse(_sheet(
        peak_torque_nm=f"{{ value = [1.0, 1e9], {SRC} }}")), "peak_torque_nm"),
    _catalogue_row("a speed of 1e4 rad/s", _parse(_sheet(
        speed_limit_rad_s=f"{{ value = [1.0, 1e4], {SRC} }}")), "speed_limit_rad_s"),
    _catalogue_row("a voltage of 0 V", _parse(_sheet(
        rated_payload_kg=f"{{ value = 3.0, {SRC}, voltage_v = 0 }}")), "voltage"),
    _catalogue_row("a rating that is a number", _parse(_sheet(
        rating=f"{{ value = 3.0, {SRC} }}")), "rating"),
    _catalogue_row("an unknown fact", _parse(_sheet(colour=f'{{ value = "red", {SRC} }}')),
                   "colour"),
    _catalogue_row("a robot without a model", _parse('schema = 1\n[robot.x]\nmaker = "m"\n'),
                   "model"),
    _catalogue_row("a catalogue 100000 deep", _parse("schema = 1\nx = " + DEEP_ARRAY + "\n"),
                   "datasheets.toml"),
]


STUDY_WORKERS = ("study", "{folder}/study.toml", "--out", "{out}", "--workers")
WORKERS = "parallel workers"
WORKER_ROWS = [
    Row(WORKERS, "study --workers 100000 on 2 points", (*STUDY_WORKERS, "100000"),
        warn("100000", "cores"), _write_file("study.toml", STUDY)),
    Row(WORKERS, "study --workers 10**30", (*STUDY_WORKERS, "1" + "0" * 30),
        warn("cores"), _write_file("study.toml", STUDY)),
    *[Row(WORKERS, f"study --workers {v}", (*STUDY_WORKERS, v), refuse(2, "--workers"),
          _write_file("study.toml", STUDY)) for v in ("-5", "1.5", "x", "", "0x10", "nan")],
    Row(WORKERS, "chart --workers 64 on 4 points", (*CHART[:-4], "--workers", "64", "--range",
                                                   "0:0.05"), warn("cores")),
    Row(WORKERS, "pareto --workers 64", _on_case("pareto", "--workers", "64", "--scales",
                                                 "1,1.2"), warn("cores")),
]

STILL = edit(CASE, "points = [[0.0], [-0.01]]", "points = [[0.0], [0.0]]")
RANGE_ROWS.append(Row(RANGE, "pareto of a path that does not move", _on_case(
    "pareto", "--workers", "1", "--scales", "1,1.2"), refuse(2, "does not move"), case=STILL))


# ------------------------------------------------ a sixth audit: dlcc rating, init on xacros and
# bare descriptions, the catalogue, --basis, --workers and --long (issue 38's fourth round). A
# rating that runs is CLEAN, not OK: its parts' headers (static rating, load diagram, test cycle
# n) are progress lines on stderr as a paper or compare run prints them; its check reads the
# record.
RATING = "dlcc rating"
RATE = ("rating", "{folder}/one_link.urdf", "--out", "{out}", "--samples", "10")
RATE_CASE = ("rating", "{case}", "--out", "{out}", "--samples", "10")


def _rated(name: str):
    """A check: ``out/<name>_rating`` holds the rating's record."""
    def check(ctx):
        folder = ctx.out / f"{name}_rating"
        return None if folder.is_dir() and any(folder.iterdir()) else f"no {folder}"
    return check


def _rate_first(ctx):
    assert main(list(a.format(case=ctx.case, out=ctx.out) for a in RATE_CASE)) == 0


def _mixed_chain(text: str) -> str:
    """The chain with l1's <inertial> gone and l2's mass 0."""
    text = re.sub(r'(<link name="l1">)<inertial>.*?</inertial>', r"\1", text)
    return text.replace('<link name="l2"><inertial><mass value="1.0"/>',
                        '<link name="l2"><inertial><mass value="0"/>')


def _rate_chain(*flags: str) -> tuple:
    return ("rating", "{folder}/chain.urdf", "--out", "{out}", "--samples", "10", *flags)


SIXTH_ROWS = [
    Row(RATING, "rating --samples 0", (*RATE[:-1], "0"), refuse(2, "--samples")),
    Row(RATING, "rating --samples 10**9", (*RATE[:-1], "1000000000"), refuse(2, "--samples")),
    Row(RATING, "rating --samples x", (*RATE[:-1], "x"), refuse(2, "--samples")),
    Row(RATING, "rating --basis continuous without rated_torque", (*RATE, "--basis",
                                                                    "continuous"),
        refuse(2, "rated_torque")),
    Row(RATING, "rating --basis rated", (*RATE, "--basis", "rated"), refuse(2, "--basis")),
    Row(RATING, "rating --frame of no frame", (*RATE, "--frame", "nope"), refuse(2, "nope")),
    Row(RATING, "rating --frame the world's", (*RATE, "--frame", "base"), refuse(2, "base")),
    Row(RATING, "rating of a file not there", ("rating", "{folder}/nothere.urdf", "--out",
                                               "{out}"), refuse(2, "nothere.urdf")),
    Row(RATING, "rating of only fixed joints", _rate_chain(), refuse(2, "no joint moves"),
        _chain_edit(3, lambda t: t.replace('type="revolute"', 'type="fixed"'))),
    Row(RATING, "rating --out a file", ("rating", "{folder}/one_link.urdf", "--out",
                                        "{case}"), refuse(2, "--out")),
    Row(RATING, "rating of a chain without inertials", _rate_chain(), refuse(
        2, "inertial", "l0"), _chain_edit(3, _no_inertials)),
    Row(RATING, "rating of a case file", RATE_CASE, CLEAN, check=_rated("one_link")),
    Row(RATING, "rating of a case twice without --force", RATE_CASE, refuse(3, "--force"),
        _rate_first),
    Row(RATING, "rating of continuous joints", _rate_chain(), CLEAN, _chain_edit(
        3, lambda t: t.replace('type="revolute"', 'type="continuous"')), _rated("chain")),
    Row(RATING, "rating of a xacro", ("rating", "{folder}/arm.urdf.xacro", "--out", "{out}",
                                      "--samples", "10"), CLEAN, _xacro(), _rated("one_link")),
    Row(RATING, "rating of a case whose URDF is gone", RATE_CASE, refuse(2, "gone.urdf"),
        case=edit(CASE, '"one_link.urdf"', '"gone.urdf"')),
    Row(RATING, "rating of a study file", ("rating", "{folder}/study.toml", "--out", "{out}"),
        refuse(2, "study.toml"), _write_file("study.toml", STUDY)),
    Row(RATING, "rating --json", (*RATE_CASE, "--json"), CLEAN, check=_rated("one_link")),
    Row(BARE, "init of a xacro with --xacro-arg", (*_init("--out", "{folder}/init.toml",
                                                          urdf="{folder}/arm.urdf.xacro"),
                                                   "--xacro-arg", "length:=0.3"), OK,
        _xacro(), _reads_back("init.toml")),
    Row(BARE, "init --xacro-arg it does not declare", (*_init(
        "--out", "{folder}/init.toml", urdf="{folder}/arm.urdf.xacro"), "--xacro-arg",
        "size:=0.3"), refuse(2, "'size'"), _xacro()),
    Row(BARE, "init --xacro-arg name=value", (*_init(
        "--out", "{folder}/init.toml", urdf="{folder}/arm.urdf.xacro"), "--xacro-arg",
        "length=0.3"), refuse(2, "--xacro-arg"), _xacro()),
    Row(BARE, "init of a xacro computing for ever", _init(
        "--out", "{folder}/init.toml", urdf="{folder}/arm.urdf.xacro"), refuse(2, "CPU time"),
        _xacro(old=ORIGIN, new='<origin xyz="${9**9**9**9} 0 0"/>')),
    Row(BARE, "init of a xacro with the old <macro> tag", _init(
        "--out", "{folder}/init.toml", urdf="{folder}/arm.urdf.xacro"), refuse(2, "macro"),
        _xacro(old='<link name="base"/>', new='<macro name="m"/><link name="base"/>')),
    Row(BARE, "init of a xacro without inertials", _init(
        "--out", "{folder}/init.toml", urdf="{folder}/arm.urdf.xacro"), FILL_IN,
        _xacro(_no_inertials(ARM_XACRO)), _to_fill_in("no <inertial> on arm")),
    Row(BARE, "a link without inertial and one of mass 0", INIT_CHAIN, FILL_IN,
        _chain_edit(3, _mixed_chain), _to_fill_in("no <inertial> on l1",
                                                  "gives l2 a mass of 0")),
    Row(BARE, "init --datasheet it does not have", (*INIT_CHAIN, "--datasheet", "nope"),
        refuse(2, "--datasheet", "nope"), _chain_edit(3, str)),
    Row(BARE, "init --datasheet empty", (*INIT_CHAIN, "--datasheet", ""),
        refuse(2, "--datasheet"), _chain_edit(3, str)),
    Row(BARE, "init --datasheet of another robot's joints", (*INIT_CHAIN, "--datasheet", "ur5"),
        refuse(2, "ur5", "j0"), _chain_edit(3, str)),
    Row(BARE, "init ur5 --datasheet ur3", _init("--out", "{folder}/init.toml", urdf="ur5")
        + ("--datasheet", "ur3"), warn("ur5", "ur3")),
    Row(BARE, "info --datasheet of another robot's joints", ("info", "{folder}/one_link.urdf",
                                                             "--datasheet", "ur5"),
        refuse(2, "ur5", "shoulder")),
    Row(BARE, "init of a chain without inertials --duration 5e-4", (
        *INIT_CHAIN, "--duration", "5e-4"), refuse(2, "--duration"),
        _chain_edit(3, _no_inertials)),
    Row(BARE, "init --orientation hold on three joints", (*INIT_CHAIN, "--orientation",
                                                          "hold"), refuse(2, "--orientation"),
        _chain_edit(3, lambda t: t.replace('<axis xyz="0 1 0"/><limit lower="-3" upper="3" '
                                           'effort="100" velocity="10"/></joint>\n<link '
                                           'name="l1">', '<axis xyz="0 0 1"/><limit lower="-3" '
                                           'upper="3" effort="100" velocity="10"/></joint>\n'
                                           '<link name="l1">', 1))),
    _catalogue_row("a robot name in capitals", _sheet_of("UR5"), "UR5"),
    _catalogue_row("a robot twice", _parse(_sheet() + '[robot.x]\nmaker = "m"\n'), "TOML"),
    _catalogue_row("a joint named twice", _parse(_sheet().replace('["a", "b"]', '["a", "a"]')),
                   "'a'"),
    _catalogue_row("an example-robot-data name of a number", _parse(_sheet(
        example_robot_data="[3]")), "example_robot_data"),
    _catalogue_row("a continuous torque above the peak", _parse(_sheet(
        peak_torque_nm=f"{{ value = [10.0, 10.0], {SRC} }}",
        continuous_torque_nm=f"{{ value = [50.0, 50.0], {SRC} }}")), "continuous_torque_nm"),
    Row(WORKERS, "study --workers 0", (*STUDY_WORKERS, "0"), refuse(2, "--workers"),
        _write_file("study.toml", STUDY)),
    Row(WORKERS, "pareto --workers 0", _on_case("pareto", "--workers", "0"),
        refuse(2, "--workers")),
    Row(WORKERS, "study --long on 2 points", (*STUDY_WORKERS, "1", "--long"), OK,
        _write_file("study.toml", STUDY)),
    Row(WORKERS, "study --workers and --scheduler", (*STUDY_WORKERS, "2", "--scheduler",
                                                     "tcp://127.0.0.1:9"),
        refuse(2, "127.0.0.1:9"), _write_file("study.toml", STUDY)),
]


AUDIT = [*CASE_ROWS, *FILE_ROWS, *URDF_ROWS, *TAMPER_ROWS, *LINK_ROWS, *FLAG_ROWS, *NOTHING_ROWS,
         *BEHAVIOUR_ROWS, *SIGNAL_ROWS, *INIT_ROWS, *STALE_ROWS, *STUDY_ROWS, *RECORD_ROWS,
         *RANGE_ROWS, *ENV_ROWS, *XACRO_ROWS, *BARE_ROWS, *DESIGN_ROWS, *CATALOGUE_ROWS,
         *WORKER_ROWS, *SIXTH_ROWS]

# Rows not yet good whose fix is in a module another change owns: (kind, name) -> the fix.
# Each is an expected failure that must fail (strict): fixed, it is taken off this list.
PENDING: dict = {}


def _param(row: Row):
    fix = PENDING.get((row.kind, row.name))
    return pytest.param(row, marks=pytest.mark.xfail(strict=True, reason=fix)) if fix else row


def base_result(folder: Path) -> Path:
    """A finished result of CASE (no figures) in ``folder``/out/one_link: what rows tamper."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "one_link.urdf").write_text(one_link_urdf())
    (folder / "case.toml").write_text(CASE)
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        code = main(["run", str(folder / "case.toml"), "--out", str(folder / "out"), "--figures",
                     "none"])
    assert code == 0
    return folder / "out" / "one_link"


class Hang(BaseException):
    """A row that took more than ROW_CPU_SECONDS of CPU time (no ``except Exception`` of the
    code under test holds it)."""


ROW_CPU_SECONDS = 60  # every row takes under 5 s; a search of a 10^4 s motion takes hours


def _hang(signum, frame):
    raise Hang(f"over {ROW_CPU_SECONDS} s of CPU time")


def attempt(row: Row, folder: Path, base: Path) -> tuple[str, str]:
    """(good, weak or bad; what happened) of ``row`` run in the empty ``folder``; a row that
    hangs is bad (CPU time, SIGVTALRM: the command's own SIGALRM is its heartbeat)."""
    previous = signal.signal(signal.SIGVTALRM, _hang)
    signal.setitimer(signal.ITIMER_VIRTUAL, ROW_CPU_SECONDS)
    try:
        return _attempt(row, folder, base)
    except Hang as exc:
        return "bad", f"hangs: {exc}"
    finally:
        signal.setitimer(signal.ITIMER_VIRTUAL, 0)
        signal.signal(signal.SIGVTALRM, previous)


def _attempt(row: Row, folder: Path, base: Path) -> tuple[str, str]:
    ctx = Ctx(folder, base)
    (folder / "one_link.urdf").write_text(one_link_urdf())
    ctx.case.write_text(row.case)
    shutil.copytree(base, ctx.res)
    code, err = 0, ""
    try:
        if row.prepare is not None:
            with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(
                    io.StringIO()):
                row.prepare(ctx)
        if row.argv is not None:
            argv = [a.format(case=ctx.case, out=ctx.out, res=ctx.res, folder=folder,
                             user=ctx.user) for a in row.argv]
            stderr = io.StringIO()
            with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
                try:
                    code = main(argv)
                except SystemExit as exc:  # the parser's refusal
                    code = exc.code
            err = stderr.getvalue()
    except Exception as exc:  # a traceback
        return "bad", f"{type(exc).__name__}: {str(exc)[:200]}"
    try:
        problem = row.check(ctx) if row.check is not None else None
    except Exception as exc:  # the check could not even read what the command left
        problem = f"{type(exc).__name__} in the check: {str(exc)[:200]}"
    return classify(row.expect, code, err, problem)


def classify(expect: tuple, code: int, err: str, problem: str | None) -> tuple[str, str]:
    """The verdict on one outcome (see the section's comment)."""
    lines = [line for line in err.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("dlcc: ")
              and not line.startswith("dlcc: warning:")]
    warned = [line for line in lines if line.startswith("dlcc: warning:")]
    stray = [line for line in lines if not line.startswith(("dlcc: ", "  "))]
    said = f"exit {code}: " + " | ".join(errors + warned + stray)[:300]
    kind, want, fragments = expect

    def names(line: str) -> bool:
        return all(f.lower() in line.lower() for f in fragments)

    if problem is not None or any("Traceback" in line for line in stray) or code not in (
            0, 2, 3, 130, *([want] if kind == "fill" else [])):
        return "bad", problem or said
    clean = len(errors) == 1 and not stray
    if kind == "fill":  # the case's text is judged by the row's check
        return ("good" if code == want and not errors and not stray else "weak"), said
    if kind == "refuse":  # accepting it silently is weak (as issue 27 counted a rendered
        if code == want and clean and names(errors[0]):  # dlcc_kg = -5); losing data is bad
            return "good", said
        return ("weak" if code == 0 or errors else "bad"), said
    if kind == "warn":
        if (code == 0 and any(names(w) for w in warned)) or (code == 2 and clean and names(
                errors[0])):
            return "good", said
        return ("weak" if code in (0, 2) else "bad"), said
    if kind == "ok":
        return ("good" if code == 0 and not stray else "weak" if code in (2, 3) else "bad"), said
    return ("good" if code == 0 or clean else "bad"), said  # clean


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    return base_result(tmp_path_factory.mktemp("base"))


@pytest.mark.parametrize("row", [_param(r) for r in AUDIT], ids=[f"{r.kind}: {r.name}"
                                                                 for r in AUDIT])
def test_a_hostile_input_is_handled_well(row, finished, tmp_path):
    verdict, what = attempt(row, tmp_path, finished)
    assert verdict == "good", what


def test_the_audit_has_300_rows_and_no_two_alike():
    assert len(AUDIT) >= 300
    assert len({(r.kind, r.name) for r in AUDIT}) == len(AUDIT)
    assert set(PENDING) <= {(r.kind, r.name) for r in AUDIT}


def test_a_study_past_its_budget_is_refused_before_it_starts_unless_meant():
    """The estimate is the steps of a run (duration and hold over dt) x max_simulations per
    point: CASE is (1 + 0.5) s / 2 ms x 30 = 22500 steps."""
    from dlcc_pin.errors import WorkTooLarge
    from dlcc_pin.files import study_table

    data = tomllib.loads(CASE)
    assert study_table.point_work(data) == pytest.approx(22500)
    fits = int(study_table.STUDY_BUDGET // 22500)
    assert study_table.check_study_work([data] * fits, "s") == pytest.approx(fits * 22500)
    with pytest.raises(WorkTooLarge, match=f"s: {fits + 1} cases .* past the budget"):
        study_table.check_study_work([data] * (fits + 1), "s")
    assert study_table.check_study_work([data] * (fits + 1), "s", long=True) > 0
    meant = json.loads(json.dumps(data))
    meant["search"]["long"] = True
    assert study_table.check_study_work([meant] * (fits + 1), "s") > 0


def test_long_work_off_a_terminal_says_how_far_it_is_and_how_long_is_left(folder, capsys,
                                                                          monkeypatch):
    """The heartbeat (every 10 s; here 0.05 s) names the part that runs and, once some of it is
    measured, the time left; stderr is not a terminal under pytest. The run is long enough (10 s
    simulated, about 0.3 s of wall time on an idle core) for several beats inside it."""
    from dlcc_pin.cli.progress import HEARTBEAT

    monkeypatch.setattr(HEARTBEAT, "every", 0.05)
    (folder / "case.toml").write_text(edit(CASE, "durations = [1.0]", "durations = [10.0]"))
    assert main(["run", str(folder / "case.toml"), "--out", str(folder / "out"), "--figures",
                 "none"]) == 0
    beats = [line for line in capsys.readouterr().err.splitlines()
             if "simulated time:" in line or "so far" in line]
    assert any(re.search(r"run \d, simulated time: \d+% after \d+ s, about \d+ s left", line)
               for line in beats), beats


def test_work_past_the_budget_asks_for_long(folder, capsys, monkeypatch):

    monkeypatch.setattr(case_build, "WORK_BUDGET", 1000)  # the case: 500 steps x 30 simulations
    (folder / "case.toml").write_text(CASE)
    args = ["run", str(folder / "case.toml"), "--out", str(folder / "out"), "--figures", "none"]
    assert main(args) == 2
    assert "past the budget of 1000" in capsys.readouterr().err
    assert main([*args, "--long"]) == 0


def test_a_study_chart_or_pareto_past_the_study_budget_starts_only_with_long(folder, capsys,
                                                                             monkeypatch):
    """Past STUDY_BUDGET (here 30000 steps: two points of CASE are 2 x 22500) study, chart and
    pareto are refused before any point runs, naming --long; with --long the study runs."""
    from dlcc_pin.files import study_table

    monkeypatch.setattr(study_table, "STUDY_BUDGET", 30000)
    (folder / "case.toml").write_text(CASE)
    (folder / "study.toml").write_text(STUDY)
    out = folder / "out"
    commands = {"study": ["study", str(folder / "study.toml"), "--out", str(out), "--workers",
                          "1"],
                "chart": [a.format(case=folder / "case.toml", out=out) for a in CHART],
                "pareto": ["pareto", str(folder / "case.toml"), "--out", str(out), "--workers",
                           "1", "--scales", "1,1.2"]}
    for name, args in commands.items():
        assert main(args) == 2, name
        err = capsys.readouterr().err.strip()
        assert "past the budget of 30000 for a study" in err and "--long (search.long" in err, err
        assert all(p.read_text().count("\n") == 1 for p in out.glob("*/rows.jsonl")), name
        # rows.jsonl holds its header only: no point ran
    assert main([*commands["study"], "--long"]) == 0
    with open(out / "grid" / "results.csv") as f:
        assert [r["status"] for r in csv.DictReader(f)] == ["ok", "ok"]
