"""What produced a result: the robot file's hash, the payload, package versions; JSON helpers."""

from __future__ import annotations

import platform
from dataclasses import asdict

import numpy as np


def jsonable(obj):
    """json.dumps default for numpy arrays and scalars."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot store {type(obj).__name__} in JSON")


def versions() -> dict:
    """Versions of this package, its numerical dependencies and Python."""
    import pinocchio as pin
    import scipy

    from . import __version__

    return {"dlcc_pin": __version__, "pinocchio": pin.__version__, "numpy": np.__version__,
            "scipy": scipy.__version__, "python": platform.python_version()}


def provenance(robot) -> dict:
    """Robot name, URDF hash and path, payload, package versions."""
    return {
        "robot": robot.name,
        "urdf_sha256": robot.source["sha256"],
        "urdf_path": robot.source["path"],
        "payload": asdict(robot.payload) if robot.payload else None,
        "versions": versions(),
    }
