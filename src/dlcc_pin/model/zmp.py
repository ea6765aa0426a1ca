"""Zero moment point (paper eqs. 25-27) and its margin inside the support polygon.

The ZMP is computed from Pinocchio's centroidal dynamics: with total mass m, centre of mass c,
its acceleration cdd and the rate Ldot of angular momentum about c (the sum over every body of
eq. 27's I w_dot + w x I w plus the bodies' motion about c),

    x_zmp = (m (zdd + g) x - m xdd z - Ldot_y) / (m (zdd + g)),
    y_zmp = (m (zdd + g) y - m ydd z + Ldot_x) / (m (zdd + g)).

This equals eqs. 25-26 summed body by body. Note the sign of the T_x term: the moment balance
about the x axis gives + T_x (the paper's eq. 26 prints - T_x).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import TaskError
from .robot import GRAVITY


def moments(model: pin.Model, data: pin.Data, q, v, a) -> tuple[np.ndarray, float]:
    """Numerator (2,) and denominator of the ZMP, which is their ratio (N m, N).

    Both are sums over the bodies, so a payload adds to them in proportion to its mass.
    """
    numerators, verticals, _ = along(model, data, [q], [v], [a])
    return numerators[0], float(verticals[0])


def along(model: pin.Model, data: pin.Data, qs, vs, accs, frame_ids: list[int] | None = None):
    """:func:`moments` at every sample (K, 2) and (K,), and the contact frames' (x, y) (K, c, 2)
    when ``frame_ids`` are given (else None).

    The loop only gathers Pinocchio's centroidal terms and joint placements; the arithmetic is
    done on the stacked arrays.
    """
    frames = [model.frames[i] for i in frame_ids or []]
    parents = sorted({f.parentJoint for f in frames})
    rates, coms = np.empty((len(qs), 6)), np.empty((len(qs), 3))
    poses = np.empty((len(qs), len(parents), 4, 4))
    for k, (q, v, a) in enumerate(zip(qs, vs, accs)):
        rates[k] = pin.computeCentroidalMomentumTimeVariation(model, data, q, v, a).vector
        coms[k] = data.com[0]
        for j, parent in enumerate(parents):  # placed by the forward kinematics above
            poses[k, j] = data.oMi[parent].homogeneous
    mass = pin.computeTotalMass(model)
    vertical = rates[:, 2] + mass * GRAVITY
    x, y, z = coms.T
    numerators = np.column_stack([vertical * x - rates[:, 0] * z - rates[:, 4],
                                  vertical * y - rates[:, 1] * z + rates[:, 3]])
    if not frames:
        return numerators, vertical, None
    pose = poses[:, [parents.index(f.parentJoint) for f in frames]]
    local = np.array([f.placement.translation for f in frames])
    points = np.einsum("kcij,cj->kci", pose[..., :2, :3], local) + pose[..., :2, 3]
    return numerators, vertical, points


def zmp(model: pin.Model, data: pin.Data, q, v, a) -> np.ndarray:
    """(x, y) of the ZMP on the floor z = 0 (m)."""
    numerator, vertical = moments(model, data, q, v, a)
    return numerator / vertical


def support_polygon(points: np.ndarray) -> np.ndarray:
    """Convex hull of the contact points (k, 2), counter-clockwise."""
    pts = np.asarray(points, float)[:, :2]
    if len(pts) < 3:
        raise TaskError("a support polygon needs at least three contact points not on one line; "
                        "give three or more constraints.contacts")
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]

    def half(seq):
        hull = []
        for p in seq:
            while len(hull) >= 2 and _cross(hull[-1] - hull[-2], p - hull[-2]) <= 0:
                hull.pop()
            hull.append(p)
        return hull

    lower, upper = half(pts), half(pts[::-1])
    hull = np.array(lower[:-1] + upper[:-1])
    if len(hull) < 3:
        raise TaskError("the contact points lie on one line: no support area; choose contact "
                        "frames that span the floor")
    return hull


def _cross(u, w) -> float:
    return float(u[0] * w[1] - u[1] * w[0])


def inward_edges(polygon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit inward normals (k, 2) of a counter-clockwise polygon's edges, and their offsets
    n . vertex (k,): a point p is inside when n . p - offset >= 0 for every edge."""
    normals, offsets = polygon_edges(np.asarray(polygon, float)[None])
    return normals[0], offsets[0]


def margin(point: np.ndarray, polygon: np.ndarray) -> float:
    """Signed distance (m) from ``point`` to the edges of a counter-clockwise convex polygon.

    Positive inside: how far the point may move before it leaves the polygon.
    """
    return float(margins(np.asarray(point, float)[None], np.asarray(polygon, float)[None])[0])


def inradius(polygon: np.ndarray) -> float:
    """Distance (m) from the vertex centroid of a convex polygon to its nearest edge: the unit of
    normalized ZMP margins (at least 1 um)."""
    polygon = np.asarray(polygon, float)
    return max(margin(polygon.mean(axis=0), polygon), 1e-6)


def support_polygons(points: np.ndarray) -> list[np.ndarray] | np.ndarray:
    """Support polygons of contact points sampled over time (K, c, 2).

    When the hull's vertex order found at the first sample stays a convex hull at every sample
    (contacts on one rigid base), one array (K, k, 2) built without a hull per sample; otherwise
    a list of per-sample hulls.
    """
    points = np.asarray(points, float)
    first = support_polygon(points[0])
    order = [int(np.flatnonzero(np.all(points[0] == v, axis=1))[0]) for v in first]
    polys = points[:, order]
    edges = np.roll(polys, -1, axis=1) - polys
    following = np.roll(edges, -1, axis=1)
    turns = edges[..., 0] * following[..., 1] - edges[..., 1] * following[..., 0]
    others = np.setdiff1d(np.arange(points.shape[1]), order)
    inside = all(np.all(margins(points[:, i], polys) >= 0) for i in others)
    if np.all(turns > 0) and inside:
        return polys
    return [support_polygon(p) for p in points]


def polygon_edges(polygons) -> tuple[np.ndarray, np.ndarray]:
    """:func:`inward_edges` of K polygons at once: normals (K, k, 2), offsets (K, k).

    ``polygons`` is an array (K, k, 2) or a list of polygons with different vertex counts, whose
    edges are then padded by repeating each one's first edge (no minimum over edges changes).
    """
    if not isinstance(polygons, np.ndarray):
        each = [polygon_edges(np.asarray(p, float)[None]) for p in polygons]
        count = max(o.shape[1] for _, o in each)
        normals = np.concatenate([np.concatenate([n, np.repeat(n[:, :1], count - n.shape[1], 1)], 1)
                                  for n, _ in each])
        offsets = np.concatenate([np.concatenate([o, np.repeat(o[:, :1], count - o.shape[1], 1)], 1)
                                  for _, o in each])
        return normals, offsets
    edges = np.roll(polygons, -1, axis=1) - polygons
    normals = np.stack([-edges[..., 1], edges[..., 0]], axis=-1)
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    return normals, np.einsum("kej,kej->ke", normals, polygons)


def margins(points: np.ndarray, polygons) -> np.ndarray:
    """:func:`margin` of K points (K, 2) in K polygons (as :func:`polygon_edges` takes) (m)."""
    normals, offsets = polygon_edges(polygons)
    return (np.einsum("kej,kj->ke", normals, points) - offsets).min(axis=1)


def contact_points(model: pin.Model, data: pin.Data, q, frame_ids: list[int]) -> np.ndarray:
    """World (x, y) of the contact frames (by index) at q."""
    pin.framesForwardKinematics(model, data, q)
    return np.array([data.oMf[i].translation[:2] for i in frame_ids])
