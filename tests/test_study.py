"""Studies: the same table serially, on local processes and on Dask; resuming; motor sizing."""

import copy
import csv
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import ONE_LINK_CASE, one_link_urdf

from dlcc_pin.analyses.sizing import size_motors
from dlcc_pin.capacity.dlcc import run
from dlcc_pin.errors import DlccError
from dlcc_pin.files import config
from dlcc_pin.files.study import executor, read_study, run_study

CASE = ONE_LINK_CASE
STUDY = """
name = "grid"
base = "case.toml"
[axes]
"motors.scale" = [1.0, 1.5]
"constraints.delta" = [0.01, 0.02]
"""


@pytest.fixture
def study_file(tmp_path):
    (tmp_path / "one_link.urdf").write_text(one_link_urdf(stall=20.0))
    (tmp_path / "case.toml").write_text(CASE)
    (tmp_path / "study.toml").write_text(STUDY)
    return tmp_path / "study.toml"


def outputs(rows):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def test_same_table_serially_with_processes_and_on_dask(study_file, tmp_path):
    study = read_study(study_file)
    serial = run_study(study, tmp_path / "serial", executor(workers=1))
    assert len(serial) == 4 and all(r["status"] == "ok" for r in serial)
    assert float(serial[2]["dlcc_kg"]) > float(serial[0]["dlcc_kg"]) + 1  # stronger motors
    with executor(workers=2) as pool:
        local = run_study(study, tmp_path / "local", pool)
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, executor(
            scheduler=cluster.scheduler_address) as pool:
        dask_rows = run_study(study, tmp_path / "dask", pool)
    assert outputs(serial) == outputs(local) == outputs(dask_rows)


def test_a_killed_study_resumes_with_only_the_missing_cases(study_file, tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "dlcc_pin.cli", "study", str(study_file),
                             "--out", str(out), "--workers", "1"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    table = out / "grid" / "results.csv"
    deadline = time.time() + 120
    while time.time() < deadline and len(read_rows(table)) < 1:
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    before = read_rows(table)
    assert 1 <= len(before) < 4
    rows = run_study(read_study(study_file), table.parent, executor(workers=1))
    after = read_rows(table)
    assert len(after) == 4 == len({r["key"] for r in after})
    assert after[: len(before)] == before  # finished rows kept as they were, not recomputed
    assert len(rows) == 4


def read_rows(table: Path):
    if not table.exists():
        return []
    with table.open(newline="") as f:
        return list(csv.DictReader(f))


def test_motor_sizing_finds_the_smallest_scale(study_file):
    folder = study_file.parent
    data = config.load_toml(folder / "case.toml")
    result = size_motors(data, folder, target_mass=3.0)
    assert 0.9 < result["scale"] < 1.1  # gravity alone needs 19.6 of the 20 N m
    for factor, feasible in ((1.0, True), (0.99, False)):
        d = copy.deepcopy(data)
        d["robot"]["motors"] = {"shoulder": [20.0 * result["scale"] * factor, 1e6]}
        assert run(config.build(d, folder).case, 3.0).feasible is feasible


def test_a_resized_case_is_the_case_file_with_the_scaled_motors(study_file):
    """What each sizing run simulates (the case's motors scaled in place, the motion kept) is
    what the case file with the scaled motor table builds."""
    from dlcc_pin.analyses.sizing import resized

    folder = study_file.parent
    data = config.load_toml(folder / "case.toml")
    case = config.build(data, folder).case
    scaled = resized(case, ["shoulder"], 1.37)
    d = copy.deepcopy(data)
    d["robot"]["motors"] = {"shoulder": case.robot.motors.specs[0].scaled(1.37).as_dict()}
    rebuilt = config.build(d, folder).case
    assert scaled.robot.motors.as_dict() == rebuilt.robot.motors.as_dict()
    assert np.allclose(scaled.weights()[1], rebuilt.weights()[1])
    assert scaled.desired is case.desired  # nothing solved again
    a, b = run(scaled, 3.5), run(rebuilt, 3.5)
    assert a.check.margin == pytest.approx(b.check.margin, abs=1e-12)


def test_bad_axes_are_named(study_file):
    study_file.write_text(STUDY.replace('"motors.scale"', '"controller.gain"'))
    with pytest.raises(DlccError, match="unknown axis 'controller.gain'"):
        read_study(study_file)
    study_file.write_text(STUDY.replace('"motors.scale"', '"task.offset_x"'))
    with pytest.raises(DlccError, match="Cartesian task"):
        read_study(study_file)


def test_study_command_writes_table_and_figures(study_file, tmp_path, capsys):
    from dlcc_pin.cli import main

    assert main(["study", str(study_file), "--out", str(tmp_path / "out"), "--workers", "1"]) == 0
    folder = tmp_path / "out" / "grid"
    assert len(read_rows(folder / "results.csv")) == 4
    assert sorted(p.name for p in (folder / "figures").glob("*.png")) == [
        "dlcc_vs_constraints_delta.png", "dlcc_vs_motors_scale.png"]
    assert "4 cases" in capsys.readouterr().out
