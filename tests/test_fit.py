import numpy as np
import pytest

from anchor.errors import AnchorValueError
from anchor.reachability.fit import (
    FitMetrics,
    evaluate_shell,
    fit_shell,
    mvee,
)
from anchor.reachability.shell import DualEllipsoidShell, Ellipsoid

CENTER = np.array([0.1, 0.0, 0.2])


def spherical_shell_samples(n, seed=0, r_out=0.6, r_in=0.25):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-0.75, 0.75, size=(n, 3)) + CENTER
    r = np.linalg.norm(pts - CENTER, axis=1)
    mu = ((r <= r_out) & (r >= r_in)).astype(float)
    return pts, mu


@pytest.fixture(scope="module")
def sphere_fit():
    pts, mu = spherical_shell_samples(20000)
    return fit_shell(pts, mu, 0.5, seed=0)


def test_spherical_shell_recovered_within_two_percent(sphere_fit):
    shell = sphere_fit.shell
    np.testing.assert_allclose(shell.outer.semi_axes, 0.6, rtol=0.02)
    np.testing.assert_allclose(shell.inner.semi_axes, 0.25, rtol=0.02)
    np.testing.assert_allclose(shell.outer.center, CENTER, atol=0.01)
    np.testing.assert_allclose(shell.inner.center, CENTER, atol=0.01)
    assert sphere_fit.metrics.iou > 0.95
    assert sphere_fit.metrics.f1 > sphere_fit.single_metrics.f1


def test_fit_block_filled(sphere_fit):
    fit = sphere_fit.shell.fit
    for key in ("precision", "recall", "f1", "iou", "n_samples", "n_train", "n_holdout"):
        assert key in fit
    assert fit["n_samples"] == 20000
    assert fit["n_train"] + fit["n_holdout"] == 20000
    assert fit["f1"] == sphere_fit.metrics.f1
    assert fit["single"]["f1"] == sphere_fit.single_metrics.f1
    assert fit["fit_time_s"] == sphere_fit.fit_time_s > 0
    assert sphere_fit.single.inner is None
    DualEllipsoidShell.from_json(sphere_fit.shell.to_json())


def test_degenerate_input_raises():
    pts, mu = spherical_shell_samples(2000)
    with pytest.raises(AnchorValueError, match="mu_threshold"):
        fit_shell(pts, mu, 0.0)
    with pytest.raises(AnchorValueError, match="all"):
        fit_shell(pts, np.ones(2000), 0.5)
    with pytest.raises(AnchorValueError, match="at least"):
        fit_shell(pts, np.zeros(2000), 0.5)
    bad = pts.copy()
    bad[3, 1] = np.nan
    with pytest.raises(AnchorValueError, match="non-finite"):
        fit_shell(bad, mu, 0.5)
    with pytest.raises(AnchorValueError, match="shape"):
        fit_shell(pts[:, :2], mu, 0.5)
    with pytest.raises(AnchorValueError, match="shape"):
        fit_shell(pts, mu[:-1], 0.5)
    with pytest.raises(AnchorValueError, match=r"\[0, 1\]"):
        fit_shell(pts, mu * 2.0, 0.5)


def test_mvee_of_box_corners():
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-2, 2) for z in (-3, 3)], float)
    e = mvee(corners, tol=1e-9)
    np.testing.assert_allclose(e.center, 0.0, atol=1e-6)
    np.testing.assert_allclose(e.semi_axes, np.sqrt(3) * np.array([1, 2, 3]), rtol=1e-4)


def test_evaluate_shell_counts():
    shell = DualEllipsoidShell(Ellipsoid.sphere([0, 0, 0], 1.0), Ellipsoid.sphere([0, 0, 0], 0.5))
    pts = np.array([[0.0, 0, 0], [0.7, 0, 0], [2.0, 0, 0], [0, 0.8, 0]])
    m = evaluate_shell(shell, pts, np.array([False, True, True, False]))
    assert m == FitMetrics(0.5, 0.5, 0.5, 1 / 3, 4, 1, 1, 1)
