"""The dlcc command: case files for many robots, bad input, result folders, HTML playback."""

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import browse, need_chromium

from dlcc_pin import load_robot
from dlcc_pin.cli import main

CASES = Path(__file__).resolve().parents[1] / "examples" / "cases"


@pytest.mark.parametrize("case", sorted(p.name for p in CASES.glob("*.toml")))
def test_every_example_case_runs_and_writes_its_result(case, tmp_path, capsys):
    assert main(["run", str(CASES / case), "--out", str(tmp_path), "--tol", "0.25"]) == 0
    out = capsys.readouterr().out
    assert "DLCC =" in out
    folder = next(tmp_path.iterdir())
    record = json.loads((folder / "dlcc.json").read_text())
    assert record["dlcc_kg"] > 0 and record["simulations"] <= 8
    assert (folder / "case.toml").read_text() == (CASES / case).read_text()
    page = (folder / "report.html").read_text()
    assert (folder / "run.npz").exists() and 'id="dlcc-charts"' in page
    assert not (folder / "figures").exists()  # PNGs on demand: `dlcc plot`


def write_case(tmp_path, text):
    path = tmp_path / "case.toml"
    path.write_text(text)
    return str(path)


GOOD = """
name = "z1"
[robot]
urdf = "z1"
payload_frame = "gripperStator"
locked_joints = { jointGripper = 0.0 }
[task]
kind = "line"
points = [[0.2675, 0.0, 0.4593], [0.3675, 0.1, 0.3593]]
duration = 1.0
seed = [0.0, 1.2, -1.0, -0.3, 0.0, 0.0]
[constraints]
delta = 0.01
"""


@pytest.mark.parametrize("change,message", [
    (("delta = 0.01", "delat = 0.01"), "unknown key 'constraints.delat'; valid keys here: delta"),
    (('urdf = "z1"', 'urdf = "missing.urdf"'), "not found"),
    (('payload_frame = "gripperStator"', 'payload_frame = "hand"'), "no frame 'hand'"),
    (("[0.3675, 0.1, 0.3593]", "[1.3675, 0.1, 0.3593]"), "out of reach"),
    (('kind = "line"', 'kind = "spiral"'), "'task.kind' must be one of \"line\""),
])
def test_bad_case_files_give_one_line_and_exit_code_2(tmp_path, capsys, change, message):
    path = write_case(tmp_path, GOOD.replace(*change))
    assert main(["run", path, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and err.count("\n") == 1


def test_missing_limits_and_motor_data_are_asked_for(tmp_path, capsys):
    text = (CASES / "double_pendulum.toml").read_text()
    no_limits = text.replace("joint_limits = { joint1 = [-3.14, 3.14], joint2 = [-3.14, 3.14] }", "")
    assert main(["run", write_case(tmp_path, no_limits), "--out", str(tmp_path)]) == 2
    assert "joint_limits" in capsys.readouterr().err
    no_motors = text.replace("[robot.motors]\njoint1 = [20.0, 10.0]\njoint2 = [10.0, 10.0]\n", "")
    assert no_motors != text
    assert main(["run", write_case(tmp_path, no_motors), "--out", str(tmp_path)]) == 2
    assert "motors=" in capsys.readouterr().err


def test_result_folder_is_not_overwritten_without_force(tmp_path, capsys):
    path = write_case(tmp_path, GOOD)
    out = tmp_path / "out"
    assert main(["run", path, "--out", str(out), "--tol", "0.5"]) == 0
    stamp = (out / "z1" / "dlcc.json").read_text()
    assert main(["run", path, "--out", str(out)]) == 3
    assert "--force" in capsys.readouterr().err
    assert (out / "z1" / "dlcc.json").read_text() == stamp
    assert main(["run", path, "--out", str(out), "--tol", "0.5", "--force"]) == 0


def test_plot_and_robots(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", write_case(tmp_path, GOOD), "--out", str(out), "--tol", "0.5"]) == 0
    assert main(["plot", str(out / "z1")]) == 0
    assert len(list((out / "z1" / "figures").glob("*.png"))) == 5
    assert main(["robots"]) == 0
    assert "ur5" in capsys.readouterr().out
    assert main(["plot", str(tmp_path)]) == 2


def test_playback_renders_in_headless_chromium(tmp_path):
    need_chromium()
    out = tmp_path / "out"
    assert main(["run", str(CASES / "double_pendulum.toml"), "--out", str(out), "--tol", "0.5"]) == 0
    assert main(["play", str(out / "double_pendulum")]) == 0
    page = out / "double_pendulum" / "playback.html"
    shot = tmp_path / "shot.png"
    browse(page, tmp_path / "profile", f"--screenshot={shot}", size="800,600")
    import matplotlib.image as mpimg

    image = mpimg.imread(shot)[..., :3]
    payload = (image[..., 0] > 0.6) & (image[..., 1] < 0.45) & (image[..., 2] < 0.35)
    assert payload.sum() > 20  # the red payload sphere is drawn: the scene rendered


def test_locking_a_joint_equals_the_full_model_at_that_position():
    full = load_robot("ur5", payload_frame="tool0")
    locked = load_robot("ur5", payload_frame="tool0", locked_joints={"wrist_3_joint": 0.7})
    q = np.array([0.1, -0.5, 0.9, -0.3, 0.4, 0.7])
    assert np.allclose(full.frame_pose(q).homogeneous, locked.frame_pose(q[:5]).homogeneous,
                       atol=1e-12)
    assert locked.total_mass == pytest.approx(full.total_mass)


def test_live_playback_serves_and_stops(tmp_path):
    import urllib.request

    from dlcc_pin.files import results
    from dlcc_pin.report.viz import serve

    out = tmp_path / "out"
    assert main(["run", str(CASES / "double_pendulum.toml"), "--out", str(out), "--tol", "0.5"]) == 0
    saved = results.read(out / "double_pendulum")
    robot, run = saved.robot, saved.run
    pages = []  # instead of waiting for Ctrl-C, load the page once from the live server
    url = serve(robot, run, wait=lambda url: pages.append(urllib.request.urlopen(url, timeout=10)
                                                          .read()))
    assert url.startswith("http://127.0.0.1") and b"meshcat" in pages[0].lower()


def test_progress_charges_a_simulation_only_from_its_first_step(capsys, monkeypatch):
    """Work between two runs (a weight sweep, figures) is not counted as the next run's time,
    and the time-left estimate comes from the run's own pace."""
    from types import SimpleNamespace

    from dlcc_pin.cli import progress as shown

    clock = iter([0.0, 0.0, 40.0, 41.0, 41.5])  # perf_counter at each call below
    monkeypatch.setattr(shown.time, "perf_counter", lambda: next(clock))
    progress = shown.Printed(every=0.5)  # 0
    monkeypatch.setattr(progress, "tty", False)
    progress.stage("a sweep that reports no steps")
    progress.trial(SimpleNamespace(mass=1.0, feasible=True))  # 0: run 1 ends
    progress.step(0.0, 10.0)  # 40: run 2's first step, 40 s after run 1
    progress.step(1.0, 10.0)  # 41: a line, 1 s simulated in 1 s of wall time
    progress.trial(SimpleNamespace(mass=2.0, feasible=True))  # 41.5: run 2 ends
    lines = capsys.readouterr().err.splitlines()
    assert "about 9 s left" in lines[2], lines
    assert lines[3].endswith("[1.5 s]"), lines


def test_json_output_is_strict_json_with_the_records_spelling_of_inf(tmp_path, capsys):
    """--json prints what a strict parser reads: an unbounded bound as "inf", as dlcc.json
    stores it (json.dumps would print a bare Infinity)."""
    from conftest import ONE_LINK_CASE, one_link_urdf

    (tmp_path / "one_link.urdf").write_text(one_link_urdf())  # speed limit 1e6: no speed bound
    (tmp_path / "case.toml").write_text(ONE_LINK_CASE)
    assert main(["run", str(tmp_path / "case.toml"), "--out", str(tmp_path / "out"), "--json",
                 "--figures", "none"]) == 0

    def refuse(constant):
        raise ValueError(f"not JSON: {constant}")

    printed = json.loads(capsys.readouterr().out, parse_constant=refuse)
    stored = json.loads((tmp_path / "out" / "one_link" / "dlcc.json").read_text(),
                        parse_constant=refuse)
    assert printed["bounds"]["speed"]["mass"] == stored["bounds"]["speed"]["mass"] == "inf"
    assert printed["dlcc_kg"] == stored["dlcc_kg"] > 0


def test_a_job_names_its_parameter_and_the_command_line_names_the_flag(tmp_path, capsys):
    """The parameter -> flag table: a job's error names `ranges`; `dlcc chart` shows --range."""
    from dlcc_pin.errors import DlccError
    from dlcc_pin.jobs.chart import chart_case

    path = write_case(tmp_path, GOOD)
    with pytest.raises(DlccError) as error:
        chart_case(path, tmp_path / "out", ranges=[(0.0, 0.1)] * 3)
    assert "`ranges`" in str(error.value) and "--" not in str(error.value)
    assert main(["chart", path, "--out", str(tmp_path / "out"), "--range",
                 "0:0.1,0:0.1,0:0.1"]) == 2
    err = capsys.readouterr().err
    assert err == "dlcc: --range: give one lo:hi for both axes or one per axis, got 3\n"
    assert not (tmp_path / "out" / "z1_chart").exists()


@pytest.mark.parametrize("argv, parameter, flag", [
    (["chart", "c.toml"], "ranges", "--range"), (["chart", "c.toml"], "workers", "--workers"),
    (["pareto", "c.toml"], "scale_range", "--range"), (["run", "c.toml"], "tol", "--tol"),
    (["optimize", "c.toml"], "duration", "--duration"), (["paper", "all"], "figures", "--figures"),
    (["size", "c.toml", "--payload", "1"], "payload", "--payload")])
def test_each_command_has_its_parameter_to_flag_table(argv, parameter, flag):
    from dlcc_pin.cli import flagged
    from dlcc_pin.cli.parser import build

    flags = build().parse_args(argv).flags
    assert flags[parameter] == flag
    assert flagged(f"`{parameter}` 'x': give one", flags) == f"{flag} 'x': give one"
    assert flagged("`unknown` stays", flags) == "`unknown` stays"


def test_the_case_folder_records_the_case_and_its_overrides_once_and_commits(tmp_path):
    """case.toml and overrides.json before the job writes (the report shows them), the case
    read once with the overrides, the commit at the end; an error leaves nothing."""
    from dlcc_pin.files import results
    from dlcc_pin.jobs.folder import case_folder

    path, out = write_case(tmp_path, GOOD), tmp_path / "out"
    with case_folder(path, out, "_x", overrides={"search": {"tol": 0.5}}) as job:
        assert (job.folder / "case.toml").read_text() == GOOD
        assert json.loads((job.folder / "overrides.json").read_text()) == {"search": {"tol": 0.5}}
        assert job.case_file.search.tol == 0.5 and job.spec.data["search"]["tol"] == 0.5
        assert not job.target.exists()
    assert job.target == out / "z1_x" and results.marker(job.target)["complete"]
    with pytest.raises(KeyboardInterrupt), case_folder(path, out, "_y") as job:
        (job.folder / "half.txt").write_text("half")
        raise KeyboardInterrupt  # as Ctrl-C mid-job
    assert sorted(p.name for p in out.iterdir()) == ["z1_x"]


def test_the_library_logs_nowhere_until_debug_shows_it(tmp_path, capsys):
    import logging

    log = logging.getLogger("dlcc_pin")
    assert any(isinstance(h, logging.NullHandler) for h in log.handlers)
    before = list(log.handlers)
    path = tmp_path / "case.toml"
    path.write_text(GOOD)
    assert main(["--debug", "run", str(path), "--out", str(tmp_path / "out"), "--tol", "0.5",
                 "--figures", "none"]) == 0
    assert f"dlcc: dlcc_pin.jobs.folder: committed {tmp_path / 'out' / 'z1'}" in \
        capsys.readouterr().err
    assert log.handlers == before


def test_paper_without_tol_takes_the_reproductions_default(monkeypatch, tmp_path):
    """`dlcc paper all` as the README runs it (no --tol) must not hand the search tol = None."""
    from dlcc_pin.paper import reproduce

    seen = {}

    def reproduce_all(*args, **kwargs):
        seen.update(kwargs)
        return {}

    monkeypatch.setattr(reproduce, "reproduce_all", reproduce_all)
    assert main(["paper", "all", "--out", str(tmp_path / "out")]) == 0
    assert seen.get("tol", "the default") is not None
    assert main(["paper", "all", "--out", str(tmp_path / "out"), "--tol", "0.02"]) == 0
    assert seen["tol"] == 0.02
