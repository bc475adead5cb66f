"""Properties of the dual-ellipsoid shell (Eqs. 5-6, 9) and its JSON format."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anchor.errors import AnchorValueError
from anchor.geometry import Pose3
from anchor.reachability.shell import SHELL_FORMAT, DualEllipsoidShell, Ellipsoid

coord = st.floats(-2.0, 2.0, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)
axis_len = st.floats(0.05, 1.5, allow_nan=False)


@st.composite
def ellipsoids(draw):
    center = [draw(coord) for _ in range(3)]
    axes = [draw(axis_len) for _ in range(3)]
    rot = Pose3.from_rpy(draw(angle), draw(angle), draw(angle)).rotation
    return Ellipsoid.from_axes(center, axes, rot)


@st.composite
def shells(draw, with_inner=None):
    outer = draw(ellipsoids())
    has_inner = draw(st.booleans()) if with_inner is None else with_inner
    inner = draw(ellipsoids()) if has_inner else None
    mu = draw(st.floats(0.0, 1.0, allow_nan=False))
    return DualEllipsoidShell(outer, inner, mu, robot="r", fit={"f1": draw(st.floats(0, 1))})


@st.composite
def poses(draw):
    return Pose3.from_rpy(
        draw(angle), draw(angle), draw(angle), [draw(coord), draw(coord), draw(coord)]
    )


def sample_points(shell, seed, n=400):
    """Points spread over and around the shell, plus points exactly on both boundaries."""
    rng = np.random.default_rng(seed)
    scale = 1.5 * shell.outer.semi_axes.max()
    pts = [shell.outer.center + rng.uniform(-scale, scale, size=(n, 3))]
    for ell in (shell.outer, shell.inner):
        if ell is not None:
            u = rng.normal(size=(50, 3))
            u /= np.linalg.norm(u, axis=1, keepdims=True)
            chol = np.linalg.cholesky(ell.matrix)
            pts.append(ell.center + np.linalg.solve(chol.T, u.T).T)  # d == 1 up to rounding
    return np.concatenate(pts)


@given(shells(), st.integers(0, 2**32 - 1))
def test_contains_iff_outer_and_not_inner(shell, seed):
    pts = sample_points(shell, seed)
    expected = (shell.d_out(pts) <= 1.0) & (shell.d_in(pts) >= 1.0)
    np.testing.assert_array_equal(shell.contains(pts), expected)
    if shell.inner is None:
        assert np.all(np.isinf(shell.d_in(pts)))
        np.testing.assert_array_equal(shell.contains(pts), shell.d_out(pts) <= 1.0)


@given(shells(), st.integers(0, 2**32 - 1))
def test_soft_membership_tends_to_indicator(shell, seed):
    pts = sample_points(shell, seed)
    indicator = shell.contains(pts).astype(float)
    margin = np.minimum(np.abs(shell.d_out(pts) - 1.0), np.abs(shell.d_in(pts) - 1.0))
    errors = []
    for alpha in (1.0, 10.0, 100.0, 1000.0, 1e4):
        soft = shell.soft_membership(pts, alpha)
        assert np.all((soft >= 0.0) & (soft <= 1.0))
        err = np.abs(soft - indicator)
        # |sigma(a x) sigma(a y) - 1[x > 0, y > 0]| <= 2 exp(-a min(|x|, |y|))
        assert np.all(err <= 2.0 * np.exp(-alpha * margin) + 1e-12)
        errors.append(err[margin > 0.01].max(initial=0.0))
    assert errors[-1] < 1e-12
    assert errors[-1] <= errors[0]


@given(shells(), poses(), st.integers(0, 2**32 - 1))
def test_membership_invariant_under_rigid_transform(shell, pose, seed):
    pts = sample_points(shell, seed)
    moved_shell = shell.transformed(pose)
    moved_pts = pose.apply(pts)
    d_out, d_in = shell.d_out(pts), shell.d_in(pts)
    np.testing.assert_allclose(moved_shell.d_out(moved_pts), d_out, rtol=1e-9, atol=1e-9)
    if shell.inner is not None:
        np.testing.assert_allclose(moved_shell.d_in(moved_pts), d_in, rtol=1e-9, atol=1e-9)
    clear = (np.abs(d_out - 1.0) > 1e-6) & (np.abs(d_in - 1.0) > 1e-6)
    np.testing.assert_array_equal(
        moved_shell.contains(moved_pts)[clear], shell.contains(pts)[clear]
    )
    np.testing.assert_allclose(
        moved_shell.soft_membership(moved_pts, 20.0),
        shell.soft_membership(pts, 20.0),
        atol=1e-7,
    )
    np.testing.assert_allclose(moved_shell.offset, pose.rotation @ shell.offset, atol=1e-12)
    back = moved_shell.transformed(pose.inverse())
    np.testing.assert_allclose(back.outer.matrix, shell.outer.matrix, rtol=1e-9, atol=1e-9)


@given(shells(), st.dictionaries(st.sampled_from(["n", "box", "seed"]), st.integers(-5, 5)))
def test_json_round_trip_is_exact(shell, sampling):
    shell = DualEllipsoidShell(
        shell.outer, shell.inner, shell.mu_threshold, "go2", "arm", "tcp", shell.fit, sampling
    )
    text = shell.to_json()
    back = DualEllipsoidShell.from_json(text)
    assert np.array_equal(back.outer.center, shell.outer.center)
    assert np.array_equal(back.outer.matrix, shell.outer.matrix)
    if shell.inner is None:
        assert back.inner is None
    else:
        assert back.inner is not None
        assert np.array_equal(back.inner.center, shell.inner.center)
        assert np.array_equal(back.inner.matrix, shell.inner.matrix)
    assert back.mu_threshold == shell.mu_threshold
    assert (back.robot, back.arm_base_frame, back.ee_frame) == ("go2", "arm", "tcp")
    assert dict(back.fit) == dict(shell.fit)
    assert dict(back.sampling) == sampling
    assert back.to_json() == text


def test_json_file_round_trip(tmp_path):
    shell = DualEllipsoidShell(
        Ellipsoid.from_axes(
            [0.1, 0.2, 0.3], [0.7, 0.5, 0.4], Pose3.from_rpy(0.1, 0.2, 0.3).rotation
        ),
        Ellipsoid.sphere([0.15, 0.2, 0.3], 0.2),
        0.4,
        "go2_arx",
    )
    path = tmp_path / "shell.json"
    shell.to_json(path)
    for source in (path, str(path)):
        back = DualEllipsoidShell.from_json(source)
        assert np.array_equal(back.outer.matrix, shell.outer.matrix)
        assert np.array_equal(back.inner.center, shell.inner.center)
    assert json.loads(path.read_text())["format"] == SHELL_FORMAT


@pytest.mark.parametrize(
    ("center", "matrix", "match"),
    [
        ([0, 0, 0], [[1, 0, 0], [0, 1, 0], [0, 0, -1]], "positive definite"),
        ([0, 0, 0], [[1, 0, 0], [0, 0, 0], [0, 0, 1]], "positive definite"),
        ([0, 0, 0], [[1, 2, 0], [2, 1, 0], [0, 0, 1]], "positive definite"),
        ([0, 0, 0], [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]], "symmetric"),
        ([0, 0, math.nan], np.eye(3), "non-finite"),
        ([0, 0, 0], [[1, 0, 0], [0, math.inf, 0], [0, 0, 1]], "non-finite"),
        ([0, 0], np.eye(3), "shape|\\(3,\\)"),
        ([0, 0, 0], np.eye(2), "\\(3, 3\\)"),
        ([0, 0, 0], np.ones((3, 4)), "\\(3, 3\\)"),
    ],
)
def test_invalid_ellipsoid_raises(center, matrix, match):
    with pytest.raises(AnchorValueError, match=match):
        Ellipsoid(np.asarray(center, float), np.asarray(matrix, float))
    good = DualEllipsoidShell(Ellipsoid.sphere([0, 0, 0], 1.0)).to_dict()
    good["inner"] = {"center": list(center), "matrix": np.asarray(matrix, float).tolist()}
    with pytest.raises(AnchorValueError, match=r"shell\.inner"):
        DualEllipsoidShell.from_dict(good)


def _valid_dict():
    return DualEllipsoidShell(
        Ellipsoid.sphere([0, 0, 0], 1.0), Ellipsoid.sphere([0.1, 0, 0], 0.3), 0.5
    ).to_dict()


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda d: d.update(format="anchor.shell/0"), "format"),
        (lambda d: d.pop("outer"), "outer"),
        (lambda d: d.update(outer={"center": [0, 0, 0]}), r"shell\.outer"),
        (lambda d: d.update(outer={"center": "abc", "matrix": [[1]]}), r"shell\.outer"),
        (lambda d: d["outer"].update(matrix=[[1, 0], [0, 1]]), r"shell\.outer"),
        (lambda d: d["outer"].update(center=[0, None, 0]), r"shell\.outer"),
        (lambda d: d.update(mu_threshold=1.5), "mu_threshold"),
        (lambda d: d.update(mu_threshold=math.nan), "mu_threshold"),
        (lambda d: d.update(mu_threshold="0.5"), "mu_threshold"),
        (lambda d: d.update(mu_threshold=True), "mu_threshold"),
        (lambda d: d.update(fit=[1, 2]), r"shell\.fit"),
        (lambda d: d.update(sampling="fine"), r"shell\.sampling"),
    ],
)
def test_invalid_shell_dict_raises(mutate, match):
    data = _valid_dict()
    mutate(data)
    with pytest.raises(AnchorValueError, match=match):
        DualEllipsoidShell.from_dict(data)


def test_invalid_json_text_and_points():
    with pytest.raises(AnchorValueError, match="not valid JSON"):
        DualEllipsoidShell.from_json('{"format": ')
    with pytest.raises(AnchorValueError, match="must be an object"):
        DualEllipsoidShell.from_dict([1, 2, 3])
    with pytest.raises(AnchorValueError, match="cannot read"):
        DualEllipsoidShell.from_json("/nonexistent/shell.json")
    text = json.dumps(_valid_dict()).replace("0.5", "NaN", 1)
    with pytest.raises(AnchorValueError):
        DualEllipsoidShell.from_json(text)
    shell = DualEllipsoidShell.from_dict(_valid_dict())
    with pytest.raises(AnchorValueError, match="shape"):
        shell.contains(np.zeros((4, 2)))
    with pytest.raises(AnchorValueError, match="non-finite"):
        shell.d_out([[0.0, math.nan, 0.0]])
    for alpha in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(AnchorValueError, match="alpha"):
            shell.soft_membership(np.zeros((1, 3)), alpha)


def test_known_membership_and_geometry():
    shell = DualEllipsoidShell(
        Ellipsoid.from_axes([0, 0, 0], [1.0, 2.0, 3.0]), Ellipsoid.sphere([0.2, 0, 0], 0.5)
    )
    pts = np.array([[0.0, 0, 0], [0.9, 0, 0], [0, 1.9, 0], [0, 0, 3.1], [0.65, 0, 0]])
    np.testing.assert_array_equal(shell.contains(pts), [False, True, True, False, False])
    np.testing.assert_allclose(shell.outer.semi_axes, [1.0, 2.0, 3.0])
    assert math.isclose(shell.outer.volume, 4.0 / 3.0 * math.pi * 6.0)
    np.testing.assert_allclose(shell.offset, [0.2, 0, 0])
    assert shell.outer_only().inner is None
    assert math.isclose(shell.max_reach, 3.0)


@settings(max_examples=25)
@given(shells(with_inner=True), st.integers(0, 2**32 - 1))
def test_soft_membership_is_half_on_boundary(shell, seed):
    pts = sample_points(shell, seed)
    on_outer = np.abs(shell.d_out(pts) - 1.0) < 1e-12
    far_inner = shell.d_in(pts) > 10.0
    sel = on_outer & far_inner
    np.testing.assert_allclose(shell.soft_membership(pts[sel], 1e3), 0.5, atol=1e-6)


def test_batched_membership_matches_per_pose_transform():
    from anchor.geometry import Pose2, Pose3
    from anchor.reachability.shell import DualEllipsoidShell, Ellipsoid

    shell = DualEllipsoidShell(
        Ellipsoid.from_axes((0.2, 0.0, 0.1), (0.7, 0.6, 0.5)),
        Ellipsoid.from_axes((0.0, 0.05, 0.0), (0.2, 0.25, 0.3)),
    )
    rng = np.random.default_rng(3)
    pts = rng.uniform(-1.5, 1.5, (200, 3))
    mount = Pose3.from_translation((0.0, 0.0, 0.35))
    poses = [Pose2(*rng.uniform(-1, 1, 2), rng.uniform(-3, 3)).to_pose3() @ mount for _ in range(7)]
    T = np.stack([p.as_matrix() for p in poses])
    soft = shell.soft_membership_batch(pts, T, 8.0)
    hard = shell.contains_batch(pts, T)
    assert soft.shape == hard.shape == (7, 200)
    for k, pose in enumerate(poses):
        local = pose.inverse().apply(pts)
        np.testing.assert_allclose(soft[k], shell.soft_membership(local, 8.0), atol=1e-12)
        np.testing.assert_array_equal(hard[k], shell.contains(local))
    with pytest.raises(AnchorValueError):
        shell.contains_batch(pts, np.full((2, 4, 4), np.nan))
