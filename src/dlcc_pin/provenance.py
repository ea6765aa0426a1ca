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


def finite(obj):
    """``obj`` with every non-finite float as the string "inf", "-inf" or "nan", so that the JSON
    it becomes is valid JSON (float() reads them back)."""
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return finite(obj.tolist())
    if isinstance(obj, float | np.floating) and not np.isfinite(obj):
        return str(float(obj))
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def dumps(obj) -> str:
    """Valid JSON of ``obj`` (numpy values converted, non-finite floats as strings)."""
    import json

    return json.dumps(finite(obj), indent=2, default=jsonable, allow_nan=False)


def script_json(obj, **options) -> str:
    """``json.dumps(obj, **options)`` safe inside an HTML ``<script>``: every ``<``, ``>`` and
    ``&`` written as a \\u escape (the same JSON), so no ``</script>`` or ``<!--`` in a joint or
    case name ends or stalls the script."""
    import json

    return json.dumps(obj, **options).replace("<", "\\u003c").replace(">", "\\u003e").replace(
        "&", "\\u0026")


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
