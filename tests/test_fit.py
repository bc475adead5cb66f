import itertools
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anchor.errors import AnchorTypeError, AnchorValueError
from anchor.geometry import Pose3
from anchor.reachability.fit import (
    DEFAULT_PRECISION_WEIGHT,
    FitMetrics,
    evaluate_shell,
    fit_shell,
    mvee,
    precision_recall_curve,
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


# ------------------------------------------------------------------ anisotropic, noisy, weights

ROT_OUT = Pose3.from_rpy(0.3, -0.2, 0.5).rotation
ROT_IN = Pose3.from_rpy(-0.4, 0.6, 0.1).rotation
TRUE_ANISO = DualEllipsoidShell(
    Ellipsoid.from_axes([0.2, 0.0, 0.3], [0.7, 0.5, 0.4], ROT_OUT),
    Ellipsoid.from_axes([0.3, -0.05, 0.35], [0.25, 0.15, 0.2], ROT_IN),  # offset core
)


def aniso_samples(n, seed, flip=0.0):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-0.8, 0.8, size=(n, 3)) + np.array([0.2, 0.0, 0.3])
    truth = TRUE_ANISO.contains(pts)
    labels = truth ^ (rng.random(n) < flip)
    mu = np.where(labels, rng.uniform(0.5, 1.0, n), rng.uniform(0.0, 0.5, n))
    return pts, mu, truth


def test_anisotropic_offset_shell_recovered():
    pts, mu, _ = aniso_samples(20000, 0)
    fit = fit_shell(pts, mu, 0.5, precision_weight=0.5)
    fresh, _, truth = aniso_samples(50000, 1)
    dual = evaluate_shell(fit.shell, fresh, truth)
    single = evaluate_shell(fit.single, fresh, truth)
    assert dual.iou > 0.97
    assert dual.iou > single.iou + 0.03
    np.testing.assert_allclose(fit.shell.offset, TRUE_ANISO.offset, atol=0.02)
    np.testing.assert_allclose(fit.shell.inner.semi_axes, [0.15, 0.2, 0.25], rtol=0.06)
    np.testing.assert_allclose(fit.shell.outer.semi_axes, [0.4, 0.5, 0.7], rtol=0.03)


def test_noisy_labels_still_recover_the_clean_region():
    pts, mu, _ = aniso_samples(20000, 2, flip=0.1)
    fit = fit_shell(pts, mu, 0.5)
    fresh, _, truth = aniso_samples(50000, 3)
    assert evaluate_shell(fit.shell, fresh, truth).iou > 0.93
    assert fit.metrics.f1 >= fit.single_metrics.f1


def armlike_samples(n, seed, noise=0.1):
    """A hollow reach shell around a shoulder, a body box under it and a floor (graded mu)."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform([-0.5, -0.7, -0.4], [0.8, 0.7, 0.8], size=(n, 3))
    r = np.linalg.norm(pts - [0.0, 0.0, 0.1], axis=1)
    mu = np.clip(1.2 - 1.6 * np.abs(r - 0.42) / 0.3, 0.0, 1.0)
    mu[(pts[:, 2] < 0.0) & (pts[:, 0] < 0.25)] *= 0.2
    mu[pts[:, 2] < -0.3] = 0.0
    return pts, np.clip(mu + rng.normal(0.0, noise, n), 0.0, 1.0), mu


def test_precision_weight_trades_recall_for_precision():
    pts, mu, _ = armlike_samples(8000, 0)
    curve = precision_recall_curve(pts, mu, 0.5, [0.3, 0.5, 0.7, 0.9])
    assert [w for w, _ in curve] == [0.3, 0.5, 0.7, 0.9]
    precision = [m.precision for _, m in curve]
    recall = [m.recall for _, m in curve]
    assert all(b >= a - 0.005 for a, b in itertools.pairwise(precision)), precision
    assert all(b <= a + 0.005 for a, b in itertools.pairwise(recall)), recall
    assert precision[-1] > precision[0] + 0.1
    assert precision[-1] > 0.95


def test_curve_point_equals_the_fit_at_that_weight():
    pts, mu, _ = armlike_samples(4000, 5)
    [(w, curve_metrics)] = precision_recall_curve(pts, mu, 0.5, [0.6], seed=2)
    assert w == 0.6
    assert curve_metrics == fit_shell(pts, mu, 0.5, precision_weight=0.6, seed=2).metrics


def test_dual_beats_single_on_hollow_graded_workspace():
    pts, mu, _ = armlike_samples(15000, 1)
    fit = fit_shell(pts, mu, 0.5)
    assert fit.metrics.f1 > fit.single_metrics.f1 + 0.05
    assert fit.metrics.precision > 0.9
    assert fit.train_metrics.n_samples == fit.shell.fit["n_train"]


def test_solid_workspace_dual_never_worse_than_single_on_training():
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1.0, 1.0, size=(8000, 3))
    mu = (np.linalg.norm(pts / [0.8, 0.6, 0.5], axis=1) < 1.0).astype(float)
    fit = fit_shell(pts, mu, 0.5)
    assert fit.details["dual"]["train_score"] >= fit.details["single"]["train_score"]
    fresh = rng.uniform(-1.0, 1.0, size=(50000, 3))
    truth = np.linalg.norm(fresh / [0.8, 0.6, 0.5], axis=1) < 1.0
    assert evaluate_shell(fit.shell, fresh, truth).f1 > 0.97
    np.testing.assert_allclose(fit.single.outer.semi_axes, [0.5, 0.6, 0.8], rtol=0.03)


def test_deterministic_per_seed():
    pts, mu, _ = armlike_samples(6000, 2)
    a = fit_shell(pts, mu, 0.5, seed=3)
    b = fit_shell(pts, mu, 0.5, seed=np.random.default_rng(3))
    c = fit_shell(pts, mu, 0.5, seed=4)
    for x in (a.shell.outer, a.shell.inner, a.single.outer):
        assert x is not None
    assert np.array_equal(a.shell.outer.matrix, b.shell.outer.matrix)
    assert np.array_equal(a.shell.inner.center, b.shell.inner.center)
    assert np.array_equal(a.single.outer.matrix, b.single.outer.matrix)
    assert a.metrics == b.metrics
    assert not np.array_equal(a.shell.outer.matrix, c.shell.outer.matrix)


def test_subsampled_optimiser_is_reported():
    pts, mu, _ = armlike_samples(8000, 3)
    fit = fit_shell(pts, mu, 0.5, max_optimiser_samples=2000, holdout_fraction=0.25)
    assert fit.n_optimiser_samples == 2000 == fit.shell.fit["n_optimiser"]
    assert fit.shell.fit["n_holdout"] == 2000
    assert fit.metrics.f1 > 0.75


def test_metadata_and_json_round_trip():
    pts, mu, _ = armlike_samples(5000, 4)
    fit = fit_shell(
        pts,
        mu,
        0.4,
        robot="go2_arx",
        arm_base_frame="arx_base",
        ee_frame="tcp",
        sampling={"resolution": 0.05},
    )
    shell = DualEllipsoidShell.from_json(fit.shell.to_json())
    assert (shell.robot, shell.arm_base_frame, shell.ee_frame) == ("go2_arx", "arx_base", "tcp")
    assert shell.mu_threshold == 0.4
    assert shell.sampling == {"resolution": 0.05}
    assert shell.fit == json.loads(json.dumps(dict(fit.shell.fit)))
    assert shell.fit["precision_weight"] == DEFAULT_PRECISION_WEIGHT
    assert set(shell.fit["single"]) == {"precision", "recall", "f1", "iou"}


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"precision_weight": 0.0}, "precision_weight"),
        ({"precision_weight": 1.0}, "precision_weight"),
        ({"precision_weight": math.nan}, "precision_weight"),
        ({"holdout_fraction": 0.0}, "holdout_fraction"),
        ({"holdout_fraction": 0.9}, "holdout_fraction"),
        ({"alphas": []}, "alphas"),
        ({"alphas": [1.0, -2.0]}, "alphas"),
        ({"max_iter": 0}, "max_iter"),
        ({"max_optimiser_samples": 10}, "max_optimiser_samples"),
    ],
)
def test_bad_parameters_raise(kwargs, match):
    pts, mu = spherical_shell_samples(2000)
    with pytest.raises(AnchorValueError, match=match):
        fit_shell(pts, mu, 0.5, **kwargs)


def test_bad_types_and_degenerate_geometry():
    pts, mu = spherical_shell_samples(2000)
    with pytest.raises(AnchorTypeError, match="seed"):
        fit_shell(pts, mu, 0.5, seed=1.5)
    with pytest.raises(AnchorTypeError, match="mu_threshold"):
        fit_shell(pts, mu, "0.5")
    with pytest.raises(AnchorValueError, match="mu_threshold"):
        fit_shell(pts, mu, 1.5)
    flat = pts.copy()
    flat[:, 2] = 0.0  # every sample in one plane
    with pytest.raises(AnchorValueError, match="3-D"):
        fit_shell(flat, mu, 0.5)
    with pytest.raises(AnchorValueError, match="weights"):
        precision_recall_curve(pts, mu, 0.5, [])
    with pytest.raises(AnchorValueError, match="precision_weight"):
        precision_recall_curve(pts, mu, 0.5, [0.5, 1.2])
    with pytest.raises(AnchorValueError, match="labels"):
        evaluate_shell(DualEllipsoidShell(Ellipsoid.sphere([0, 0, 0], 1.0)), pts, mu * 0.5)
    with pytest.raises(AnchorValueError, match="labels"):
        evaluate_shell(DualEllipsoidShell(Ellipsoid.sphere([0, 0, 0], 1.0)), pts, mu[:5] > 0)
    with pytest.raises(AnchorValueError, match="4 points"):
        mvee(np.eye(3))


def test_input_is_not_modified():
    pts, mu = spherical_shell_samples(3000)
    pts0, mu0 = pts.copy(), mu.copy()
    fit_shell(pts, mu, 0.5)
    assert np.array_equal(pts, pts0) and np.array_equal(mu, mu0)


def test_empty_prediction_metrics_are_zero():
    m = FitMetrics.from_predictions(np.zeros(4, bool), np.array([True, False, True, False]))
    assert (m.precision, m.recall, m.f1, m.iou) == (0.0, 0.0, 0.0, 0.0)


def test_smooth_objective_gradient_matches_finite_differences():
    from anchor.reachability.fit import _smooth_objective

    rng = np.random.default_rng(1)
    pts = rng.normal(size=(400, 3))
    y = (rng.random(400) < 0.5).astype(float)
    theta = rng.normal(size=18) * 0.3
    theta[3:6], theta[12:15] = 0.1, 0.8
    for dual, th in ((True, theta), (False, theta[:9])):
        _, grad = _smooth_objective(th, pts, y, 0.7, 5.0, dual)
        num = np.zeros_like(th)
        for k in range(th.size):
            e = np.zeros_like(th)
            e[k] = 1e-6
            num[k] = (
                _smooth_objective(th + e, pts, y, 0.7, 5.0, dual)[0]
                - _smooth_objective(th - e, pts, y, 0.7, 5.0, dual)[0]
            ) / 2e-6
        np.testing.assert_allclose(grad, num, atol=1e-7)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(5, 300))
def test_mvee_encloses_every_point(seed, n):
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(n, 3)) @ rng.normal(size=(3, 3)) + rng.normal(size=3)
    e = mvee(pts)
    assert np.all(e.distance(pts) <= 1.0 + 1e-9)
    radius = np.linalg.norm(pts - pts.mean(axis=0), axis=1).max()
    assert e.volume <= 4.0 / 3.0 * math.pi * radius**3 * (1 + 1e-3)
