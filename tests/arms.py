"""Two published arms written as URDFs for tests and benchmarks (neither ships with a package
installed here): the Puma 560 and a KUKA LBR iiwa 14-like 7-joint arm.

* Puma 560: standard DH and Corke's dynamic parameters (Robotics Toolbox, after Armstrong et al.
  1986), Corke's joint ranges. Published as it is, links 1 and 3 break the triangle inequality of
  a rigid body's inertia; ``consistent=True`` raises the smallest principal moment of each to the
  least value that meets it (link 1 turns about its y axis only, so its dynamics do not change;
  link 3's Ixx goes from 0.066 to 0.0735 kg m^2). ``envelope="dc"`` reads each joint's limit as
  the paper's DC line: stall torque = the published torque limit, no-load speed 8 rad/s.
* iiwa 14: the arm's published joint layout (0.36 / 0.42 / 0.40 / 0.126 m between the axes),
  joint ranges, torque and speed limits, and link masses and inertias of the order of the
  manufacturer's (the widely used open-source description's values); box motors.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

PUMA_DH = {"d": [0.6718, 0, 0.15005, 0.4318, 0, 0], "a": [0, 0.4318, 0.0203, 0, 0, 0],
           "alpha": [np.pi / 2, 0, -np.pi / 2, np.pi / 2, -np.pi / 2, 0]}
PUMA_MASS = [0, 17.4, 4.8, 0.82, 0.34, 0.09]
PUMA_COM = [[0, 0, 0], [-0.3638, 0.006, 0.2275], [-0.0203, -0.0141, 0.070], [0, 0.019, 0],
            [0, 0, 0], [0, 0, 0.032]]
PUMA_INERTIA = [[0, 0.35, 0], [0.13, 0.524, 0.539], [0.066, 0.086, 0.0125],
                [1.8e-3, 1.3e-3, 1.8e-3], [0.3e-3, 0.4e-3, 0.3e-3], [0.15e-3, 0.15e-3, 0.04e-3]]
PUMA_EFFORT = [97.6, 186.4, 89.4, 24.2, 20.1, 21.3]
PUMA_RANGE_DEG = [(-160, 160), (-45, 225), (-225, 45), (-110, 170), (-100, 100), (-266, 266)]


def consistent(moments) -> list[float]:
    """Principal moments raised (the smallest ones first) until each is at most the sum of the
    other two, as every rigid body's are."""
    m = [float(x) for x in moments]
    for i in range(3):
        others = sum(m) - m[i]
        if m[i] > others:
            j = min((k for k in range(3) if k != i), key=lambda k: m[k])
            m[j] += m[i] - others
    return m


def _link(name: str, mass: float, com, inertia: np.ndarray) -> str:
    return (f'<link name="{name}"><inertial><origin xyz="{" ".join(map(str, com))}"/>'
            f'<mass value="{mass}"/><inertia ixx="{inertia[0, 0]}" ixy="{inertia[0, 1]}" '
            f'ixz="{inertia[0, 2]}" iyy="{inertia[1, 1]}" iyz="{inertia[1, 2]}" '
            f'izz="{inertia[2, 2]}"/></inertial></link>')


def _joint(name: str, parent: str, child: str, pose: pin.SE3, lower: float, upper: float,
           effort: float, velocity: float) -> str:
    rpy = pin.rpy.matrixToRpy(pose.rotation)
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{" ".join(map(str, pose.translation))}" rpy="{" ".join(map(str, rpy))}"/>'
            f'<axis xyz="0 0 1"/><limit lower="{lower}" upper="{upper}" effort="{effort}" '
            f'velocity="{velocity}"/></joint>')


def puma560_urdf(consistent_inertia: bool = False, no_load_speed: float = 8.0) -> str:
    """The Puma 560 (module docstring); its tool frame ``flange`` sits on joint 6's frame."""
    parts = ['<robot name="puma560"><link name="base"/>']
    parent, origin = "base", np.eye(4)
    for i in range(6):
        lower, upper = np.radians(PUMA_RANGE_DEG[i])
        parts.append(_joint(f"j{i + 1}", parent, f"l{i + 1}", pin.SE3(origin), lower, upper,
                            PUMA_EFFORT[i], no_load_speed))
        after = pin.SE3(pin.rpy.rpyToMatrix(PUMA_DH["alpha"][i], 0, 0),
                        np.array([PUMA_DH["a"][i], 0, PUMA_DH["d"][i]]))
        moments = consistent(PUMA_INERTIA[i]) if consistent_inertia else PUMA_INERTIA[i]
        inertia = after.rotation @ np.diag(moments) @ after.rotation.T
        parts.append(_link(f"l{i + 1}", max(PUMA_MASS[i], 1e-6),
                           after.act(np.array(PUMA_COM[i], float)), inertia))
        parent, origin = f"l{i + 1}", after.homogeneous
    parts.append('<link name="flange"/><joint name="flange_fixed" type="fixed"><parent link="l6"/>'
                 '<child link="flange"/></joint></robot>')
    return "".join(parts)


# the iiwa 14: joint origins in the parent link (xyz, rpy), link masses, centres of mass and
# principal moments, joint ranges (deg), torque (N m) and speed (deg/s) limits
IIWA_JOINTS = [((0, 0, 0.1575), (0, 0, 0)), ((0, 0, 0.2025), (np.pi / 2, 0, np.pi)),
               ((0, 0.2045, 0), (np.pi / 2, 0, np.pi)), ((0, 0, 0.2155), (np.pi / 2, 0, 0)),
               ((0, 0.1845, 0), (-np.pi / 2, np.pi, 0)), ((0, 0, 0.2155), (np.pi / 2, 0, 0)),
               ((0, 0.081, 0), (-np.pi / 2, np.pi, 0))]
IIWA_LINKS = [(5.76, (0, -0.03, 0.12), (0.0333, 0.033, 0.0123)),
              (6.35, (0.0003, 0.059, 0.042), (0.0305, 0.0304, 0.011)),
              (3.5, (0, 0.03, 0.13), (0.025, 0.0238, 0.0076)),
              (3.5, (0, 0.067, 0.034), (0.017, 0.0164, 0.006)),
              (3.5, (0.0001, 0.021, 0.076), (0.01, 0.0087, 0.00449)),
              (1.8, (0, 0.0006, 0.0004), (0.0049, 0.0047, 0.0036)),
              (1.2, (0, 0, 0.02), (0.001, 0.001, 0.001))]
IIWA_RANGE_DEG = [170, 120, 170, 120, 170, 120, 175]
IIWA_EFFORT = [320, 320, 176, 176, 110, 40, 40]
IIWA_SPEED_DEG = [85, 85, 100, 75, 130, 135, 135]
IIWA_FLANGE = 0.045  # m from joint 7's link origin to the flange


def iiwa_urdf() -> str:
    """The iiwa 14-like arm (module docstring); its tool frame ``flange``."""
    parts = ['<robot name="iiwa14"><link name="base"/>']
    parent = "base"
    for i, ((xyz, rpy), (mass, com, moments)) in enumerate(zip(IIWA_JOINTS, IIWA_LINKS)):
        pose = pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz, float))
        limit = np.radians(IIWA_RANGE_DEG[i])
        parts.append(_joint(f"j{i + 1}", parent, f"l{i + 1}", pose, -limit, limit,
                            IIWA_EFFORT[i], np.radians(IIWA_SPEED_DEG[i])))
        parts.append(_link(f"l{i + 1}", mass, com, np.diag(moments)))
        parent = f"l{i + 1}"
    parts.append(f'<link name="flange"/><joint name="flange_fixed" type="fixed"><parent '
                 f'link="l7"/><child link="flange"/><origin xyz="0 0 {IIWA_FLANGE}"/></joint>'
                 "</robot>")
    return "".join(parts)


# Case files on them (``urdf``: the file written from the functions above, beside the case):
# a 1 s line with the orientation held and inverse-dynamics feedforward. The Puma carries the
# paper's Table 3 DC motors (its 6R arm's), the iiwa its box motors.
PUMA_LINE = """name = "puma_line"
[robot]
urdf = "{urdf}"
payload_frame = "flange"
[robot.motors]
j1 = [114.0, 1.32]
j2 = [98.0, 4.19]
j3 = [382.2, 0.73]
j4 = [19.0, 450.29]
j5 = [40.4, 9.01]
j6 = [40.4, 9.01]
[task]
kind = "line"
points = [[0.5, -0.1, 0.55], [0.5, 0.1, 0.35]]
duration = 1.0
orientation = "hold"
seed = [0.0, 0.785, -3.14, 0.0, 0.785, 0.0]
[controller]
feedforward = "inverse_dynamics"
[constraints]
delta = 0.01
[search]
tol = 0.05
"""
IIWA_LINE = """name = "iiwa_line"
[robot]
urdf = "{urdf}"
payload_frame = "flange"
[task]
kind = "line"
points = [[0.6, -0.1, 0.3], [0.55, 0.2, 0.6]]
duration = 1.0
orientation = "hold"
seed = [0.0, 0.6, 0.0, -1.4, 0.0, 0.9, 0.0]
[controller]
feedforward = "inverse_dynamics"
[constraints]
delta = 0.01
[search]
tol = 0.05
"""


def write_cases(folder) -> dict:
    """Both URDFs and their line cases in ``folder``: {case name: case file path}."""
    from pathlib import Path

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = {}
    for name, urdf, text in (("puma_line", puma560_urdf(consistent_inertia=True), PUMA_LINE),
                             ("iiwa_line", iiwa_urdf(), IIWA_LINE)):
        (folder / f"{name}.urdf").write_text(urdf)
        out[name] = folder / f"{name}.toml"
        out[name].write_text(text.format(urdf=f"{name}.urdf"))
    return out
