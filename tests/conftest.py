"""Shared fixtures: the paper robots and their desired motions at test-sized steps."""

from dlcc_pin.threads import limit_blas

limit_blas()  # as dlcc does, before numpy loads (the imports below load it)

import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import matplotlib
import numpy as np
import pytest

from dlcc_pin.paper import cases
from dlcc_pin.task.trajectory import time_grid

matplotlib.use("Agg")


@pytest.hookimpl(tryfirst=True)  # before pytest-xdist's own, which reads the groups
def pytest_collection_modifyitems(items):
    """Tests run on ``-n auto`` workers (pyproject's addopts), each where a worker is free, but
    those of a module that share a module-scoped fixture on one worker, so that it is built
    once (the paper's two cases, the longest fixtures, apart)."""
    for item in items:
        defs = item._fixtureinfo.name2fixturedefs.values()
        if any(d[-1].scope == "module" for d in defs):
            case = getattr(item, "callspec", None) and item.callspec.params.get("reproduced")
            group = item.module.__name__ + (f"-{case}" if case else "")
            item.add_marker(pytest.mark.xdist_group(group))

ONE_LINK = """<?xml version="1.0"?>
<robot name="one_link">
  <link name="base"/>
  <link name="arm">
    <inertial><origin xyz="{lc} 0 0"/><mass value="{m}"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="{i}" iyz="0" izz="{i}"/></inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="arm"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="{stall}" velocity="{speed}"/>
  </joint>
  <link name="tip"/>
  <joint name="tip_fixed" type="fixed"><parent link="arm"/><child link="tip"/>
    <origin xyz="{L} 0 0"/></joint>
</robot>
"""


def one_link_urdf(m=2.0, L=0.5, stall=20.0, speed=1e6):
    lc = L / 2
    return ONE_LINK.format(m=m, L=L, lc=lc, i=m * L**2 / 12 + 1e-4, stall=stall, speed=speed)


def named_arm(folder: Path, joint: str = "", robot: str = "one_link",
              at: str = "arm.urdf") -> Path:
    """The one-link arm named ``robot``, with a joint ``joint`` beyond its tip without motor
    data (init locks it: its name is a key and a comment), written at ``folder/at``."""
    from xml.sax.saxutils import quoteattr

    text = one_link_urdf().replace('<robot name="one_link">', f"<robot name={quoteattr(robot)}>")
    if joint:
        text = text.replace('<link name="tip"/>', '<link name="tip"/><link name="flap_link">'
                            '<inertial><mass value="0.1"/><inertia ixx="1e-3" iyy="1e-3" '
                            'izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial></link><joint name='
                            f'{quoteattr(joint)} type="revolute"><parent link="tip"/><child '
                            'link="flap_link"/><axis xyz="0 1 0"/><limit lower="-1" upper="1"/>'
                            '</joint>')
    path = folder / at
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def one_link_case_toml(name="one_link", urdf="one_link.urdf", points="[[0.0], [-0.01]]",
                       durations="[1.0]", delta="0.02", dt="2e-3", period="2e-3", tol="0.05",
                       extra="") -> str:
    """A case file of the one-link arm (write one_link_urdf() at ``urdf`` beside it): a joint
    motion through ``points`` (rad); ``extra``: more TOML tables at the end."""
    return f"""
name = "{name}"
[robot]
urdf = "{urdf}"
payload_frame = "tip"
[task]
kind = "joint"
points = {points}
durations = {durations}
[constraints]
delta = {delta}
[simulation]
dt = {dt}
control_period = {period}
[search]
tol = {tol}
{extra}"""


ONE_LINK_CASE = one_link_case_toml()


@pytest.fixture(scope="module")
def one_link_lift():
    """The one-link arm lifting 0.5 rad in 1 s without feedforward: tracking-bound (its DLCC falls
    as R grows) above R x ~1.5, bound by the stall torque (about 2.1 kg, flat) below; its frame's
    orientation error is the joint error."""
    from dlcc_pin import Case, ControllerSpec, SimSettings, Task, desired_trajectory, load_robot
    from dlcc_pin.task.trajectory import waypoints

    robot = load_robot(one_link_urdf(2.0, 0.5, 20.0), payload_frame="tip")
    desired = desired_trajectory(robot, Task(waypoints([[0.0], [-0.5]], [1.0]), joint_space=True),
                                 time_grid(1.0, 5e-3))
    return Case(robot, desired, 0.01, ControllerSpec(kind="exact", feedforward="none"),
                SimSettings(5e-3, 5e-3), name="one_link")


@pytest.fixture(scope="session")
def sixr():
    return cases.sixr_robot()


@pytest.fixture(scope="session")
def mobile():
    return cases.mobile_robot()


@pytest.fixture(scope="session")
def sixr_desired_2ms(sixr):
    return cases.sixr_desired(sixr, 2e-3)


@pytest.fixture(scope="session")
def sixr_desired_1ms(sixr):
    return cases.sixr_desired(sixr, 1e-3)


@pytest.fixture(scope="session")
def mobile_desired_2ms(mobile):
    return cases.mobile_desired(mobile, 2e-3)


@pytest.fixture(scope="session")
def mobile_base_half_ms():
    """Base motion at dt/2 for dt = 1 ms."""
    return cases.mobile_base(time_grid(cases.MOBILE_DURATION, 5e-4))


@pytest.fixture
def rng():
    return np.random.default_rng(11)


def need_chromium() -> str:
    """The headless browser that renders pages; CI must have one (see .ci/run)."""
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        if os.environ.get("CI"):
            pytest.fail("CI must install Chromium (see .ci/run)")
        pytest.skip("no Chromium on this machine")
    return browser


def browse(page, profile, *what, size="1280,900", timeout=30, tries=3) -> str:
    """Load ``page`` in headless Chromium with ``what`` (``--dump-dom``, ``--screenshot=F``);
    its stdout. A browser that hangs (it sometimes does on a loaded machine, before the page's
    scripts run; a page loads in under 10 s even there) is killed with its child processes
    and started again with a fresh profile."""
    for attempt in range(tries):
        flags = [need_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking", "--disable-sync",
                 "--disable-component-update", f"--user-data-dir={profile}-{attempt}",
                 f"--window-size={size}", "--virtual-time-budget=6000", *what, page.as_uri()]
        process = subprocess.Popen(flags, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                   text=True, start_new_session=True)
        try:
            out, err = process.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
            time.sleep(1)
            continue
        assert process.returncode == 0, err[-2000:]
        return out
    pytest.fail(f"Chromium hung {tries} times ({timeout} s each) on {page}")
