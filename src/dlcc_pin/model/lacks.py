"""What a robot description lacks for a DLCC, named as such: links without ``<inertial>``,
inertias that look like placeholders, joints without motor data (``effort="0"`` or
``velocity="0"`` means not given: no drive has zero torque or speed).

``dlcc info`` says it (:func:`model.survey.describe`); ``dlcc init`` writes a case with a table
to fill in for each (:func:`lacks` is what it reads).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

from .frames import tree_frames
from .urdf import INERTIA_KEYS

SAME_AT_LEAST = 3  # links sharing one mass and tensor that make it a placeholder


@dataclass(frozen=True)
class Lacks:
    """Names of what a URDF lacks (each tuple in file order).

    ``no_inertial``: the child links of moving joints without ``<inertial>`` (or with zero
    mass), when no link fixed to them has one either (a ``tool0`` frame needs none), and they
    have a shape (``<visual>`` or ``<collision>``) or the joint moves no mass at all (the
    virtual links of a planar base need none); ``zero_mass``: those of them whose own
    ``<inertial>`` is there with a mass of 0 (or none);
    ``zero_inertia``: links with a mass and an all-zero inertia tensor (a point mass);
    ``same_inertia``: every link with an ``<inertial>``, when all SAME_AT_LEAST or more of them
    share one mass and tensor (placeholders); ``no_effort`` / ``no_velocity``: moving joints
    (not a ``<mimic>``) whose ``<limit>`` has no effort / velocity above 0; ``moving_links``:
    the child links of moving joints.
    """

    no_inertial: tuple[str, ...] = ()
    zero_mass: tuple[str, ...] = ()
    zero_inertia: tuple[str, ...] = ()
    same_inertia: tuple[str, ...] = ()
    no_effort: tuple[str, ...] = ()
    no_velocity: tuple[str, ...] = ()
    moving_links: tuple[str, ...] = ()

    @property
    def no_motor(self) -> tuple[str, ...]:
        """The joints without effort or velocity."""
        return tuple(dict.fromkeys(self.no_effort + self.no_velocity))

    @property
    def no_tag(self) -> tuple[str, ...]:
        """The links of no_inertial without an <inertial> tag (not those of mass 0)."""
        return tuple(n for n in self.no_inertial if n not in self.zero_mass)

    @property
    def no_dynamics(self) -> bool:
        """No moving link has a mass: the description gives kinematics only."""
        return bool(self.moving_links) and set(self.no_inertial) >= set(self.moving_links)

    def __bool__(self) -> bool:
        return bool(self.no_inertial or self.zero_inertia or self.same_inertia or self.no_motor)

    def notes(self) -> list[str]:
        """One sentence for each thing lacking, naming the links or joints and the fix."""
        out = []
        if self.no_inertial:
            said = [f"no <inertial> (mass and inertia) on {_listed('link', self.no_tag)}"] * bool(
                self.no_tag) + [f"a mass of 0 in the <inertial> of "
                                f"{_listed('link', self.zero_mass)}"] * bool(self.zero_mass)
            out.append("; ".join(said)
                       + (": the URDF gives kinematics only, no dynamics" if self.no_dynamics
                          else "")
                       + "; a DLCC needs each link's <inertial> (mass in kg above 0, centre of "
                       "mass, inertia tensor in kg m^2: from the maker or the CAD model)")
        if self.same_inertia:
            out.append(f"every link has the same <inertial> ({_listed('link', self.same_inertia)})"
                       ": placeholders, not the robot's; a DLCC on them reflects the URDF's "
                       "numbers; give each link's <inertial> from the maker or the CAD model")
        if self.zero_inertia:
            out.append(f"an all-zero inertia tensor on {_listed('link', self.zero_inertia)} (a "
                       "point mass: no link is one); give its <inertia> from the CAD model")
        if self.no_motor:
            out.append(f"no motor data on {_listed('joint', self.no_motor)} (the URDF's "
                       "<limit effort= velocity=> is 0 or absent: not given, not zero); a case "
                       "needs [robot.motors.<joint>] for each, from the datasheet")
        return out


def _listed(kind: str, names: tuple[str, ...]) -> str:
    return f"{kind}{'s' if len(names) > 1 else ''} " + ", ".join(names)


def lacks(root: ET.Element) -> Lacks:
    """What the URDF's <robot> element ``root`` lacks for a DLCC (:class:`Lacks`)."""
    frames, parents, _ = tree_frames(root)
    links = {link.get("name"): link for link in root.findall("link")}
    values = {n: _inertial(link) for n, link in links.items()}
    given = {n: v for n, v in values.items() if v is not None and v[0] > 0}
    body: dict[int, list[str]] = {}  # each moving joint's links: its child and those fixed to it
    for name, parent in frames:
        if parent > 0 and name in links:
            body.setdefault(parent, []).append(name)
    carried = {k: sum(given[n][0] for n in group if n in given) for k, group in body.items()}
    for k in sorted(body, reverse=True):  # a joint's parent has a smaller number
        if parents[k] in carried:
            carried[parents[k]] += carried[k]
    moving = tuple(group[0] for group in body.values())
    no_inertial = tuple(group[0] for k, group in body.items()
                        if not any(n in given for n in group) and (
                            not carried[k] > 0 or any(_drawn(links[n]) for n in group)))
    zero = tuple(n for n, v in given.items() if not any(v[1:]))
    same = tuple(given) if len(given) >= SAME_AT_LEAST and len(set(given.values())) == 1 else ()
    joints = [j for j in root.findall("joint")
              if j.get("type") not in ("fixed", None) and j.find("mimic") is None]
    return Lacks(no_inertial=no_inertial,
                 zero_mass=tuple(n for n in no_inertial if values[n] is not None),
                 zero_inertia=() if same else zero, same_inertia=same,
                 no_effort=tuple(j.get("name") for j in joints if not _limit(j, "effort") > 0),
                 no_velocity=tuple(j.get("name") for j in joints if not _limit(j, "velocity") > 0),
                 moving_links=moving)


def _drawn(link: ET.Element) -> bool:
    """A link with a shape (a body, not a frame or a virtual link of a planar base)."""
    return link.find("visual") is not None or link.find("collision") is not None


def _inertial(link: ET.Element) -> tuple[float, ...] | None:
    """(mass, ixx, ixy, ixz, iyy, iyz, izz) of a link's <inertial>, or None."""
    inertial = link.find("inertial")
    if inertial is None:
        return None
    tag = inertial.find("inertia")
    return (_number(inertial.find("mass"), "value"),
            *(_number(tag, key) for key in INERTIA_KEYS))


def _limit(joint: ET.Element, key: str) -> float:
    return _number(joint.find("limit"), key)


def _number(tag: ET.Element | None, key: str) -> float:
    try:
        return float(tag.get(key, 0)) if tag is not None else 0.0
    except ValueError:
        return 0.0
