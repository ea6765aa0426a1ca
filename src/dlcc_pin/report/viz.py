"""Meshcat playback of a run: the robot moving with its payload, desired and actual paths.

:func:`playback_html` records the motion as a meshcat animation and writes one self-contained
HTML page (no display, no browser, no server needed to make it: the scene is recorded in this
process, :class:`_StaticWindow`, and meshcat's viewer script is inlined). Robots whose URDF has
visual meshes are drawn with them; others (like the paper's robots) as a skeleton of cylinders
between joints. The camera frames the robot over the whole run (:func:`framing`), and a heads-up
line shows the simulated time, the payload and the DLCC.
"""

from __future__ import annotations

import base64
import contextlib
import html
import io
import json
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..model.robot import Robot
from ..sim.simulate import SimResult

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
    return step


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


class _StaticWindow:
    """A meshcat window that keeps the scene in this process, as meshcat's server keeps it (the
    last object, transform and animation of each path, its properties in order), and writes the
    static page the server would: no server subprocess, no socket."""

    def __init__(self):
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()
        self.server_proc = None

    def send(self, command) -> None:
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node

        data = command.lower()
        path = [p for p in data["path"].split("/") if p]
        packed = umsgpack.packb(data)
        kind = data["type"]
        if kind == "delete":
            if path:
                find_node(self.tree, path[:-1]).pop(path[-1], None)
            else:
                self.tree = SceneTree()
            return
        node = find_node(self.tree, path)
        if kind == "set_object":
            node.object, node.properties = packed, []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed

    def commands(self) -> str:
        """The scene as the viewer's commands (JavaScript), in the server's order."""
        from meshcat.servers.tree import walk

        out = []
        for node in walk(self.tree):
            packed = [node.object, *node.properties, node.transform, node.animation]
            out += [p for p in packed if p is not None]
        return "\n".join(f"viewer.handle_command_bytearray(_b64('{base64.b64encode(p).decode()}'));"
                         for p in out)

    def get_scene(self, extra: str = "") -> str:
        script = (VIEWER / "main.min.js").read_text()
        return PAGE.format(script=script.replace("</script", "<\\/script"),
                           commands=self.commands(), extra=extra)

    def close(self) -> None:
        pass


VIEWER = Path(__file__).resolve().parent  # replaced by meshcat's viewer folder on first use
PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>dlcc playback</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#hud {{ position: absolute; left: 8px; bottom: 8px; z-index: 10; padding: 4px 8px;
        font: 14px/1.3 sans-serif; color: #111; background: rgba(255, 255, 255, 0.8);
        border-radius: 4px; pointer-events: none; white-space: pre; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<script>{script}</script>
<script>
function _b64(s) {{ const b = atob(s); const a = new Uint8Array(b.length);
  for (let i = 0; i < b.length; i++) a[i] = b.charCodeAt(i); return a; }}
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
{commands}
</script>
{extra}
</body>
</html>
"""
HUD = """<div id="hud"></div>
<script>
(function () {{
  const hud = document.getElementById("hud"), info = {info};
  function show() {{
    const a = viewer.animator, t = a ? a.time * info.scale : 0;
    hud.textContent = "t = " + t.toFixed(2) + " s / " + info.duration.toFixed(2) + " s    "
      + info.text;
  }}
  show(); setInterval(show, 100);
}})();
</script>"""


def framing(robot: Robot, result: SimResult, samples: int = 40) -> tuple[np.ndarray, float]:
    """The centre and radius (m) of a sphere holding every joint origin, the payload frame and
    both paths over the run: what the camera frames."""
    data = robot.model.createData()
    points = [result.x, result.x_des]
    for k in np.linspace(0, len(result.t) - 1, min(samples, len(result.t))).astype(int):
        pin.framesForwardKinematics(robot.model, data, result.q[k])
        points.append(np.array([m.translation for m in data.oMi[1:]]
                               + [data.oMf[robot.frame_id].translation]))
    points = np.vstack(points)
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre = (lo + hi) / 2
    radius = float(np.linalg.norm(points - centre, axis=1).max())
    return centre, max(radius, 0.05)


FOV = 75.0  # deg: meshcat's default perspective camera (vertical field of view)
VIEW = np.array([1.0, -0.7, 0.55])  # world direction from the target to the camera


def _camera(vis, centre: np.ndarray, radius: float) -> None:
    """Frame a sphere of ``radius`` about ``centre``: the scene, the grid and the axes are
    shifted so that ``centre`` sits at the orbit target (meshcat's camera orbits the world
    origin), and the camera is put far enough back along VIEW (in its y-up parent frame)."""
    T = np.eye(4)
    T[:3, 3] = -np.asarray(centre, float)
    for node in ("/meshcat", "/Grid", "/Axes"):
        vis[node].set_transform(T)
    d = VIEW / np.linalg.norm(VIEW) * radius / np.sin(np.radians(FOV / 2)) * 1.05
    vis["/Cameras/default/rotated/<object>"].set_property("position", [d[0], d[2], -d[1]])
    vis["/Grid"].set_property("visible", False)  # drawn edge-on by software WebGL
    vis["/Background"].set_property("top_color", [1.0, 1.0, 1.0])
    vis["/Background"].set_property("bottom_color", [0.82, 0.85, 0.9])


def playback_html(robot: Robot, result: SimResult, fps: int = 25, headline: str = "") -> str:
    """A self-contained HTML page that plays ``result`` (the robot carrying its payload), the
    camera framing the robot, with a heads-up line: the simulated time and ``headline`` (e.g.
    the payload and the DLCC)."""
    global VIEWER
    meshcat, _ = _meshcat()
    from meshcat.servers import zmqserver

    VIEWER = Path(zmqserver.VIEWER_ROOT)
    window = _StaticWindow()
    vis = meshcat.Visualizer(window=window)
    step = _record(vis, robot, result, fps)
    _camera(vis, *framing(robot, result))
    dt = float(result.t[1] - result.t[0]) if len(result.t) > 1 else 1.0
    info = {"scale": step * dt * fps, "duration": float(result.t[-1]),
            "text": headline or (f"payload {robot.payload.mass:.3f} kg" if robot.payload else "")}
    return window.get_scene(HUD.format(info=script_json(info)))


def script_json(value) -> str:
    """``value`` as JSON that is safe inside an HTML ``<script>``: every ``<`` escaped, so no
    ``</script>`` or ``<!--`` in a joint or case name ends or stalls the script."""
    return json.dumps(value).replace("<", "\\u003c").replace(">", "\\u003e").replace(
        "&", "\\u0026")


def embed(page: str, height: int = 480) -> str:
    """``page`` (a playback) as an iframe of a larger page, still with no network."""
    return (f'<iframe class="playback" srcdoc="{html.escape(page, quote=True)}" '
            f'style="width: 100%; height: {height}px; border: 0"></iframe>')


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
