"""The refiner's completeness on its SE(2) grid, its certificate, and the paper configuration."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anchor.alignment import BasePoseRefiner, RefinementStatus, RefinerConfig, build_objective
from anchor.alignment.region import grid_poses, reach_annulus
from anchor.errors import AnchorValueError
from anchor.geometry import Pose2
from anchor.types import FootprintBox
from test_alignment_refine import MOUNT, R_B, SHELL, box_surface, table_edge_scene

BOX = FootprintBox(-0.38, 0.34, -0.165, 0.165)


def clutter_scene(seed):
    """A table edge with the target, plus 2-6 random floor boxes around it (some scenes leave
    only a few feasible poses, some none)."""
    rng = np.random.default_rng(seed)
    cloud, target, target_pts = table_edge_scene(seed, n=1500)
    parts = [cloud]
    for _ in range(int(rng.integers(2, 7))):
        c = target[:2] + rng.uniform(-1.2, 1.2, 2)
        half = rng.uniform(0.1, 0.35, 2)
        h = rng.uniform(0.3, 1.0)
        parts.append(box_surface(rng, [*(c - half), 0.0], [*(c + half), h], 150))
    return np.vstack(parts), target, target_pts


def brute_force_feasible(ref, target, approach, cloud, target_pts):
    """Feasible poses of the 5 cm x 5 deg grid over the whole square [t +- r_max]^2, checked
    on an uncropped float64 objective (no annulus, no psi window). The disc footprint does not
    depend on the heading: it is checked once per position, by plain distances."""
    ann = reach_annulus(ref.shell, ref.T_base_armbase, float(target[2]))
    assert ann is not None
    k = np.arange(0.0, 2.0 * ann.r_max_m + 1e-9, 0.05) - ann.r_max_m
    heads = -math.pi + math.radians(5.0) * np.arange(72)
    gx, gy, gt = np.meshgrid(k, k, heads, indexing="ij")
    X = np.column_stack([gx.ravel() + target[0], gy.ravel() + target[1], gt.ravel()])
    obj = ref.build_objective(
        target, approach, cloud, target_points_world=target_pts, dtype="float64"
    )
    ok = obj.target_in_shell(X)
    if ref.checked_box is None:
        pts = obj.chassis_points_world()[:, :2]
        xy = X[::72, :2]
        d2 = ((xy[:, None, :] - pts[None, :, :]) ** 2).sum(axis=2)
        ok &= np.repeat(d2.min(axis=1) >= R_B**2, 72)
    else:
        idx = np.flatnonzero(ok)
        ok[idx] = obj.footprint_hits(X[idx]) == 0
    return X[ok], obj


def check_complete(seed, boxed, config=None):
    ref = BasePoseRefiner(SHELL, MOUNT, R_B, config, footprint_box=BOX if boxed else None)
    cloud, target, target_pts = clutter_scene(seed)
    approach = np.array([1.0, 0.0, -0.3])
    feasible, obj = brute_force_feasible(ref, target, approach, cloud, target_pts)
    result = ref.refine(
        target, approach, cloud, Pose2(-0.6, 0.0, 0.0), target_points_world=target_pts, seed=seed
    )
    assert result.feasible == (feasible.shape[0] > 0)
    if result.feasible:
        x = result.pose.as_array()[None]
        assert bool(obj.target_in_shell(x)[0]) and int(obj.footprint_hits(x)[0]) == 0
    else:
        assert result.certificate is not None and result.certificate.feasible == 0


@settings(max_examples=6, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), boxed=st.booleans())
def test_refine_is_feasible_whenever_the_brute_force_grid_is(seed, boxed):
    check_complete(seed, boxed)


@pytest.mark.slow
@settings(max_examples=60, deadline=None, derandomize=True)
@given(seed=st.integers(10_001, 10**6), boxed=st.booleans())
def test_refine_is_feasible_whenever_the_brute_force_grid_is_many_scenes(seed, boxed):
    check_complete(seed, boxed)


def test_grid_covers_every_pose_from_which_the_target_is_in_the_shell():
    # The annulus grid equals the square grid's poses with the target in the outer ellipsoid.
    ref = BasePoseRefiner(SHELL, MOUNT, R_B)
    target = np.array([0.3, -0.2, 0.75])
    ann = reach_annulus(SHELL, MOUNT, float(target[2]))
    assert ann is not None
    X = grid_poses(ann, target[:2], 0.05, math.radians(5.0))
    cloud = np.array([[5.0, 5.0, 0.5]])
    obj = ref.build_objective(target, [1.0, 0.0, 0.0], cloud, dtype="float64")
    k = np.arange(0.0, 2.0 * ann.r_max_m + 1e-9, 0.05) - ann.r_max_m
    heads = -math.pi + math.radians(5.0) * np.arange(72)
    gx, gy, gt = np.meshgrid(k, k, heads, indexing="ij")
    square = np.column_stack([gx.ravel() + target[0], gy.ravel() + target[1], gt.ravel()])
    d_out, _ = obj.target_quadrics(square)
    reached = {tuple(np.round(p, 9)) for p in square[d_out <= 1.0]}
    listed = {tuple(np.round(p, 9)) for p in X}
    assert reached and reached <= listed
    assert len(listed) < square.shape[0]  # the region is a strict subset of the square


def test_certificate_names_the_footprint_when_the_target_is_walled_in():
    # The target on a table ringed by a dense wall of boxes: every grid pose that reaches it has
    # an obstacle point in the footprint, and the certificate says so per sector.
    rng = np.random.default_rng(3)
    cloud, target, _ = table_edge_scene(0, n=1500)
    ring = []
    for phi in np.linspace(-math.pi, math.pi, 48, endpoint=False):
        for r in np.arange(0.2, 1.3, 0.1):
            c = target[:2] + r * np.array([math.cos(phi), math.sin(phi)])
            ring.append(box_surface(rng, [*(c - 0.02), 0.0], [*(c + 0.02), 0.5], 6))
    cloud = np.vstack([cloud, *ring])
    ref = BasePoseRefiner(SHELL, MOUNT, R_B)
    result = ref.refine(target, [1.0, 0.0, 0.0], cloud, Pose2(-1.0, 0.0, 0.0), seed=0)
    assert result.status is RefinementStatus.INFEASIBLE
    cert = result.certificate
    assert cert is not None and cert.feasible == 0 and cert.poses > 1000
    assert sum(s.footprint for s in cert.sectors) > 0
    assert {s.reason for s in cert.sectors if s.poses} <= {"footprint", "shell"}
    assert "footprint" in {s.reason for s in cert.sectors}
    assert any("grid" in r for r in result.reasons)


def test_result_says_which_stage_produced_the_pose():
    cloud, target, target_pts = table_edge_scene(0)
    ref = BasePoseRefiner(SHELL, MOUNT, R_B)
    result = ref.refine(
        target, [1.0, 0.0, 0.0], cloud, Pose2(-0.6, 0.0, 0.0), target_points_world=target_pts
    )
    assert result.feasible and result.stage in ("fine", "coarse") and result.certificate is None
    # Without the swarms' penalties and J_reach they settle on infeasible poses more often; the
    # grid then decides, and says so.
    lax = BasePoseRefiner(
        SHELL,
        MOUNT,
        R_B,
        RefinerConfig(w_r=0.0, infeasible_penalty=0.0, w_c=0.0, stage1=RefinerConfig().stage1),
    )
    stages = set()
    for seed in range(6):
        r = lax.refine(
            target,
            [0.0, 1.0, 0.0],
            cloud,
            Pose2(-0.6, 0.0, 0.0),
            target_points_world=target_pts,
            seed=seed,
        )
        assert r.feasible
        stages.add(r.stage)
        if r.stage == "grid":
            assert r.certificate is not None and r.certificate.feasible > 0
    assert stages <= {"fine", "coarse", "grid"}


def test_grid_search_lists_feasible_poses_cheapest_first():
    cloud, target, target_pts = table_edge_scene(1)
    ref = BasePoseRefiner(SHELL, MOUNT, R_B)
    found = ref.grid_search(target, [1.0, 0.0, 0.0], cloud, target_points_world=target_pts)
    assert found is not None and found.poses.shape[0] == found.certificate.feasible > 0
    assert np.all(np.diff(found.costs) >= 0.0)
    obj = ref.build_objective(
        target, [1.0, 0.0, 0.0], cloud, target_points_world=target_pts, dtype="float64"
    )
    np.testing.assert_allclose(obj(found.poses[:50]), found.costs[:50], rtol=1e-12, atol=1e-12)
    assert bool(np.all(obj.target_in_shell(found.poses)))
    assert ref.grid_search([0.0, 0.0, 5.0], [1.0, 0.0, 0.0], cloud) is None  # out of reach
    # The branch and bound for the few cheapest gives the head of the full ranking.
    few = ref.grid_search(target, [1.0, 0.0, 0.0], cloud, target_points_world=target_pts, limit=7)
    assert few is not None and few.poses.shape[0] == 7
    np.testing.assert_array_equal(few.poses, found.poses[:7])
    np.testing.assert_array_equal(few.costs, found.costs[:7])
    assert few.certificate == found.certificate


@pytest.mark.parametrize(
    ("field", "value"),
    [("grid_step_m", 0.0), ("grid_step_deg", 7.0), ("grid_step_deg", -5.0), ("grid_sectors", 0)],
)
def test_bad_grid_settings_raise(field, value):
    with pytest.raises(AnchorValueError, match=field):
        RefinerConfig(**{field: value})


def literal_j(shell, mount, target, approach, points, pose, r_b, cfg):
    """Eqs. (7)-(10) point by point through Pose3 transforms: w_a (1 - d_base . d_ee) +
    w_s mean sigma(alpha (1 - d_out)) sigma(alpha (d_in - 1)) + w_c mean log(1 + exp(r_b +
    delta - |p_xy - c_b|)), over one obstacle set P (the same for both sums)."""
    T_arm_world = (Pose2(*pose).to_pose3() @ mount).inverse()
    d_ee = np.asarray(approach[:2], float) / np.linalg.norm(approach[:2])
    j_align = 1.0 - (math.cos(pose[2]) * d_ee[0] + math.sin(pose[2]) * d_ee[1])
    shell_terms, chassis_terms = [], []
    for p in points:
        q = T_arm_world.apply(p)
        s_out = 1.0 / (1.0 + math.exp(-cfg.alpha * (1.0 - float(shell.outer.distance(q)))))
        s_in = 1.0 / (1.0 + math.exp(-cfg.alpha * (float(shell.inner.distance(q)) - 1.0)))
        shell_terms.append(s_out * s_in)
        rho = math.hypot(p[0] - pose[0], p[1] - pose[1])
        chassis_terms.append(math.log1p(math.exp(r_b + cfg.delta_m - rho)))
    return (
        cfg.w_a * j_align
        + cfg.w_s * float(np.mean(shell_terms))
        + cfg.w_c * float(np.mean(chassis_terms))
    )


@settings(max_examples=8, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31 - 1))
def test_paper_configuration_is_eqs_7_to_10_point_by_point(seed):
    cfg = RefinerConfig.paper()
    assert (cfg.w_r, cfg.chassis_sharpness, cfg.grid_fallback) == (0.0, 1.0, False)
    assert cfg.infeasible_penalty == cfg.occupancy_penalty == 0.0
    rng = np.random.default_rng(seed)
    target = np.array([rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(0.5, 0.9)])
    # Obstacles above the floor, below the chassis height and away from the target and its
    # support, so that P is the same set for both sums (as Eqs. 9-10 write it).
    pts = target + rng.uniform([-1.5, -1.5, -0.45], [1.5, 1.5, -0.2], (200, 3))
    pts = pts[np.hypot(pts[:, 0] - target[0], pts[:, 1] - target[1]) > 0.3]
    approach = np.array([math.cos(rng.uniform(-3, 3)), math.sin(rng.uniform(-3, 3)), -0.3])
    obj = build_objective(target, approach, pts, SHELL, MOUNT, R_B, cfg, dtype="float64")
    assert obj.n_shell_points == obj.n_chassis_points == pts.shape[0] == obj.normalizer
    poses = np.column_stack(
        [target[:2] + rng.uniform(-1.0, 1.0, (6, 2)), rng.uniform(-math.pi, math.pi, 6)]
    )
    got = obj(poses)
    for k, pose in enumerate(poses):
        ref = literal_j(SHELL, MOUNT, target, approach, pts, pose, R_B, cfg)
        assert got[k] == pytest.approx(ref, rel=1e-9, abs=1e-12)
    assert obj.terms(poses)["reach"].min() > 0.0  # computed, but weighted by w_r = 0
    defaults = build_objective(target, approach, pts, SHELL, MOUNT, R_B, dtype="float64")
    assert not np.allclose(defaults(poses), got)
