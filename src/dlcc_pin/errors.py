"""Typed errors. Each message says what is wrong and how to fix it.

Every error a user's input can cause derives from :class:`DlccError`; the ``dlcc`` command ends
those with exit code 2 (:class:`ResultExists`: 3) and one line, and lets anything else (a bug)
show its traceback.
"""

from __future__ import annotations

import reprlib

_BRIEF = reprlib.Repr()
_BRIEF.maxstring = _BRIEF.maxother = 60
_BRIEF.maxlist = _BRIEF.maxtuple = _BRIEF.maxdict = 6
_BRIEF.maxlevel = 3


def brief(value) -> str:
    """``repr(value)`` cut short for a one-line message (a 200000-element list shows as
    ``[[[...]]]``, a long string with ``...``)."""
    return _BRIEF.repr(value)


class DlccError(Exception):
    """Base class of every error this package raises on purpose."""


class RobotFileError(DlccError):
    """The robot description cannot be read (missing file, not XML, unknown name, bad number)."""


class FrameNotFound(DlccError):
    """A frame name that the model does not have (or one that cannot carry a payload)."""

    def __init__(self, name: str, frames: list[str], why: str = ""):
        self.name, self.frames = name, frames
        what = f"frame '{name}' {why}" if why else f"no frame '{name}' in the model"
        super().__init__(f"{what}; frames are: {', '.join(frames)}")


class JointNotFound(DlccError):
    """A joint name that the model does not have."""

    def __init__(self, name: str, joints: list[str]):
        self.name, self.joints = name, joints
        super().__init__(f"no joint '{name}' in the model; joints are: {', '.join(joints)}")


class InertiaError(DlccError):
    """A link that moves without mass, or an inertia that no rigid body can have."""


class JointLimitError(DlccError):
    """Position limits that are crossed, missing or not finite."""


class MotorDataError(DlccError):
    """Missing, zero or negative motor data (stall torque, no-load speed)."""


class PayloadError(DlccError):
    """A payload that no rigid body can be (negative or non-finite mass, bad centre of mass)."""


class UnsupportedJoint(DlccError):
    """A joint kind this toolkit does not handle (mimic, planar, floating)."""


class TaskError(DlccError):
    """A task that cannot be followed: out of reach, through a singularity, past a joint limit."""


class ControllerError(DlccError):
    """Bad weights or shapes, or a pair (A, B) that cannot be stabilized."""


class SampledLoopError(ControllerError):
    """A gain that the zero-order hold at the control period cannot hold (control/sampled.py)."""


class SimulationDiverged(DlccError):
    """The closed loop blew up (NaN or runaway speed)."""

    def __init__(self, time: float, reason: str):
        self.time, self.reason = time, reason
        super().__init__(f"simulation diverged at t = {time:.4f} s: {reason}")


class SearchError(DlccError):
    """Bad search settings (bracket, tolerance, delta)."""


class WorkTooLarge(DlccError):
    """A run whose arrays would not fit the memory budget."""


class CaseFileError(DlccError):
    """A case or study file that cannot be read or has wrong, missing or unknown keys."""


class OutputError(DlccError):
    """An output location that cannot be used: an unsafe name, a folder that is not writable."""


class ResultExists(OutputError):
    """The result folder exists; replacing it needs ``--force`` (and this tool's marker in it)."""


class ResultFolderError(DlccError):
    """A folder that is not a complete result written by this tool, or one from another version."""


class RecordError(ResultFolderError):
    """A file this tool wrote and reads back (a record, a marker, a run) that is damaged: too
    large, nested too deep, not JSON, or a value of the wrong type or range."""


class StudyError(DlccError):
    """A study table that does not match its study file (other axes or base case)."""
