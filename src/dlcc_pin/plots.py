"""Matplotlib figures of a simulated run. Each function takes ``ax=`` (keyword-only, last) and
returns the axes.

Never calls ``plt.show()``: figures are saved by :func:`save` or by the caller. Text that comes
from a URDF (joint names) goes through :func:`label`, so a name with ``$`` or a leading ``_``
shows as written instead of breaking matplotlib's mathtext or vanishing from the legend.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pinocchio as pin

from .robot import Robot
from .simulate import SimResult


def label(text: str) -> str:
    """``text`` safe as a matplotlib label: ``$`` escaped, a leading ``_`` kept visible."""
    text = str(text).replace("$", r"\$")
    return " " + text if text.startswith("_") else text


def _axes(ax, projection=None):
    if ax is not None:
        return ax
    fig = plt.figure(figsize=(6.4, 4.2))
    return fig.add_subplot(projection=projection)


def joint_signal(result: SimResult, robot: Robot, kind: str, joints, desired=None, *, ax=None):
    """Angles (``kind="q"``, rad) or rates (``"v"``, rad/s) of the named controlled joints."""
    ax = _axes(ax)
    unit = {"q": "angle (rad)", "v": "angular velocity (rad/s)"}[kind]
    for name in joints:
        i = robot.v_index([name])[0]
        (line,) = ax.plot(result.t, getattr(result, kind)[:, i], label=label(f"{name} actual"))
        if desired is not None:
            ax.plot(desired.t, getattr(desired, kind)[:, i], "--", color=line.get_color(),
                    label=label(f"{name} desired"))
    ax.set(xlabel="time (s)", ylabel=unit)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return ax


def torques(result: SimResult, robot: Robot, joints, *, ax=None):
    """Motor torques with their speed-dependent bounds (eqs. 21-22), N m."""
    ax = _axes(ax)
    for name in joints:
        j = list(robot.controlled).index(name)
        (line,) = ax.plot(result.t, result.tau[:, j], label=label(f"{name} torque"))
        ax.plot(result.t, result.upper[:, j], ":", color=line.get_color(),
                label=label(f"{name} bounds"))
        ax.plot(result.t, result.lower[:, j], ":", color=line.get_color())
    ax.set(xlabel="time (s)", ylabel="torque (N m)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return ax


def tracking_error(result: SimResult, delta: float, *, ax=None):
    """Eq. 23 against the allowed error delta (mm)."""
    ax = _axes(ax)
    ax.plot(result.t, 1e3 * result.error, label="tracking error E")
    ax.axhline(1e3 * delta, color="r", ls="--", label=f"delta = {delta * 1e3:g} mm")
    k = int(np.argmax(result.error))
    ax.plot(result.t[k], 1e3 * result.error[k], "o", color="k",
            label=f"max {1e3 * result.error[k]:.3g} mm at {result.t[k]:.2f} s")
    ax.set(xlabel="time (s)", ylabel="error (mm)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return ax


def path_xy(result: SimResult, base_xy=None, *, ax=None):
    """End-effector path in the floor plane, desired and actual (m)."""
    ax = _axes(ax)
    ax.plot(result.x_des[:, 0], result.x_des[:, 1], "--", label="desired")
    ax.plot(result.x[:, 0], result.x[:, 1], label="actual")
    if base_xy is not None:
        ax.plot(base_xy[:, 0], base_xy[:, 1], color="0.5", label="base point F")
    ax.set(xlabel="x (m)", ylabel="y (m)", aspect="equal")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return ax


def path(result: SimResult, *, ax=None):
    """The end-effector path: in the floor plane when the task is planar, else in space."""
    planar = np.ptp(result.x_des[:, 2]) < 1e-9
    return path_xy(result, ax=ax) if planar else path_3d(result, ax=ax)


def path_3d(result: SimResult, *, ax=None):
    """End-effector path in space, desired and actual (m)."""
    ax = _axes(ax, "3d")
    ax.plot(*result.x_des.T, "--", label="desired")
    ax.plot(*result.x.T, label="actual")
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)")
    ax.legend(fontsize=8)
    return ax


def configurations_3d(result: SimResult, robot: Robot, count: int = 8, *, ax=None):
    """The arm drawn as lines between joint origins at ``count`` instants, with the paths."""
    ax = path_3d(result, ax=ax)
    data = robot.model.createData()
    for k in np.linspace(0, len(result.t) - 1, count).astype(int):
        pin.framesForwardKinematics(robot.model, data, result.q[k])
        points = np.array([m.translation for m in data.oMi[1:]] + [data.oMf[robot.frame_id].translation])
        ax.plot(*points.T, "o-", color="0.3", ms=3, lw=1)
    return ax


def zmp_path(result: SimResult, base_pose: np.ndarray | None = None, *, ax=None):
    """ZMP and the support polygon (m): in the base frame when ``base_pose`` (N, 3: x, y, heading)
    is given (the polygon then stands still), else in the world at the smallest margin."""
    ax = _axes(ax)
    k = int(np.argmin(result.zmp_margin))
    points, poly = result.zmp, None if result.support is None else result.support[k]
    frame = "world"
    if base_pose is not None:
        theta, origin = base_pose[:, 2], base_pose[:, :2]
        rel = points - origin
        c, s = np.cos(theta), np.sin(theta)
        points = np.column_stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]])
        if poly is not None:
            rel_poly = poly - origin[k]
            rot = np.array([[c[k], s[k]], [-s[k], c[k]]])
            poly = rel_poly @ rot.T
        frame = "base frame"
    if poly is not None:
        closed = np.vstack([poly, poly[:1]])
        ax.plot(closed[:, 0], closed[:, 1], "k-", label=f"support polygon at {result.t[k]:.2f} s")
    ax.plot(points[:, 0], points[:, 1], label="ZMP")
    ax.plot(points[k, 0], points[k, 1], "o", color="r",
            label=f"smallest margin {1e3 * result.zmp_margin[k]:.3g} mm at {result.t[k]:.2f} s")
    ax.set(xlabel=f"x in the {frame} (m)", ylabel=f"y in the {frame} (m)", aspect="equal")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return ax


def save(ax, path: Path) -> Path:
    fig = ax.get_figure()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_figures(result: SimResult, robot: Robot, delta: float, out: Path) -> list[Path]:
    """The figures of any run: path, tracking error, joint angles and rates, torques, ZMP."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    joints = list(robot.controlled)
    files = [save(path(result), out / "path.png"),
             save(tracking_error(result, delta), out / "tracking_error.png"),
             save(joint_signal(result, robot, "q", joints), out / "angles.png"),
             save(joint_signal(result, robot, "v", joints), out / "velocities.png"),
             save(torques(result, robot, joints), out / "torques.png")]
    if result.zmp is not None:
        base = result.q[:, robot.ip] if len(robot.ip) == 3 else None  # a planar base x, y, heading
        files.append(save(zmp_path(result, base), out / "zmp.png"))
    return files


def search_history(result, *, ax=None):
    """A DLCC search: each run's smallest normalized margin against its payload, feasible runs
    filled, the open-loop bounds and the DLCC marked."""
    ax = _axes(ax)
    for trial in result.history:
        ax.plot(trial["mass"], trial["margin"], "o" if trial["feasible"] else "x", color="C0"
                if trial["feasible"] else "C3")
    for name, bound in result.bounds.items():
        ax.axvline(bound.mass, ls=":", color="0.5", label=label(f"{name} bound {bound.mass:.3g} kg"))
    ax.axvline(result.dlcc, color="k", label=f"DLCC {result.dlcc:.3g} kg")
    ax.axhline(0, color="0.3", lw=0.8)
    ax.set(xlabel="payload (kg)", ylabel="smallest normalized margin",
           title=f"DLCC search ({result.simulations} simulations)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return ax


# Marker and colour of each binding constraint in :func:`weight_fit`.
MARKERS = {"torque": ("o", "tab:red"), "tracking": ("s", "tab:blue"), "zmp": ("^", "tab:green"),
           "orientation": ("v", "tab:orange"), "stability": ("x", "black")}


def weight_fit(fit, points=(), *, target_label: str | None = None, ax=None):
    """DLCC against the weight scale (log x axis) of a :class:`fit.WeightFit`: its evaluations
    (and extra ``points``, e.g. from :func:`fit.sweep`), marked by the binding constraint; the
    target (``target_label``: its legend entry) and the fitted scale with its bracket."""
    from matplotlib.ticker import FuncFormatter, LogLocator

    ax = _axes(ax)
    every = sorted([p for p in (*fit.curve, *points) if not p.reason], key=lambda p: p.scale)
    ax.plot([p.scale for p in every], [p.dlcc for p in every], "-", color="0.6", lw=1, zorder=1)
    for name in sorted({p.binding for p in every}):
        marker, color = MARKERS.get(name, ("D", "tab:purple"))
        sel = [p for p in every if p.binding == name]
        ax.scatter([p.scale for p in sel], [p.dlcc for p in sel], marker=marker, color=color,
                   label=label(f"bound by {name}"), zorder=2)
    failed = [p for p in points if p.reason]
    if failed:  # e.g. gains too fast for the control period
        ax.scatter([p.scale for p in failed], [0.0] * len(failed), marker="x", color="0.4",
                   label="cannot run (see summary.json)", zorder=2)
    if fit.bracket is not None:
        ax.axvspan(min(fit.bracket), max(fit.bracket), color="0.85", zorder=0,
                   label=f"bracket {min(fit.bracket):.4g}-{max(fit.bracket):.4g}")
    ax.axhline(fit.target, color="k", ls="--", lw=1, label=target_label or f"target: {fit.target:g} kg")
    ax.axvline(fit.scale, color="k", ls=":", lw=1,
               label=f"fit ({fit.status}): R x {fit.scale:.4g} -> {fit.dlcc:.3f} kg")
    ax.set_xscale("log")
    scales = [p.scale for p in every + failed] + [fit.scale]
    middle, half = np.sqrt(min(scales) * max(scales)), np.sqrt(max(scales) / min(scales))
    half = max(1.15 * half, 1.6)  # at least a factor 2.56 wide, so that ticks fall inside
    ax.set_xlim(middle / half, middle * half)
    ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 1.5, 2.0, 3.0, 5.0, 7.0)))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_formatter(FuncFormatter(lambda v, _: ""))
    ax.set(xlabel="weight scale (R / R_Bryson)", ylabel="DLCC (kg)",
           title=label(f"{fit.case}: DLCC against the weight scale (fit: {fit.searches} searches"
                       + (f", curve: {len(points)})" if points else ")")))
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return ax


def study_figures(rows: list[dict], points: list[dict], axes: dict, out: Path,
                  start=None) -> list[Path]:
    """A DLCC heat map over two offset axes, and DLCC against each swept axis (one line per value
    of the others). ``rows`` are the study's rows for ``points`` (same order). With ``start``
    (the task's first point, m) the map is drawn where the task starts, in the world, with the
    robot's base at the origin."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    dlcc = [_value(row, "dlcc_kg") for row in rows]
    offsets = [a for a in axes if a.startswith("task.offset_")]
    if len(offsets) == 2:
        files.append(save(_heat_map(dlcc, points, axes, *offsets, start), out / "dlcc_map.png"))
    for axis in axes:
        files.append(save(_against(dlcc, points, axes, axis),
                          out / f"dlcc_vs_{axis.replace('.', '_')}.png"))
    return files


def _value(row, key):
    try:
        return float(row[key])
    except (TypeError, ValueError):
        return np.nan


def _heat_map(dlcc, points, axes, ax_x, ax_y, start=None, *, ax=None):
    ax = _axes(ax)
    xs, ys = axes[ax_x], axes[ax_y]
    grid = np.full((len(ys), len(xs)), np.nan)
    for value, point in zip(dlcc, points):
        grid[ys.index(point[ax_y]), xs.index(point[ax_x])] = value
    ix, iy = "xyz".index(ax_x[-1]), "xyz".index(ax_y[-1])
    x0, y0 = (start[ix], start[iy]) if start is not None else (0.0, 0.0)
    mesh = ax.pcolormesh(np.add(xs, x0), np.add(ys, y0), grid, shading="nearest", cmap="viridis")
    ax.get_figure().colorbar(mesh, ax=ax, label="DLCC (kg)")
    if start is not None:
        ax.plot([0], [0], "ks", ms=12, label="robot base")
        ax.set(xlabel=f"task start {ax_x[-1]} (m)", ylabel=f"task start {ax_y[-1]} (m)")
    else:
        ax.set(xlabel=f"{ax_x} (m)", ylabel=f"{ax_y} (m)")
    ax.set(title="DLCC over the workspace", aspect="equal")
    ax.legend(fontsize=8)
    return ax


def _against(dlcc, points, axes, axis, *, ax=None):
    ax = _axes(ax)
    others = [a for a in axes if a != axis]
    groups: dict[tuple, list] = {}
    for value, point in zip(dlcc, points):
        key = tuple(json.dumps(point[a], sort_keys=True) for a in others)
        groups.setdefault(key, []).append((axes[axis].index(point[axis]), value))
    ticks = [label(v if isinstance(v, str) else json.dumps(v)) for v in axes[axis]]
    for key, members in groups.items():
        members.sort()
        name = ", ".join(f"{a}={v}" for a, v in zip(others, key)) or "DLCC"
        ax.plot([i for i, _ in members], [v for _, v in members], "o-", label=label(name))
    ax.set_xticks(range(len(ticks)), ticks)
    ax.set(xlabel=label(axis), ylabel="DLCC (kg)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return ax
