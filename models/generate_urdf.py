"""Write models/urdf/sixr.urdf and models/urdf/mobile_2link.urdf from models/robots.toml.

Usage: python models/generate_urdf.py [--check]

With --check nothing is written: the script exits 1 when a committed URDF differs from what the
parameters give. Every number comes from robots.toml; the derivations are in urdf/README.md.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

import numpy as np

HERE = Path(__file__).resolve().parent


@dataclass
class Body:
    """Rigid body: mass (kg), centre of mass (m) and inertia about the centre of mass (kg m^2)."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    def __add__(self, other: Body) -> Body:
        mass = self.mass + other.mass
        com = (self.mass * self.com + other.mass * other.com) / mass
        inertia = sum(b.inertia + _parallel_axis(b.mass, b.com - com) for b in (self, other))
        return Body(mass, com, inertia)


def _parallel_axis(mass: float, offset: np.ndarray) -> np.ndarray:
    return mass * (offset @ offset * np.eye(3) - np.outer(offset, offset))


def cylinder(mass: float, start, end, r_out: float, r_in: float = 0.0) -> Body:
    """A solid (r_in = 0) or hollow cylinder between two points (m)."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    axis = end - start
    length = float(np.linalg.norm(axis))
    u = axis / length
    r2 = r_out**2 + r_in**2
    axial, transverse = mass * r2 / 2, mass * (3 * r2 + length**2) / 12
    inertia = transverse * (np.eye(3) - np.outer(u, u)) + axial * np.outer(u, u)
    return Body(mass, (start + end) / 2, inertia)


def disc_on_axis(mass: float, centre, axis, radius: float) -> Body:
    """A short solid cylinder (length = radius) centred on a point, along an axis."""
    centre, axis = np.asarray(centre, float), np.asarray(axis, float)
    half = axis / np.linalg.norm(axis) * radius / 2
    return cylinder(mass, centre - half, centre + half, radius)


def tube(start, end, section, density: float) -> Body:
    r_out, wall = section
    r_in = r_out - wall
    length = float(np.linalg.norm(np.subtract(end, start)))
    mass = density * math.pi * (r_out**2 - r_in**2) * length
    return cylinder(mass, start, end, r_out, r_in)


# ----------------------------------------------------------------------------------------- URDF text


def _fmt(values) -> str:
    return " ".join(f"{float(v):.10g}" for v in values)


def inertial_xml(body: Body) -> str:
    i = body.inertia
    return (
        f'    <inertial>\n      <origin xyz="{_fmt(body.com)}" rpy="0 0 0"/>\n'
        f'      <mass value="{body.mass:.10g}"/>\n'
        f'      <inertia ixx="{i[0, 0]:.10g}" ixy="{i[0, 1]:.10g}" ixz="{i[0, 2]:.10g}" '
        f'iyy="{i[1, 1]:.10g}" iyz="{i[1, 2]:.10g}" izz="{i[2, 2]:.10g}"/>\n    </inertial>\n'
    )


def link_xml(name: str, body: Body | None = None) -> str:
    if body is None:
        return f'  <link name="{name}"/>\n'
    return f'  <link name="{name}">\n{inertial_xml(body)}  </link>\n'


def joint_xml(name, kind, parent, child, xyz=(0, 0, 0), rpy=(0, 0, 0), axis=None, limit=None) -> str:
    text = f'  <joint name="{name}" type="{kind}">\n'
    text += f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
    text += f'    <origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>\n'
    if axis is not None:
        text += f'    <axis xyz="{_fmt(axis)}"/>\n'
    if limit is not None:
        lower, upper, effort, velocity = limit
        text += (
            f'    <limit lower="{lower:.10g}" upper="{upper:.10g}" '
            f'effort="{effort:.10g}" velocity="{velocity:.10g}"/>\n'
        )
    return text + "  </joint>\n"


def robot_xml(name: str, comment: str, parts: list[str]) -> str:
    head = f'<?xml version="1.0"?>\n<!-- {comment} -->\n<robot name="{name}">\n'
    return head + "".join(parts) + "</robot>\n"


# ----------------------------------------------------------------------------------------------- 6R


def actuator_mass(stall_torque: float, p: dict) -> float:
    return max(stall_torque / p["actuator_torque_density"], p["actuator_min_mass"])


def sixr_bodies(p: dict) -> list[Body]:
    """Bodies of links 1..6, each in its own frame (the DH frame i-1 turned by theta_i).

    Link i carries its tubes along d_i (z) then a_i (x), and the actuator of joint i+1, centred on
    that joint's axis at (a_i, 0, d_i). Link 6 carries the gripper.
    """
    a = np.array(p["a_mm"]) / 1000
    d = np.array(p["d_mm"]) / 1000
    alpha = np.radians(p["alpha_deg"])
    bodies = []
    for i in range(6):
        section = p["tube_arm"] if i < 3 else p["tube_wrist"]
        corner, tip = np.array([0, 0, d[i]]), np.array([a[i], 0, d[i]])
        parts = []
        if d[i] > 0:
            parts.append(tube([0, 0, 0], corner, section, p["density"]))
        if a[i] > 0:
            parts.append(tube(corner, tip, section, p["density"]))
        if i < 5:
            next_axis = [0, -math.sin(alpha[i]), math.cos(alpha[i])]
            mass = actuator_mass(p["stall_torque"][i + 1], p)
            parts.append(disc_on_axis(mass, tip, next_axis, p["actuator_radius"]))
        else:
            centre = [0, 0, p["gripper_com"]]
            parts.append(disc_on_axis(p["gripper_mass"], centre, [0, 0, 1], p["gripper_radius"]))
        body = parts[0]
        for part in parts[1:]:
            body = body + part
        bodies.append(body)
    return bodies


def sixr_urdf(p: dict) -> str:
    a = np.array(p["a_mm"]) / 1000
    d = np.array(p["d_mm"]) / 1000
    alpha = np.radians(p["alpha_deg"])
    span = math.radians(p["joint_range_deg"])
    parts = [link_xml("base_link")]
    parent, xyz, rpy = "base_link", (0, 0, 0), (0, 0, 0)
    for i, body in enumerate(sixr_bodies(p)):
        child = f"link{i + 1}"
        limit = (-span, span, p["stall_torque"][i], p["no_load_speed"][i])
        parts.append(link_xml(child, body))
        parts.append(joint_xml(f"joint{i + 1}", "revolute", parent, child, xyz, rpy, (0, 0, 1), limit))
        parent, xyz, rpy = child, (a[i], 0, d[i]), (alpha[i], 0, 0)
    parts.append(link_xml("ee"))
    parts.append(joint_xml("ee_fixed", "fixed", parent, "ee", xyz, rpy))
    note = (
        "Generated by models/generate_urdf.py from models/robots.toml. Standard DH (paper Table 2); "
        "limit effort/velocity = stall torque / no-load speed (Table 3). Masses: see urdf/README.md."
    )
    return robot_xml("sixr", note, parts)


# ------------------------------------------------------------------------------------------- mobile


def arm_link_body(p: dict, i: int) -> Body:
    mass, length, com = p["link_mass"][i], p["link_length"][i], p["link_com"][i]
    izz = p["link_inertia_zz"][i] - (mass * com**2 if p["link_inertia_about_joint"][i] else 0.0)
    radial = mass * p["link_radius"] ** 2 / 2
    inertia = np.diag([radial, izz, izz])
    if izz <= 0 or length <= 0:
        raise ValueError(f"arm link {i + 1}: inertia about its centre would be {izz} kg m^2")
    return Body(mass, np.array([com, 0.0, 0.0]), inertia)


def base_body(p: dict) -> Body:
    lx, ly, lz = p["base_box"]
    m = p["base_mass"]
    inertia = np.diag([m * (ly**2 + lz**2) / 12, m * (lx**2 + lz**2) / 12, p["base_inertia_zz"]])
    return Body(m, np.array(p["base_com"], float), inertia)


def mobile_urdf(p: dict) -> str:
    r, b, L0 = p["wheel_radius"], p["b"], p["L0"]
    span = math.radians(p["joint_range_deg"])
    wheel = Body(p["wheel_mass"], np.zeros(3), np.diag(p["wheel_inertia"]))
    reach, heading = p["base_range"], p["heading_range"]
    parts = [link_xml("world"), link_xml("base_x"), link_xml("base_y")]
    parts.append(joint_xml("x_f", "prismatic", "world", "base_x", axis=(1, 0, 0),
                           limit=(-reach, reach, 0, 0)))
    parts.append(joint_xml("y_f", "prismatic", "base_x", "base_y", axis=(0, 1, 0),
                           limit=(-reach, reach, 0, 0)))
    parts.append(link_xml("base", base_body(p)))
    parts.append(joint_xml("theta_0", "revolute", "base_y", "base", axis=(0, 0, 1),
                           limit=(-heading, heading, 0, 0)))
    for side, y in (("left", b), ("right", -b)):
        parts.append(link_xml(f"wheel_{side}", wheel))
        parts.append(joint_xml(f"wheel_{side}_fixed", "fixed", "base", f"wheel_{side}", (-L0, y, r)))
        parts.append(link_xml(f"wheel_{side}_contact"))
        parts.append(joint_xml(f"wheel_{side}_contact_fixed", "fixed", f"wheel_{side}",
                               f"wheel_{side}_contact", (0, 0, -r)))
    parts.append(link_xml("castor_contact"))
    parts.append(joint_xml("castor_fixed", "fixed", "base", "castor_contact", (*p["castor"], 0)))
    parts.append(link_xml("axle_midpoint"))
    parts.append(joint_xml("axle_midpoint_fixed", "fixed", "base", "axle_midpoint", (-L0, 0, 0)))
    parent, xyz = "base", (0, 0, p["arm_height"])
    for i in range(2):
        child = f"link{i + 1}"
        limit = (-span, span, p["stall_torque"][i], p["no_load_speed"][i])
        parts.append(link_xml(child, arm_link_body(p, i)))
        parts.append(joint_xml(f"theta_{i + 1}", "revolute", parent, child, xyz, axis=(0, 0, 1),
                               limit=limit))
        parent, xyz = child, (p["link_length"][i], 0, 0)
    parts.append(link_xml("ee"))
    parts.append(joint_xml("ee_fixed", "fixed", parent, "ee", xyz))
    note = (
        "Generated by models/generate_urdf.py from models/robots.toml. q = [x_f, y_f, theta_0, "
        "theta_1, theta_2] (paper eq. 28); F is the base frame origin, on the floor; the driving "
        "axle is L0 behind F. Assumed values: see urdf/README.md."
    )
    return robot_xml("mobile_2link", note, parts)


def generate(params_file: Path = HERE / "robots.toml") -> dict[str, str]:
    """URDF text of each robot, by file name."""
    params = tomllib.loads(params_file.read_text())
    return {"sixr.urdf": sixr_urdf(params["sixr"]), "mobile_2link.urdf": mobile_urdf(params["mobile"])}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare, write nothing")
    args = parser.parse_args(argv)
    stale = []
    for name, text in generate().items():
        path = HERE / "urdf" / name
        if args.check:
            if not path.exists() or path.read_text() != text:
                stale.append(name)
        else:
            path.write_text(text)
            print(f"wrote {path}")
    if stale:
        print(f"out of date: {', '.join(stale)}; run python models/generate_urdf.py", file=sys.stderr)
    return 1 if stale else 0


if __name__ == "__main__":
    sys.exit(main())
