"""The datasheet catalogue: makers' ratings, torques and speeds, every value with its source.

The data is ``datasheets.toml`` beside this module (its header says the layout and units). A robot
is looked up by its catalogue key or by an example-robot-data name (``ur5``, ``panda``, ...);
:meth:`RobotSheet.load` builds it as the catalogue says (payload frame, locked fingers).
"""

from __future__ import annotations

import importlib.resources
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache

from ..errors import DlccError
from .motors import MotorSpec
from .robot import Robot, load_robot

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

PAYLOAD_CEILING = 1000.0  # kg: a catalogued rating above this is a unit slip
REACH_CEILING = 10.0  # m
TORQUE_CEILING = 1e4  # N m
SPEED_CEILING = 50.0  # rad/s
VOLTAGE_CEILING = 1000.0  # V


class DatasheetError(DlccError):
    """A robot or servo the catalogue does not have, or a catalogue entry that is malformed."""


@dataclass(frozen=True)
class Fact:
    """One datasheet value and where it comes from.

    Attributes:
        value: a number, a per-joint tuple of numbers, or a short label.
        source: the document or URL, and the section or page.
        voltage: V, the supply a servo figure is given at (None: not stated).
    """

    value: float | tuple[float, ...] | str
    source: str
    voltage: float | None = None


@dataclass(frozen=True)
class Rating:
    """A further rated payload a maker gives under a stated condition (kg)."""

    kg: float
    condition: str
    source: str


@dataclass(frozen=True)
class RobotSheet:
    """A catalogued robot: what the maker publishes and how this package loads it.

    Attributes:
        key: the catalogue name.
        example_robot_data: example-robot-data names that load it (empty: none does).
        payload_frame: that model's frame carrying the payload; locked_joints: made fixed.
        joints: controlled joints, the order of every per-joint fact.
        rated_payload_kg, reach_m, rating, peak_torque_nm, continuous_torque_nm,
        speed_limit_rad_s: :class:`Fact` s, or None where no source gives one.
        other_ratings: further ratings under other conditions.
    """

    key: str
    maker: str
    model: str
    example_robot_data: tuple[str, ...] = ()
    payload_frame: str | None = None
    locked_joints: Mapping[str, float] = field(default_factory=dict)
    joints: tuple[str, ...] = ()
    rated_payload_kg: Fact | None = None
    reach_m: Fact | None = None
    rating: Fact | None = None
    peak_torque_nm: Fact | None = None
    continuous_torque_nm: Fact | None = None
    speed_limit_rad_s: Fact | None = None
    other_ratings: tuple[Rating, ...] = ()

    def facts(self) -> dict[str, Fact]:
        """The sourced values it has, by field name."""
        return {name: fact for name in ROBOT_FACTS if (fact := getattr(self, name)) is not None}

    def per_joint(self, name: str) -> dict[str, float]:
        """A per-joint fact (``peak_torque_nm``, ...) as ``{joint: value}`` ({} if none)."""
        fact = getattr(self, name)
        return {} if fact is None else dict(zip(self.joints, fact.value))

    def motors(self) -> dict[str, MotorSpec]:
        """Box motors from the catalogue: peak torque as effort, speed limit as velocity,
        continuous torque as rated_torque; what it does not give stays the robot file's."""
        fields = {"effort": "peak_torque_nm", "velocity": "speed_limit_rad_s",
                  "rated_torque": "continuous_torque_nm"}
        given = {spec: self.per_joint(name) for spec, name in fields.items()}
        return {joint: MotorSpec("box", **{spec: values[joint] for spec, values in given.items()
                                           if joint in values})
                for joint in self.joints}

    def load(self, **kwargs) -> Robot:
        """The robot from its first example-robot-data name, with the catalogue's payload frame
        and locked joints (``kwargs``: more :func:`robot.load_robot` arguments)."""
        if not self.example_robot_data:
            raise DatasheetError(f"'{self.key}' ({self.model}) has no example-robot-data model; "
                                 "load its URDF with load_robot and give its payload frame")
        return load_robot(self.example_robot_data[0], payload_frame=self.payload_frame,
                          locked_joints=dict(self.locked_joints) or None, **kwargs)


@dataclass(frozen=True)
class ServoSheet:
    """A catalogued servo: stall torque and no-load speed at a stated voltage, continuous torque
    where published (:class:`Fact` s, None where no source gives one)."""

    key: str
    maker: str
    model: str
    stall_torque_nm: Fact | None = None
    no_load_speed_rad_s: Fact | None = None
    continuous_torque_nm: Fact | None = None

    def facts(self) -> dict[str, Fact]:
        return {name: fact for name in SERVO_FACTS if (fact := getattr(self, name)) is not None}


# field: (lowest, highest) a value may take; per-joint fields also match the joints
ROBOT_FACTS = {"rated_payload_kg": (0.0, PAYLOAD_CEILING), "reach_m": (0.0, REACH_CEILING),
               "rating": None, "peak_torque_nm": (0.0, TORQUE_CEILING),
               "continuous_torque_nm": (0.0, TORQUE_CEILING),
               "speed_limit_rad_s": (0.0, SPEED_CEILING)}
PER_JOINT = ("peak_torque_nm", "continuous_torque_nm", "speed_limit_rad_s")
SERVO_FACTS = {"stall_torque_nm": (0.0, TORQUE_CEILING),
               "no_load_speed_rad_s": (0.0, SPEED_CEILING),
               "continuous_torque_nm": (0.0, TORQUE_CEILING)}
LOADING = ("maker", "model", "example_robot_data", "payload_frame", "locked_joints", "joints",
           "other_ratings")


@dataclass(frozen=True)
class Catalogue:
    """Every catalogued robot and servo, by key."""

    robots: Mapping[str, RobotSheet]
    servos: Mapping[str, ServoSheet]

    def robot(self, name: str) -> RobotSheet:
        """The robot with catalogue key or example-robot-data name ``name``."""
        found = self.robots.get(name) or next(
            (r for r in self.robots.values() if name in r.example_robot_data), None)
        if found is None:
            raise DatasheetError(f"no datasheet for robot '{name}'; the catalogue has "
                                 f"{', '.join(self.names())}")
        return found

    def servo(self, name: str) -> ServoSheet:
        if name not in self.servos:
            raise DatasheetError(f"no datasheet for servo '{name}'; the catalogue has "
                                 f"{', '.join(sorted(self.servos))}")
        return self.servos[name]

    def names(self) -> list[str]:
        """Robot keys and example-robot-data names, sorted."""
        return sorted({*self.robots, *(n for r in self.robots.values()
                                       for n in r.example_robot_data)})


def _fact(where: str, raw, limits) -> Fact:
    """A :class:`Fact` from its table ``{value, source[, voltage_v]}``, checked."""
    if not isinstance(raw, dict) or set(raw) - {"value", "source", "voltage_v"} or not {
            "value", "source"} <= set(raw):
        raise DatasheetError(f"{where}: give a table {{ value = ..., source = \"...\" }} "
                             f"(optional voltage_v), got {raw!r}")
    source, value = raw["source"], raw["value"]
    if not isinstance(source, str) or not source.strip():
        raise DatasheetError(f"{where}: the source is empty; every value needs its document "
                             "or URL and section")
    if limits is None:
        if not isinstance(value, str) or not value.strip():
            raise DatasheetError(f"{where}: give a short label (text), got {value!r}")
        return Fact(value, source)
    numbers = value if isinstance(value, list) else [value]
    low, high = limits
    for x in numbers:
        if isinstance(x, bool) or not isinstance(x, int | float) or not (
                math.isfinite(x) and low < x < high):
            raise DatasheetError(f"{where}: {x!r} is not a number in ({low:g}, {high:g}); "
                                 "check the unit the key names")
    voltage = raw.get("voltage_v")
    if voltage is not None and (isinstance(voltage, bool) or not isinstance(voltage, int | float)
                                or not 0 < voltage < VOLTAGE_CEILING):
        raise DatasheetError(f"{where}: voltage_v must be volts in (0, {VOLTAGE_CEILING:g})")
    number = tuple(map(float, value)) if isinstance(value, list) else float(value)
    return Fact(number, source, None if voltage is None else float(voltage))


def _robot(key: str, raw: dict) -> RobotSheet:
    where = f"datasheets.toml [robot.{key}]"
    unknown = sorted(set(raw) - set(ROBOT_FACTS) - set(LOADING))
    if unknown or not {"maker", "model"} <= set(raw):
        raise DatasheetError(f"{where}: needs maker and model; unknown keys {unknown}; keys are "
                             f"{', '.join((*LOADING, *ROBOT_FACTS))}")
    facts = {name: _fact(f"{where} {name}", raw[name], limits)
             for name, limits in ROBOT_FACTS.items() if name in raw}
    joints = _names(where, raw, "joints")
    for name in PER_JOINT:
        if name in facts and len(facts[name].value) != len(joints):
            raise DatasheetError(f"{where} {name}: {len(facts[name].value)} values for "
                                 f"{len(joints)} joints ({', '.join(joints) or 'none listed'})")
    peak, rated = facts.get("peak_torque_nm"), facts.get("continuous_torque_nm")
    if peak is not None and rated is not None and any(
            c > p for c, p in zip(rated.value, peak.value)):
        raise DatasheetError(f"{where} continuous_torque_nm {list(rated.value)} is above "
                             f"peak_torque_nm {list(peak.value)} on a joint; no drive holds more "
                             "than its peak: check the datasheet's columns")
    others = tuple(Rating(float(r["kg"]), r["condition"], r["source"])
                   for r in raw.get("other_ratings", ()))
    return RobotSheet(key, raw["maker"], raw["model"], _names(where, raw, "example_robot_data"),
                      raw.get("payload_frame"), dict(raw.get("locked_joints", {})), joints,
                      other_ratings=others, **facts)


def _names(where: str, raw: dict, key: str) -> tuple[str, ...]:
    """``raw[key]``: a list of distinct names (strings), or a DatasheetError."""
    names = raw.get(key, [])
    if not isinstance(names, list) or not all(isinstance(n, str) and n for n in names):
        raise DatasheetError(f"{where} {key} must be a list of names (strings), got {names!r}")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise DatasheetError(f"{where} {key}: {twice[0]!r} is listed twice")
    return tuple(names)


def _servo(key: str, raw: dict) -> ServoSheet:
    where = f"datasheets.toml [servo.{key}]"
    unknown = sorted(set(raw) - set(SERVO_FACTS) - {"maker", "model"})
    if unknown or not {"maker", "model"} <= set(raw):
        raise DatasheetError(f"{where}: needs maker and model; unknown keys {unknown}")
    return ServoSheet(key, raw["maker"], raw["model"],
                      **{name: _fact(f"{where} {name}", raw[name], limits)
                         for name, limits in SERVO_FACTS.items() if name in raw})


def parse(text: str) -> Catalogue:
    """A :class:`Catalogue` from the text of a datasheets file, checked."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise DatasheetError(f"datasheets.toml is not valid TOML: {exc}") from None
    except RecursionError:
        raise DatasheetError("datasheets.toml nests deeper than TOML's reader follows; it is "
                             "damaged: reinstall dlcc_pin") from None
    if data.get("schema") != 1:
        raise DatasheetError("datasheets.toml: schema = 1 expected")
    return Catalogue({k: _robot(k, v) for k, v in data.get("robot", {}).items()},
                     {k: _servo(k, v) for k, v in data.get("servo", {}).items()})


@cache
def catalogue() -> Catalogue:
    """The catalogue shipped with the package."""
    text = importlib.resources.files("dlcc_pin.model").joinpath("datasheets.toml").read_text(
        encoding="utf-8")
    return parse(text)


def datasheet(name: str) -> RobotSheet:
    """The catalogued robot called ``name`` (catalogue key or example-robot-data name)."""
    return catalogue().robot(name)


def recognized(source, key: str | None = None) -> RobotSheet | None:
    """The catalogued robot a robot file is: the one ``key`` names (``--datasheet``; said when
    ``source`` is by name another one), else the one whose example-robot-data names include
    ``source`` (None: not catalogued)."""
    named = next((r for r in catalogue().robots.values() if str(source) in r.example_robot_data),
                 None)
    if key is None:
        return named
    if key not in catalogue().names():
        raise DatasheetError(f"`datasheet` {key!r} is not in the catalogue; it has "
                             f"{', '.join(catalogue().names())}")
    if named is not None and named.key != key:
        warnings.warn(f"{source} is the catalogue's {named.key} ({named.maker} {named.model}); "
                      f"the datasheet given, {key}, is used", stacklevel=2)
    return datasheet(key)


def fitted(sheet: RobotSheet, joints) -> RobotSheet:
    """``sheet``, when every joint it gives values for is one of ``joints`` (the robot's moving
    joints); a DatasheetError listing the robot's joints when not."""
    other = [j for j in sheet.joints if j not in joints]
    if other:
        raise DatasheetError(f"`datasheet` {sheet.key} ({sheet.maker} {sheet.model}) is for "
                             f"joints {', '.join(sheet.joints)}; this robot has no "
                             f"{', '.join(other)}: its joints are {', '.join(joints)}; give the "
                             "datasheet of this robot, or none")
    return sheet
