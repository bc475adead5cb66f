"""Analytic ray casting: hypothesis properties against point-membership tests."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from anchor.sim.raycast import PrimitiveSet, ray_boxes, ray_cylinders, ray_spheres

coord = st.floats(-2.0, 2.0, allow_nan=False)
size = st.floats(0.05, 1.0, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)


def unit(theta: float, phi: float) -> np.ndarray:
    return np.array(
        [math.cos(phi) * math.cos(theta), math.cos(phi) * math.sin(theta), math.sin(phi)]
    )


def inside_box(p, c, yaw, h, tol=0.0):
    d = p - c
    cs, sn = math.cos(yaw), math.sin(yaw)
    local = np.stack(
        [cs * d[..., 0] + sn * d[..., 1], -sn * d[..., 0] + cs * d[..., 1], d[..., 2]], -1
    )
    return np.all(np.abs(local) <= h + tol, axis=-1), local


def check_ray(t, o, d, inside, on_surface, max_t=8.0):
    """A hit lies on the surface with no inside point before it; a miss has no inside point."""
    s = np.linspace(1e-4, (t if np.isfinite(t) else max_t) * (1 - 1e-6), 400)
    pts = o + s[:, None] * d
    assert not np.any(inside(pts)), "an earlier point of the ray is inside the shape"
    if np.isfinite(t):
        assert on_surface(o + t * d)


@settings(max_examples=150, deadline=None)
@given(
    coord, coord, coord, size, size, size, angle, coord, coord, coord, angle, st.floats(-1.4, 1.4)
)
def test_box_hits_are_first_surface_points(cx, cy, cz, hx, hy, hz, yaw, ox, oy, oz, th, ph):
    c, h = np.array([cx, cy, cz]), np.array([hx, hy, hz])
    o, d = np.array([ox, oy, oz]) * 3.0, unit(th, ph)
    if inside_box(o, c, yaw, h, tol=1e-6)[0]:
        return  # inside, or on a face (within 1e-6): the box is not seen (ray_boxes' docstring)
    t = float(ray_boxes(o, d[None], c[None], np.array([yaw]), h[None])[0, 0])

    def on_surface(p):
        ok, local = inside_box(p, c, yaw, h, tol=1e-4)
        return bool(ok) and np.isclose(np.max(np.abs(local) / h), 1.0, atol=1e-3)

    check_ray(t, o, d, lambda p: inside_box(p, c, yaw, h, tol=-1e-5)[0], on_surface)


@settings(max_examples=150, deadline=None)
@given(coord, coord, coord, size, coord, coord, coord, angle, st.floats(-1.5, 1.5))
def test_sphere_hits_are_first_surface_points(cx, cy, cz, r, ox, oy, oz, th, ph):
    c = np.array([cx, cy, cz])
    o, d = np.array([ox, oy, oz]) * 3.0, unit(th, ph)
    if np.linalg.norm(o - c) <= r + 1e-6:
        return  # inside, or on the surface (within 1e-6): the sphere is not seen
    t = float(ray_spheres(o, d[None], c[None], np.array([r]))[0, 0])
    check_ray(
        t,
        o,
        d,
        lambda p: np.linalg.norm(p - c, axis=-1) < r - 1e-6,
        lambda p: abs(np.linalg.norm(p - c) - r) < 1e-6,
    )


@settings(max_examples=150, deadline=None)
@given(
    coord, coord, coord, size, size, coord, coord, coord, angle, st.floats(-1.5, 1.5), st.booleans()
)
def test_cylinder_and_tube_hits(cx, cy, cz, r, hh, ox, oy, oz, th, ph, capped):
    c = np.array([cx, cy, cz])
    o, d = np.array([ox, oy, oz]) * 3.0, unit(th, ph)

    def radial(p):
        return np.hypot(p[..., 0] - c[0], p[..., 1] - c[1])

    def solid(p, tol=0.0):
        return (radial(p) <= r + tol) & (np.abs(p[..., 2] - c[2]) <= hh + tol)

    if solid(o, 1e-6):
        return
    t = float(
        ray_cylinders(o, d[None], c[None], np.array([r]), np.array([hh]), np.array([capped]))[0, 0]
    )
    if capped:

        def on_surface(p):
            return bool(solid(p, 1e-5)) and (
                abs(radial(p) - r) < 1e-5 or abs(abs(p[2] - c[2]) - hh) < 1e-5
            )

        check_ray(t, o, d, lambda p: solid(p, -1e-6), on_surface)
    elif np.isfinite(t):  # a tube: the hit is on the lateral surface within the height
        p = o + t * d
        assert abs(radial(p) - r) < 1e-5 and abs(p[2] - c[2]) <= hh + 1e-6


@settings(max_examples=80, deadline=None)
@given(coord, coord, size, size, size, angle, angle, st.floats(-1.2, 1.2), coord, coord, angle)
def test_box_distance_invariant_under_translation_and_yaw(
    cx, cy, hx, hy, hz, yaw, th, ph, tx, ty, rot
):
    c, h = np.array([cx, cy, 0.3]), np.array([hx, hy, hz])
    o, d = np.array([3.5, -0.5, 0.4]), unit(th, ph)
    t0 = float(ray_boxes(o, d[None], c[None], np.array([yaw]), h[None])[0, 0])
    shift = np.array([tx, ty, 0.0])
    t1 = float(ray_boxes(o + shift, d[None], (c + shift)[None], np.array([yaw]), h[None])[0, 0])
    R = np.array([[math.cos(rot), -math.sin(rot), 0], [math.sin(rot), math.cos(rot), 0], [0, 0, 1]])
    t2 = float(ray_boxes(R @ o, (R @ d)[None], (R @ c)[None], np.array([yaw + rot]), h[None])[0, 0])
    for t in (t1, t2):
        assert (math.isinf(t0) and math.isinf(t)) or abs(t - t0) < 1e-4 * max(1.0, t0)


def test_primitive_set_returns_nearest_owner_and_occlusion_free_counts():
    ps = PrimitiveSet()
    ps.add_box(1, np.array([2.0, 0.0, 0.0]), 0.0, np.array([0.2, 2.0, 2.0]))  # a wall at x = 1.9
    ps.add_sphere(2, np.array([4.0, 0.0, 0.0]), 0.5)  # behind the wall
    ps.add_cylinder(3, np.array([1.0, 0.0, 0.0]), 0.1, 0.2)  # in front of the wall
    dirs = np.array([[1.0, 0.0, 0.0], [1.0, 0.3, 0.0], [-1.0, 0.0, 0.0]])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    hits = ps.cast(np.zeros(3), dirs, 10.0, track=(2, 3))
    assert hits.owner.tolist() == [3, 1, -1]
    assert np.isclose(hits.distance_m[0], 0.9)
    assert np.isclose(hits.distance_m[1], 1.9 / dirs[1, 0])
    assert hits.unoccluded[2].tolist() == [0]  # the sphere is behind the wall on ray 0 only
    assert math.isinf(hits.distance_m[2])
    ps.remove_owner(3)
    assert ps.cast(np.zeros(3), dirs[:1], 10.0).owner.tolist() == [1]
    # a cone that excludes everything culls all shapes
    away = ps.cast(np.zeros(3), dirs[2:], 10.0, cone=(np.array([-1.0, 0.0, 0.0]), 0.1))
    assert away.owner.tolist() == [-1]


def test_repeated_cast_reuses_hits_until_the_scene_or_rays_change():
    ps = PrimitiveSet()
    ps.add_box(1, np.array([2.0, 0.0, 0.0]), 0.0, np.array([0.2, 2.0, 2.0]))
    ps.add_sphere(2, np.array([1.0, 0.0, 0.0]), 0.2)
    dirs = np.array([[1.0, 0.0, 0.0], [1.0, 0.3, 0.0]])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    first = ps.cast(np.zeros(3), dirs, 10.0)
    assert first.owner.tolist() == [2, 1]
    assert ps.cast(np.zeros(3), dirs.copy(), 10.0) is first  # same rays, same scene
    assert not first.distance_m.flags.writeable  # shared results are read-only
    # other rays, origin or range are cast anew
    assert ps.cast(np.zeros(3), dirs[::-1].copy(), 10.0).owner.tolist() == [1, 2]
    assert ps.cast(np.array([0.0, 0.0, 5.0]), dirs, 10.0).owner.tolist() == [-1, -1]
    assert ps.cast(np.zeros(3), dirs, 0.5).owner.tolist() == [-1, -1]
    # a moved shape invalidates: the sphere is gone from ray 0, then back where it was
    ps.remove_owner(2)
    assert ps.cast(np.zeros(3), dirs, 10.0).owner.tolist() == [1, 1]
    ps.add_sphere(2, np.array([1.0, 0.0, 0.0]), 0.2)
    again = ps.cast(np.zeros(3), dirs, 10.0)
    assert again.owner.tolist() == [2, 1]
    assert np.array_equal(again.distance_m, first.distance_m)
