"""The paper's two cases end to end at test-sized settings: DLCC boundary and every figure."""

import json

import matplotlib.image as mpimg
import numpy as np
import pytest

from dlcc_pin import paper
from dlcc_pin.cli import main
from dlcc_pin.dlcc import run

SETTINGS = {"sixr": (1e-3, 1e-3), "mobile": (2e-3, 2e-3)}  # (dt, control period)
FIGURES = {"sixr": 12, "mobile": 6}


@pytest.fixture(scope="module", params=["sixr", "mobile"])
def reproduced(request, tmp_path_factory):
    name = request.param
    out = tmp_path_factory.mktemp("paper")
    dt, period = SETTINGS[name]
    summary = paper.reproduce_all([name], out, ("exact",), dt=dt, control_period=period,
                                  tol=0.05)[name]
    return name, out / name, summary


def test_dlcc_is_a_boundary(reproduced):
    name, folder, summary = reproduced
    r = summary["results"]["exact"]
    assert r["dlcc_kg"] > 0 and r["simulations"] <= 8
    assert min(r["margins_at_dlcc"].values()) >= 0
    dt, period = SETTINGS[name]
    case = paper.case(name, dt, period)
    above = run(case, r["dlcc_kg"] + r["tol_kg"])
    assert not above.feasible
    assert r["dlcc_kg"] <= r["bounds"]["torque"]["mass"] + r["tol_kg"] or r["binding"][
        "constraint"] != "torque"


def test_every_figure_is_written_and_not_blank(reproduced):
    name, folder, summary = reproduced
    files = sorted((folder / "figures").glob("*.png"))
    assert len(files) == FIGURES[name] == len(summary["figures"])
    for f in files:
        image = mpimg.imread(f)
        assert image.shape[0] > 200 and np.std(image[..., :3]) > 0.05, f.name


def test_summary_and_records(reproduced):
    name, folder, summary = reproduced
    saved = json.loads((folder / "summary.json").read_text())
    assert saved["paper"]["dlcc_kg"] == {"sixr": 1.0, "mobile": 6.1}[name]
    assert (folder / "exact" / "run.npz").exists() and (folder / "exact" / "dlcc.json").exists()
    record = json.loads((folder / "exact" / "dlcc.json").read_text())
    assert record["provenance"]["urdf_sha256"]
    if name == "mobile":
        assert saved["results"]["exact"]["smallest_zmp_margin_m"] >= 0


def test_cli_refuses_to_overwrite(tmp_path, capsys):
    (tmp_path / "sixr").mkdir()
    assert main(["paper", "sixr", "--out", str(tmp_path)]) == 3
    assert "--force" in capsys.readouterr().err
