import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anchor.errors import AnchorValueError
from anchor.geometry import (
    AABB,
    Box2,
    Pose2,
    Pose3,
    as_points,
    crop_box,
    crop_radius,
    drop_nonfinite,
    voxel_downsample,
    wrap_angle,
)

finite = st.floats(-50, 50, allow_nan=False)
angles = st.floats(-10, 10, allow_nan=False)


@given(finite, finite, angles, finite, finite, angles)
def test_pose2_compose_inverse(x1, y1, t1, x2, y2, t2):
    a, b = Pose2(x1, y1, t1), Pose2(x2, y2, t2)
    ident = a @ a.inverse()
    assert abs(ident.x) < 1e-9 and abs(ident.y) < 1e-9 and abs(ident.theta) < 1e-9
    pt = np.array([[0.3, -0.7]])
    np.testing.assert_allclose((a @ b).apply(pt), a.apply(b.apply(pt)), atol=1e-9)


@given(angles)
def test_wrap_angle_range(t):
    w = wrap_angle(t)
    assert -math.pi <= w < math.pi
    assert math.isclose(math.cos(w), math.cos(t), abs_tol=1e-9)


def test_pose2_rejects_nan():
    with pytest.raises(AnchorValueError, match=r"Pose2\.x"):
        Pose2(float("nan"), 0.0)


def test_pose3_matrix_roundtrip_and_pinocchio():
    T = Pose3.from_rpy(0.1, -0.4, 2.0, (1.0, 2.0, 3.0))
    assert T.isclose(Pose3.from_matrix(T.as_matrix()))
    assert T.isclose(Pose3.from_pinocchio(T.to_pinocchio()))
    assert (T @ T.inverse()).isclose(Pose3.identity())
    p = np.array([[0.1, 0.2, 0.3]])
    np.testing.assert_allclose(T.inverse().apply(T.apply(p)), p, atol=1e-12)


def test_pose3_rejects_non_rotation():
    with pytest.raises(AnchorValueError, match="rotation"):
        Pose3(np.diag([1.0, 1.0, -1.0]), np.zeros(3))


def test_box2_area_intersection():
    a = Box2((0, 0), (2, 1))
    b = Box2((1, 0.5), (3, 3))
    assert a.area == 2.0
    assert a.intersection_area(b) == 0.5
    assert Box2((5, 5), (6, 6)).intersection_area(a) == 0.0


def test_aabb_intersection():
    a = AABB((0, 0, 0), (1, 1, 1))
    assert a.intersection(AABB((2, 2, 2), (3, 3, 3))) is None
    inter = a.intersection(AABB((0.5, 0.5, 0.5), (3, 3, 3)))
    assert inter is not None and math.isclose(inter.volume, 0.125)


def test_points_validation_and_drop():
    with pytest.raises(AnchorValueError, match="non-finite"):
        as_points([[0, 0, np.nan]])
    with pytest.raises(AnchorValueError, match=r"\(N, 3\)"):
        as_points(np.zeros((4, 2)))
    pts, dropped = drop_nonfinite([[0, 0, 0], [np.inf, 0, 0], [1, 1, 1]])
    assert dropped == 1 and pts.shape == (2, 3)


def test_crops():
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 3, 0.0]])
    assert crop_radius(pts, (0, 0, 0), 1.0).shape[0] == 2
    assert crop_radius(pts, (0, 0), 3.0, planar=True).shape[0] == 3
    assert crop_box(pts, AABB((-0.5, -0.5, -1), (0.5, 0.5, 1))).shape[0] == 1


def test_voxel_downsample_centroids():
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 1, (5000, 3))
    out = voxel_downsample(pts, 0.5)
    assert out.shape == (8, 3)
    # each output is the mean of the points in its voxel
    key = np.floor((pts - pts.min(axis=0)) / 0.5).astype(int)
    for c in out:
        k = np.floor((c - pts.min(axis=0)) / 0.5).astype(int)
        members = pts[np.all(key == k, axis=1)]
        np.testing.assert_allclose(c, members.mean(axis=0), atol=1e-12)
    with pytest.raises(AnchorValueError):
        voxel_downsample(pts, 0.0)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(1e-8, 1e-4), st.booleans())
def test_pose3_accepts_exactly_the_rotations_allclose_accepts(seed, scale, flip):
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rot = q * np.sign(np.linalg.det(q)) * (-1.0 if flip else 1.0) + scale * rng.normal(size=(3, 3))
    ok = np.allclose(rot @ rot.T, np.eye(3), atol=1e-6) and np.linalg.det(rot) >= 0.0
    if ok:
        assert np.array_equal(Pose3(rot, np.zeros(3)).rotation, rot)
    else:
        with pytest.raises(AnchorValueError):
            Pose3(rot, np.zeros(3))
    # products and inverses of valid poses skip the check but stay rigid transforms
    if ok:
        T = Pose3(rot, rng.normal(size=3))
        both = T @ T.inverse()
        assert np.allclose(both.rotation, np.eye(3), atol=1e-5)
        assert not both.rotation.flags.writeable and not both.translation.flags.writeable
