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
import io
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..model.robot import Robot
from ..provenance import script_json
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


def _meshes(vis, g, robot: Robot):
    """The URDF's visuals in the scene, as Pinocchio's MeshcatVisualizer shows them: (their
    geometry model, its data, their viewer nodes), or None if there are none."""
    visual = _visual_model(robot)
    if visual is None:  # a visual the light reader leaves to Pinocchio's URDF reader
        dirs = [str(d) for d in robot.source.get("package_dirs", [])]
        try:
            visual = pin.buildGeomFromUrdfString(robot.model, robot.urdf,
                                                 pin.GeometryType.VISUAL, package_dirs=dirs)
        except (ValueError, RuntimeError) as exc:
            warnings.warn(f"the visual meshes of {robot.name} cannot be loaded ({exc}); the "
                          "playback draws a skeleton instead (give [robot] package_dirs)",
                          stacklevel=2)
            return None
    nodes = [_load_visual(vis, g, obj) for obj in visual.geometryObjects]
    if not any(nodes):
        return None
    return visual, visual.createData(), nodes


def _load_visual(vis, g, obj) -> str | None:
    """One visual in the scene (a Collada mesh with its own materials unless the URDF gives
    one, other meshes and primitives in the URDF colour), as Pinocchio's MeshcatVisualizer
    loads it, without importing pinocchio.visualize (it imports trimesh: about a second); its
    viewer node, or None when meshcat cannot draw it."""
    import coal

    node = vis[f"robot/visuals/{obj.name}"]
    rgba = np.asarray(obj.meshColor, float)
    material = g.MeshPhongMaterial(color=int(rgba[0] * 255) * 65536 + int(rgba[1] * 255) * 256
                                   + int(rgba[2] * 255))
    if rgba[3] != 1.0:
        material.transparent, material.opacity = True, float(rgba[3])
    suffix, shape = Path(obj.meshPath).suffix.lower(), obj.geometry
    if suffix == ".dae":
        node.window.send(_Collada(node.path, Path(obj.meshPath),
                                  material if obj.overrideMaterial else None))
    elif suffix in (".stl", ".obj"):
        kind = g.StlMeshGeometry if suffix == ".stl" else g.ObjMeshGeometry
        node.set_object(kind.from_file(obj.meshPath), material)
    elif isinstance(shape, coal.Box):
        node.set_object(g.Box(2.0 * shape.halfSide), material)
    elif isinstance(shape, coal.Sphere):
        node.set_object(g.Sphere(shape.radius), material)
    elif isinstance(shape, coal.Cylinder):  # meshcat's cylinder is along y, the URDF's along z
        node.set_object(_along_z(g.Cylinder(2.0 * shape.halfLength, shape.radius)), material)
    else:
        warnings.warn(f"the visual {obj.name} ({type(shape).__name__}) is not drawn in the "
                      "playback", stacklevel=2)
        return None
    return f"robot/visuals/{obj.name}"


def _along_z(geometry):
    turn = np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])
    geometry.intrinsic_transform = lambda: turn
    return geometry


class _Collada:
    """A Collada file as meshcat's ``_meshfile_object`` (its own materials, its textures
    inlined), as Pinocchio's DaeMeshGeometry sends it, without parsing the file as XML unless it
    has images; ``material``: the URDF's, which then replaces the file's."""

    def __init__(self, path, file: Path, material=None):
        import uuid

        self.path, self.material, self.uuid = path, material, str(uuid.uuid1())
        self.text = file.read_text()
        self.images = {}
        if "library_images" in self.text:
            import xml.etree.ElementTree as ET

            found = ET.fromstring(self.text).find(
                "{http://www.collada.org/2005/11/COLLADASchema}library_images")
            for item in found.iter() if found is not None else ():
                if item.tag.endswith("init_from") and item.text:
                    image = (file.parent / item.text).resolve()
                    if image.is_file():
                        self.images[item.text] = ("data:image/png;base64," +
                                                  base64.b64encode(image.read_bytes()).decode())

    def lower(self) -> dict:
        data = {"type": "set_object", "path": self.path.lower(), "object": {
            "metadata": {"version": 4.5, "type": "Object"}, "geometries": [], "materials": [],
            "object": {"uuid": self.uuid, "type": "_meshfile_object", "format": "dae",
                       "data": self.text, "resources": self.images,
                       "matrix": list(np.eye(4).flatten())}}}
        if self.material is not None:
            self.material.lower_in_object(data)
        return data


MESH_FILES = (".dae", ".obj", ".stl")  # what the viewer reads from the mesh file itself
GREY = (0.9, 0.9, 0.9, 1.0)  # Pinocchio's colour of a visual without a material


def _visual_model(robot: Robot) -> pin.GeometryModel | None:
    """The URDF's visuals placed as Pinocchio's URDF reader places them (``<link>_<i>`` on the
    link's body frame, its colour and mesh scale), without reading a mesh: the viewer reads the
    files itself, and Pinocchio's reader also builds collision structures of every mesh (0.6 s
    for a UR5, more than the playback). None when a visual needs that reader: a mesh the viewer
    cannot read, a file not found, a geometry kind not listed here."""
    import coal

    from ..model.urdf import numbers, parse

    root = parse(robot.urdf, None)
    named = {m.get("name"): m for m in root.findall("material")}
    model, out = robot.model, pin.GeometryModel()
    for link in root.findall("link"):
        name = link.get("name", "")
        visuals = link.findall("visual")
        if not visuals or not model.existFrame(name, pin.BODY):
            continue
        frame_id = model.getFrameId(name, pin.BODY)
        frame = model.frames[frame_id]
        for i, visual in enumerate(visuals):
            where = f"link '{name}' visual {i}"
            origin = visual.find("origin")
            placement = pin.SE3(pin.rpy.rpyToMatrix(*numbers(origin, "rpy", 3, "0 0 0", where)),
                                numbers(origin, "xyz", 3, "0 0 0", where))
            shape, path, scale = _visual_shape(visual.find("geometry"), robot, where, coal)
            if shape is None:
                return None
            color = _visual_color(visual.find("material"), named, where)
            out.addGeometryObject(pin.GeometryObject(
                f"{name}_{i}", frame.parentJoint, frame_id, frame.placement * placement, shape,
                path, scale, color is not None, np.array(color or GREY)))
    return out


def _visual_shape(geometry, robot: Robot, where: str, coal):
    """(collision shape, mesh path, mesh scale) of a <geometry>; (None, "", scale) when the
    light reader does not handle it."""
    from ..model.urdf import numbers

    one = np.ones(3)
    kind = next(iter(geometry), None) if geometry is not None else None
    tag = getattr(kind, "tag", None)
    if tag == "mesh":
        path = _resource(kind.get("filename", ""), robot)
        if path is None or path.suffix.lower() not in MESH_FILES:
            return None, "", one
        return coal.BVHModelOBBRSS(), str(path), numbers(kind, "scale", 3, "1 1 1", where)
    if tag == "box":
        return coal.Box(*numbers(kind, "size", 3, "0 0 0", where)), "BOX", one
    if tag == "cylinder":
        return (coal.Cylinder(numbers(kind, "radius", 1, "0", where)[0],
                              numbers(kind, "length", 1, "0", where)[0]), "CYLINDER", one)
    if tag == "sphere":
        return coal.Sphere(numbers(kind, "radius", 1, "0", where)[0]), "SPHERE", one
    return None, "", one


def _visual_color(material, named: dict, where: str):
    """A visual's rgba as urdfdom resolves it: a material named before (at the top level or in an
    earlier link) keeps its first colour, a new one is defined here; None without a material."""
    from ..model.urdf import numbers

    if material is None:
        return None
    name = material.get("name")
    if name in named:
        material = named[name]
    elif name:
        named[name] = material
    color = material.find("color")
    return tuple(numbers(color, "rgba", 4, "0 0 0 0", where)) if color is not None else GREY


def _resource(filename: str, robot: Robot) -> Path | None:
    """A mesh file as Pinocchio finds it: ``package://`` under the robot's package folders,
    ``file://`` or a plain path as written (relative: beside the URDF); None when missing."""
    if filename.startswith("package://"):
        rest = filename[len("package://"):]
        found = [Path(d) / rest for d in robot.source.get("package_dirs", [])]
        return next((p for p in found if p.is_file()), None)
    path = Path(filename.removeprefix("file://"))
    if not path.is_absolute() and robot.source.get("path", "<string>") != "<string>":
        path = Path(robot.source["path"]).parent / path
    return path if path.is_file() else None


def _record(vis, robot: Robot, result: SimResult, fps: int) -> int:
    """Put the robot, its payload and the paths in the scene, and the motion as an animation of
    every moving part; returns the run's samples per frame."""
    meshcat, g = _meshcat()
    visuals = _meshes(vis, g, robot)
    shape, offset = _payload_geometry(g, robot.payload)
    vis["payload"].set_object(shape, g.MeshLambertMaterial(color=0xd04020))
    for name, points, color in (("desired", result.x_des, 0x2060d0),
                                ("actual", result.x, 0xd08020)):
        vis[f"paths/{name}"].set_object(g.Line(g.PointsGeometry(points.T.astype(np.float32)),
                                               g.LineBasicMaterial(color=color)))
    model, data = robot.model, robot.model.createData()
    if visuals is not None:
        visual, visual_data, drawn = visuals
        shown = [i for i, node in enumerate(drawn) if node]
        nodes = [drawn[i] for i in shown]
        scales = [np.asarray(visual.geometryObjects[i].meshScale, float) for i in shown]

        def placements():
            pin.updateGeometryPlacements(model, data, visual, visual_data)
            return [visual_data.oMg[i] for i in shown]
    else:
        skeleton = _skeleton(vis, g, robot)
        nodes, scales = [node for node, _ in skeleton], [np.ones(3)] * len(skeleton)

        def placements():
            return [data.oMi[j] for _, j in skeleton]
    step = max(int(round(1.0 / fps / (result.t[1] - result.t[0]))), 1)
    samples = range(0, len(result.t), step)
    poses = np.empty((len(nodes) + 1, len(samples), 7))  # x, y, z, qx, qy, qz, qw per frame
    for i, k in enumerate(samples):
        pin.framesForwardKinematics(model, data, result.q[k])
        for n, placement in enumerate(placements()):
            poses[n, i] = pin.SE3ToXYZQUAT(placement)
        poses[-1, i] = pin.SE3ToXYZQUAT(data.oMf[robot.frame_id] * offset)
    nodes.append("payload")
    scales.append(np.ones(3))
    for node, scale, pose in zip(nodes, scales, poses):  # the animation moves and turns each
        T = pin.XYZQUATToSE3(pose[0]).homogeneous       # part; its scale stays from here
        T[:3, :3] *= scale
        vis[node].set_transform(T)
    vis.set_animation(_Tracks([vis[n].path.lower() for n in nodes], poses, fps), play=True,
                      repetitions=0)
    return step


class _Tracks:
    """meshcat's animation of each path's position and quaternion, its keys as typed arrays
    (three.js reads a track's times and values whole), not one message entry per key."""

    def __init__(self, paths: list[str], poses: np.ndarray, fps: int):
        self.paths, self.poses, self.fps = paths, poses, fps

    def lower(self) -> list[dict]:
        import umsgpack

        def floats(x):
            return umsgpack.Ext(23, np.ascontiguousarray(x, np.float32).tobytes())  # Float32Array

        times = floats(np.arange(self.poses.shape[1]))
        return [{"path": path, "clip": {"fps": self.fps, "name": "default", "tracks": [
            {"name": ".position", "type": "vector3", "times": times, "values": floats(pose[:, :3])},
            {"name": ".quaternion", "type": "quaternion", "times": times,
             "values": floats(pose[:, 3:])}]}} for path, pose in zip(self.paths, self.poses)]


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


def embed(page: str, height: int = 480) -> str:
    """``page`` (a playback) as an iframe of a larger page, still with no network. In a
    double-quoted attribute only ``&`` and ``"`` need escaping (two passes over a page of a few
    MB, where html.escape makes five)."""
    text = page.replace("&", "&amp;").replace('"', "&quot;")
    return (f'<iframe class="playback" srcdoc="{text}" '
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
