"""ZMP against eqs. 25-27 body by body, at rest, and under a known base acceleration."""

import numpy as np
import pinocchio as pin
import pytest

from dlcc_pin.errors import TaskError
from dlcc_pin.model.robot import GRAVITY
from dlcc_pin.model.zmp import margin, support_polygon, zmp


def zmp_per_body(model, q, v, a):
    """Eqs. 25-27 literally: a sum over every body (sign of T_x corrected, see zmp.py)."""
    data = model.createData()
    pin.forwardKinematics(model, data, q, v, a)
    num_x = num_y = den = 0.0
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        if inertia.mass == 0:
            continue
        oMi = data.oMi[j]
        c = oMi.act(inertia.lever)
        vel, acc = data.v[j], data.a[j]  # local frame, at the joint origin
        w = oMi.rotation @ vel.angular
        # classical acceleration of the centre of mass, in the world
        v_c = vel.linear + np.cross(vel.angular, inertia.lever)
        a_c = oMi.rotation @ (acc.linear + np.cross(acc.angular, inertia.lever)
                              + np.cross(vel.angular, v_c))
        wdot = oMi.rotation @ acc.angular
        I_world = oMi.rotation @ inertia.inertia @ oMi.rotation.T
        T = I_world @ wdot + np.cross(w, I_world @ w)
        m = inertia.mass
        den += m * (a_c[2] + GRAVITY)
        num_x += m * (a_c[2] + GRAVITY) * c[0] - m * a_c[0] * c[2] - T[1]
        num_y += m * (a_c[2] + GRAVITY) * c[1] - m * a_c[1] * c[2] + T[0]
    return np.array([num_x / den, num_y / den])


def test_centroidal_zmp_equals_body_by_body_sum(mobile, rng):
    model = mobile.with_payload(4.0).model
    for _ in range(20):
        q = pin.randomConfiguration(model)
        q[:3] = rng.normal(size=3)
        v, a = rng.normal(size=5), rng.normal(size=5)
        assert np.allclose(zmp(model, model.createData(), q, v, a), zmp_per_body(model, q, v, a),
                           atol=1e-10)


def test_zmp_at_rest_is_the_com_projection(mobile, rng):
    model = mobile.with_payload(2.0).model
    data = model.createData()
    for _ in range(10):
        q = pin.randomConfiguration(model)
        q[:3] = rng.normal(size=3)
        com = pin.centerOfMass(model, model.createData(), q)
        assert np.allclose(zmp(model, data, q, np.zeros(5), np.zeros(5)), com[:2], atol=1e-12)


def test_constant_base_acceleration_shifts_zmp_back_by_z_over_g(mobile):
    model = mobile.model
    data = model.createData()
    q = np.array([0.3, -0.2, 0.0, 0.4, 1.1])
    a = np.array([1.5, 0.0, 0.0, 0.0, 0.0])  # the whole robot accelerates along x, no rotation
    com = pin.centerOfMass(model, model.createData(), q)
    shifted = zmp(model, data, q, np.zeros(5), a)
    assert shifted[0] == pytest.approx(com[0] - com[2] * 1.5 / GRAVITY, abs=1e-12)
    assert shifted[1] == pytest.approx(com[1], abs=1e-12)


def test_support_polygon_margin():
    poly = support_polygon(np.array([[0, 0], [2, 0], [0, 2], [0.5, 0.5]]))
    assert len(poly) == 3
    assert margin(np.array([0.5, 0.5]), poly) == pytest.approx(0.5)
    assert margin(np.array([-0.1, 0.5]), poly) == pytest.approx(-0.1)
    with pytest.raises(TaskError, match="line"):
        support_polygon(np.array([[0, 0], [1, 1], [2, 2]]))


def test_support_polygons_over_time_match_hull_per_sample():
    """The fixed-order shortcut equals a hull per sample, and a crossing falls back to hulls."""
    from dlcc_pin.model.zmp import margins, support_polygons

    rng = np.random.default_rng(3)
    body = np.array([[0.0, 0.0], [1.0, -0.4], [1.0, 0.4], [0.3, 0.1]])  # last one inside
    angles, shifts = rng.uniform(-3, 3, 50), rng.normal(size=(50, 2))
    rot = np.stack([np.stack([np.cos(angles), -np.sin(angles)], -1),
                    np.stack([np.sin(angles), np.cos(angles)], -1)], 1)
    points = np.einsum("kij,cj->kci", rot, body) + shifts[:, None]
    polys = support_polygons(points)
    assert isinstance(polys, np.ndarray) and polys.shape == (50, 3, 2)
    probe = rng.normal(size=(50, 2))
    expected = [margin(p, support_polygon(pts)) for p, pts in zip(probe, points)]
    assert np.allclose(margins(probe, polys), expected, atol=1e-12)
    moving = points.copy()
    moving[25:, 3] = [5.0, 5.0]  # the inner contact leaves the hull halfway
    polys = support_polygons(moving)
    assert isinstance(polys, list) and len(polys) == 50
    assert np.array_equal(polys[-1], support_polygon(moving[-1]))


def test_padded_edges_keep_every_polygons_margin():
    from dlcc_pin.model.zmp import polygon_edges

    polys = [support_polygon(np.array([[0, 0], [2, 0], [0, 2]])),
             support_polygon(np.array([[0, 0], [2, 0], [2, 2], [0, 2]]))]
    normals, offsets = polygon_edges(polys)
    assert normals.shape == (2, 4, 2)
    point = np.array([0.5, 0.4])
    for poly, n, o in zip(polys, normals, offsets):
        assert np.min(n @ point - o) == pytest.approx(margin(point, poly))
