"""Meshcat playback of a run: the robot moving with its payload, desired and actual paths.

:func:`playback_html` records the motion as a meshcat animation and writes one self-contained
HTML page (no display, no browser needed to make it). Robots whose URDF has visual meshes are
drawn with them; others (like the paper's robots) as a skeleton of cylinders between joints.
"""

from __future__ import annotations

import contextlib
import io
import warnings

import numpy as np
import pinocchio as pin

from .robot import Robot
from .simulate import SimResult

STEEL = 7850.0  # kg/m^3: a point payload is drawn as a steel sphere of its mass


def _meshcat():
    with warnings.catch_warnings():  # meshcat's server module warns about zmq's ioloop
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
        import meshcat.animation
        import meshcat.geometry as g
    return meshcat, g


def _align_y(vector: np.ndarray) -> np.ndarray:
    """Rotation taking meshcat's cylinder axis (y) onto ``vector``."""
    y = np.array([0.0, 1.0, 0.0])
    u = vector / np.linalg.norm(vector)
    axis = np.cross(y, u)
    s, c = np.linalg.norm(axis), float(y @ u)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    return pin.exp3(axis / s * np.arctan2(s, c))


def _skeleton(vis, g, robot: Robot) -> list[tuple[str, int]]:
    """Cylinders from each joint to its children and to the payload frame; (node, joint) pairs."""
    model = robot.model
    ends: dict[int, list[np.ndarray]] = {j: [] for j in range(1, model.njoints)}
    for child in range(1, model.njoints):
        parent = model.parents[child]
        if parent > 0:
            ends[parent].append(model.jointPlacements[child].translation)
    frame = model.frames[robot.frame_id]
    ends[frame.parentJoint].append(frame.placement.translation)
    nodes = []
    material = g.MeshLambertMaterial(color=0x4a7fb0)
    for j, points in ends.items():
        node = f"robot/{model.names[j]}"
        vis[f"{node}/joint"].set_object(g.Sphere(0.03), g.MeshLambertMaterial(color=0x333333))
        for i, p in enumerate(points):
            length = float(np.linalg.norm(p))
            if length < 1e-6:
                continue
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = _align_y(p), p / 2
            vis[f"{node}/link{i}"].set_object(g.Cylinder(length, 0.02), material)
            vis[f"{node}/link{i}"].set_transform(T)
        nodes.append((node, j))
    return nodes


def _meshes(vis, robot: Robot):
    """Load the URDF's visual meshes with Pinocchio's MeshcatVisualizer; None if there are none."""
    dirs = [str(d) for d in robot.source.get("package_dirs", [])]
    try:
        visual = pin.buildGeomFromUrdfString(robot.model, robot.urdf, pin.GeometryType.VISUAL,
                                             package_dirs=dirs)
    except (ValueError, RuntimeError) as exc:
        warnings.warn(f"the visual meshes of {robot.name} cannot be loaded ({exc}); the "
                      "playback draws a skeleton instead (give [robot] package_dirs)",
                      stacklevel=2)
        return None
    if visual.ngeoms == 0:
        return None
    from pinocchio.visualize import MeshcatVisualizer

    viz = MeshcatVisualizer(robot.model, pin.GeometryModel(), visual)
    viz.initViewer(viewer=vis)
    viz.loadViewerModel(rootNodeName="robot")
    return viz


def _record(vis, robot: Robot, result: SimResult, fps: int) -> None:
    """Put the robot, its payload and the paths in the scene, and the motion as an animation."""
    meshcat, g = _meshcat()
    viz = _meshes(vis, robot)
    nodes = None if viz is not None else _skeleton(vis, g, robot)
    shape, offset = _payload_geometry(g, robot.payload)
    vis["payload"].set_object(shape, g.MeshLambertMaterial(color=0xd04020))
    for name, points, color in (("desired", result.x_des, 0x2060d0),
                                ("actual", result.x, 0xd08020)):
        vis[f"paths/{name}"].set_object(g.Line(g.PointsGeometry(points.T.astype(np.float32)),
                                               g.LineBasicMaterial(color=color)))
    anim = meshcat.animation.Animation(default_framerate=fps)
    data = robot.model.createData()
    step = max(int(round(1.0 / fps / (result.t[1] - result.t[0]))), 1)
    for i, k in enumerate(range(0, len(result.t), step)):
        q = result.q[k]
        pin.framesForwardKinematics(robot.model, data, q)
        with anim.at_frame(vis, i) as frame:
            _pose_frame(frame, robot, data, q, viz, nodes)
            frame["payload"].set_transform((data.oMf[robot.frame_id] * offset).homogeneous)
    vis.set_animation(anim, play=True, repetitions=0)


def _payload_geometry(g, payload):
    """The payload's meshcat geometry and its placement in the payload frame: its solid at its
    centre of mass (a cylinder along z), or a steel sphere of its mass for a point payload."""
    if payload is None:
        return g.Sphere(0.01), pin.SE3.Identity()
    offset = pin.SE3(np.eye(3), np.asarray(payload.com, float))
    if payload.shape == "box":
        return g.Box(list(payload.size)), offset
    if payload.shape == "cylinder":  # meshcat's cylinder is along y
        return g.Cylinder(payload.length, payload.radius), offset * pin.SE3(
            pin.rpy.rpyToMatrix(np.pi / 2, 0, 0), np.zeros(3))
    if payload.shape == "sphere":
        return g.Sphere(payload.radius), offset
    return g.Sphere(max((3 * payload.mass / (4 * np.pi * STEEL)) ** (1 / 3), 0.01)), offset


def _visualizer():
    meshcat, _ = _meshcat()
    with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its server's address
        return meshcat.Visualizer()


def playback_html(robot: Robot, result: SimResult, fps: int = 25) -> str:
    """A self-contained HTML page that plays ``result`` (the robot carrying its payload)."""
    vis = _visualizer()
    try:
        _record(vis, robot, result, fps)
        return vis.static_html()
    finally:
        _stop(vis)


def serve(robot: Robot, result: SimResult, fps: int = 25, wait=None) -> str:
    """Play ``result`` on a live meshcat server; returns its address after ``wait(url)`` returns
    (default: until Ctrl-C). The server stops when this returns."""
    vis = _visualizer()
    try:
        _record(vis, robot, result, fps)
        url = vis.url()
        print(f"meshcat playback at {url} (Ctrl-C to stop)", flush=True)
        with contextlib.suppress(KeyboardInterrupt):
            (wait or _forever)(url)
        return url
    finally:
        _stop(vis)


def _forever(url: str) -> None:
    import time

    while True:
        time.sleep(1)


def _stop(vis) -> None:
    """End the meshcat server subprocess this module started."""
    window = vis.window
    window.zmq_socket.close(linger=0)
    proc = getattr(window, "server_proc", None)
    if proc is not None:
        proc.kill()
        proc.wait()


def _pose_frame(frame, robot, data, q, viz, nodes) -> None:
    if viz is not None:
        from pinocchio.visualize.meshcat_visualizer import applyScalingOnHomegeneousTransform

        pin.updateGeometryPlacements(robot.model, data, viz.visual_model, viz.visual_data)
        for obj in viz.visual_model.geometryObjects:
            M = viz.visual_data.oMg[viz.visual_model.getGeometryId(obj.name)]
            T = applyScalingOnHomegeneousTransform(M.homogeneous, obj.meshScale)
            frame[viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)].set_transform(T)
        return
    for node, j in nodes:
        frame[node].set_transform(data.oMi[j].homogeneous)
