"""Round trips of the case files commands write (files/case_write.case_text: the cases optimize,
shortest and pareto write) through the case reader (files/case_read), property-based over names,
values, comments and paths: whatever is written, `dlcc run` reads back as it was given."""

import math
from pathlib import Path

import tomllib
from conftest import ONE_LINK_CASE, one_link_urdf
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from dlcc_pin.files import case_read
from dlcc_pin.files.case_write import case_text

# any text TOML can hold (hypothesis's text() leaves out lone surrogates, which no TOML holds)
NAMES = st.text(min_size=1, max_size=30)
NUMBERS = st.one_of(st.floats(allow_nan=False), st.integers(-2**63, 2**63 - 1), st.booleans())
VALUES = st.recursive(st.one_of(NUMBERS, st.text(max_size=20)),
                      lambda inner: st.lists(inner, max_size=4), max_leaves=10)
TABLES = st.dictionaries(NAMES, VALUES, max_size=5)
# a file name: anything but "/" and NUL, not "." or "..", any suffix or none
FILE_NAMES = st.text(st.characters(blacklist_characters="/\x00", blacklist_categories=("Cs",)),
                     min_size=1, max_size=40).filter(lambda n: n not in (".", "..")
                                                     and len(n.encode()) < 200)


def _written(tmp_path: Path, data: dict, head: str, folder: Path | None = None) -> tuple:
    text = case_text(data, folder or tmp_path, data.get("name", "case"), head)
    path = tmp_path / "written.toml"
    path.write_text(text, encoding="utf-8")
    return text, case_read.read_toml(path, "case file")


@settings(max_examples=200, deadline=None, suppress_health_check=[
    HealthCheck.function_scoped_fixture])
@given(name=NAMES, joints=TABLES, motors=st.dictionaries(NAMES, TABLES, max_size=3),
       task=TABLES, head=st.text(max_size=80))
def test_any_names_values_and_comment_read_back_as_written(tmp_path, name, joints, motors, task,
                                                           head):
    data = {"name": name, "robot": {"urdf": "<robot/>", "locked_joints": joints,
                                    "motors": motors}, "task": task}
    text, back = _written(tmp_path, data, head)
    assert back == data, text
    assert all(line.startswith("# ") for line in text.split("\n")[:len(head.splitlines())])


@settings(max_examples=50, deadline=None)
@given(value=st.floats(allow_nan=True, allow_infinity=True))
def test_every_float_reads_back_bit_for_bit(tmp_path_factory, value):
    tmp = tmp_path_factory.mktemp("f")
    back = _written(tmp, {"robot": {"urdf": "<robot/>"}, "task": {"x": value}}, "")[1]
    got = back["task"]["x"]
    assert (math.isnan(got) and math.isnan(value)) or (got == value and math.copysign(
        1, got) == math.copysign(1, value))


@settings(max_examples=25, deadline=None, suppress_health_check=[
    HealthCheck.function_scoped_fixture])
@given(robot_folder=FILE_NAMES, urdf_name=FILE_NAMES)
@example(robot_folder="<", urdf_name="0")  # found by hypothesis: "</0" was read as URDF text
@example(robot_folder="<robot>", urdf_name="arm.urdf")
def test_a_written_case_finds_its_urdf_whatever_its_name(tmp_path_factory, robot_folder,
                                                         urdf_name):
    """The case as given (its URDF relative to it, any file name, any suffix or none), written
    into another folder, reads and builds there: its URDF's path is absolute."""
    tmp = tmp_path_factory.mktemp("case")
    (tmp / robot_folder).mkdir()
    (tmp / robot_folder / urdf_name).write_text(one_link_urdf())
    given_data = tomllib.loads(ONE_LINK_CASE)
    given_data["robot"]["urdf"] = f"{robot_folder}/{urdf_name}"
    elsewhere = tmp / "results" / "deeper"
    elsewhere.mkdir(parents=True)
    text = case_text(given_data, tmp, "written", "written elsewhere")
    (elsewhere / "case.toml").write_text(text, encoding="utf-8")
    case = case_read.read(elsewhere / "case.toml").case
    assert Path(case.robot.source["path"]).resolve() == (tmp / robot_folder / urdf_name).resolve()
    assert tomllib.loads(text)["robot"]["urdf"] == str((tmp / robot_folder / urdf_name).resolve())


def test_a_shipped_model_name_and_a_urdf_string_are_kept_as_given(tmp_path):
    for urdf in ("ur5", "<robot name='x'/>"):
        back = _written(tmp_path, {"robot": {"urdf": urdf}}, "")[1]
        assert back["robot"]["urdf"] == urdf
