"""RefinerConfig.backend: the numpy path unchanged, the numba path (the ``fast`` extra) equivalent."""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from alignment_scenes import R_B, make_scene, scene_refiner

from anchor.alignment import RefinerConfig, StageConfig
from anchor.alignment import backend as backend_mod
from anchor.alignment.pso import ParticleSwarm
from anchor.alignment.refine import _STENCIL, _polish
from anchor.errors import AnchorDependencyError, AnchorValueError

REFERENCE = json.loads(
    (Path(__file__).parent / "data" / "alignment_numpy_reference.json").read_text()
)
"""``refine`` results of the benchmark's scenes (2 000 points) from the numpy code before the
backend option existed (commit fdf354a): pose, cost, stage, feasibility, evaluations."""


STAGE1_0P3 = StageConfig(particles=256, iterations=6, voxel_m=0.3, chassis_pixel_m=0.15, patience=3)
"""Stage 1 as the stored results were made (the default voxel was 0.3 m until 2026-12-20)."""


def _refiner(family, **kw):
    # the stored results were made with random stage-1 starts only (stage1_lattice = 0) and
    # stage 1 on 0.3 m voxels
    kw.setdefault("stage1_lattice", 0)
    kw.setdefault("stage1", STAGE1_0P3)
    return scene_refiner(family, RefinerConfig(**kw))


def _refine(ref, case):
    sc = make_scene(case["seed"], case["points"], case["family"])
    return sc.refine(ref, seed=case["seed"] - 1000)


@pytest.mark.parametrize("backend", ["auto", "numpy"])
def test_numpy_backend_reproduces_the_stored_results(backend):
    # stored from the numpy path before the numba backend existed; on the AMD EPYC machine
    # they agree bit for bit, the tolerance allows another CPU's float32 SIMD rounding
    refiners = {}
    for case in REFERENCE:
        fam = case["family"]
        ref = refiners.setdefault(fam, _refiner(fam, backend=backend))
        r = _refine(ref, case)
        np.testing.assert_allclose(r.pose.as_array(), case["pose"], rtol=0, atol=1e-6)
        assert r.cost == pytest.approx(case["cost"], rel=1e-6), case
        assert r.stage == case["stage"] and r.feasible == case["feasible"], case


def test_backend_option_is_validated():
    with pytest.raises(AnchorValueError, match="backend"):
        RefinerConfig(backend="cuda")
    with pytest.raises(AnchorValueError, match="float32"):
        RefinerConfig(backend="numba", dtype="float64")
    assert backend_mod.resolve("auto") == "numpy"


def test_numba_backend_without_numba_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "numba", None)  # import numba raises ImportError
    assert not backend_mod.numba_available()
    with pytest.raises(AnchorDependencyError, match=r"anchor-robotics\[fast\]"):
        _refiner("synthetic", backend="numba")


# ----------------------------------------------------------------------------- numba path
@pytest.fixture(scope="module")
def objectives():
    pytest.importorskip("numba")
    out = []
    for family, seed in (("synthetic", 1003), ("table_edge", 1001), ("narrow_gap", 1004)):
        ref = _refiner(family)
        sc = make_scene(seed, 2000, family)
        full, ann = sc.objective(ref)
        out += [(full, ann, sc), (full.coarsened(0.3, 0.15), ann, sc)]
    return out


def _poses(ann, sc, n=128, seed=0):
    rng = np.random.default_rng(seed)
    r = rng.uniform(ann.r_min_m, ann.r_max_m, n)
    phi = rng.uniform(-math.pi, math.pi, n)
    theta = rng.uniform(-math.pi, math.pi, n)
    return np.column_stack(
        [sc.target[0] + r * np.cos(phi), sc.target[1] + r * np.sin(phi), theta]
    ), np.column_stack([r, phi, rng.uniform(-1.0, 1.0, n)])


@pytest.mark.parametrize("infeasible", [0.0, 10.0])
def test_compiled_kernel_matches_the_numpy_kernel(objectives, infeasible):
    for obj, ann, sc in objectives:
        X, R = _poses(ann, sc)
        for rows, polar in ((X, False), (R, True)):
            ref = obj.evaluator(polar=polar, infeasible_cost=infeasible)(rows)
            got = backend_mod.compiled_evaluator(obj, polar=polar, infeasible_cost=infeasible)(rows)
            exact = obj.with_dtype("float64").evaluator(polar=polar)(rows)
            # Float32 rounding of both kernels (the reported float32 error is ~3e-5).
            np.testing.assert_allclose(got, ref, rtol=0, atol=2e-5)
            if infeasible:  # the same hard-check verdicts
                assert np.array_equal(ref - exact > 1.0, got - exact > 1.0)


@pytest.mark.parametrize("infeasible", [0.0, 10.0])
def test_bounded_kernel_is_exact_below_its_bound_and_above_it_otherwise(objectives, infeasible):
    # the swarms' early exit: J itself (bit for bit) where J < bound, a value >= bound elsewhere
    jit = backend_mod.load_jit()
    pruned = 0
    for obj, ann, sc in objectives:
        X, R = _poses(ann, sc, n=256)
        kp = backend_mod.kernel_params(obj)
        for rows, polar in ((X, False), (R, True)):
            exact = np.empty(rows.shape[0])
            jit.fused_cost(rows, polar, kp, infeasible, exact)
            bound = np.random.default_rng(1).permutation(exact)  # about half below, half above
            got = np.empty(rows.shape[0])
            jit.bounded_cost(rows, polar, kp, infeasible, bound, got)
            below = exact < bound
            assert np.array_equal(got[below], exact[below])
            assert np.all(got[~below] >= bound[~below]) and np.all(got <= exact)
            pruned += int(np.count_nonzero(got < exact))
    assert pruned > 0  # the early exit ran


def test_compiled_swarm_and_polish_replay_the_numpy_loops_exactly(objectives):
    obj, ann, sc = objectives[2]  # robot shell, footprint box
    lo = np.array([sc.target[0] - ann.r_max_m, sc.target[1] - ann.r_max_m, -math.pi])
    hi = np.array([sc.target[0] + ann.r_max_m, sc.target[1] + ann.r_max_m, math.pi])
    cost = backend_mod.compiled_evaluator(obj, infeasible_cost=10.0)
    swarm = ParticleSwarm(particles=24, iterations=12, patience=4)
    init = _poses(ann, sc, 5)[0]
    a = swarm.minimize(cost, lo, hi, periodic_dims=(2,), seed=np.random.default_rng(3), init=init)
    b = backend_mod.compiled_minimize(
        swarm,
        obj,
        lo,
        hi,
        infeasible_cost=10.0,
        periodic_dims=(2,),
        seed=np.random.default_rng(3),
        init=init,
    )
    assert np.array_equal(a.x, b.x) and a.cost == b.cost
    assert np.array_equal(a.personal_best_x, b.personal_best_x)
    assert np.array_equal(a.history, b.history)
    assert (a.iterations, a.evaluations, a.stop_reason) == (
        b.iterations,
        b.evaluations,
        b.stop_reason,
    )
    step = np.array([0.04, 0.04, math.radians(4.0)])
    pa = _polish(cost, a.x, a.cost, lo, hi, 6, step)
    pb = backend_mod.compiled_polish(obj, 10.0, a.x, a.cost, lo, hi, 6, step, _STENCIL)
    assert np.array_equal(pa[0], pb[0]) and pa[1:] == pb[1:]
    assert pa[1] <= a.cost


def test_numba_backend_makes_the_same_decisions_on_the_stored_scenes(objectives):
    refiners = {}
    for case in REFERENCE:
        fam = case["family"]
        ref = refiners.setdefault(fam, _refiner(fam, backend="numba"))
        r = _refine(ref, case)
        assert r.feasible == case["feasible"] and r.stage == case["stage"], case
        d = np.abs(r.pose.as_array() - np.array(case["pose"]))
        d[2] = abs((d[2] + math.pi) % (2 * math.pi) - math.pi)
        assert d.max() <= 1e-6, (case, d)


@pytest.mark.parametrize("lattice, basins", [(0, 1), (4, 1), (4, 2)])
def test_compiled_stages_replay_the_numpy_refinement(lattice, basins):
    # one compiled call for stage 1 (with its lattice), the re-ranking, the stage-2 crop and
    # swarm and the polish: the same stage results, crop and pose as the numpy sequence
    pytest.importorskip("numba")
    for family, seed in (("synthetic", 1009), ("table_edge", 1001), ("narrow_gap", 1002)):
        sc = make_scene(seed, 2000, family)
        a, b = (
            sc.refine(
                _refiner(family, backend=name, stage1_lattice=lattice, stage2_basins=basins),
                seed=seed,
            )
            for name in ("numpy", "numba")
        )
        assert a.feasible == b.feasible and a.stage == b.stage
        assert a.evaluations == b.evaluations
        np.testing.assert_allclose(b.pose.as_array(), a.pose.as_array(), rtol=0, atol=1e-6)
        assert b.cost == pytest.approx(a.cost, rel=1e-6)
        for sa, sb in zip(a.stages, b.stages, strict=True):
            assert (sa.iterations, sa.evaluations, sa.stop_reason) == (
                sb.iterations,
                sb.evaluations,
                sb.stop_reason,
            )
            assert (sa.n_shell_points, sa.n_chassis_points) == (
                sb.n_shell_points,
                sb.n_chassis_points,
            )
            np.testing.assert_allclose(sb.pose.as_array(), sa.pose.as_array(), rtol=0, atol=1e-6)
            assert sb.cost == pytest.approx(sa.cost, abs=2e-5)
            np.testing.assert_allclose(sb.particles_xy, sa.particles_xy, rtol=0, atol=1e-6)


def test_compiled_stages_check_their_inputs():
    pytest.importorskip("numba")
    case = next(c for c in REFERENCE if c["family"] == "synthetic")
    sc = make_scene(case["seed"], case["points"], "synthetic")
    ref = _refiner("synthetic", backend="numba")
    cfg = ref.config
    full, ann = sc.objective(ref)
    lo = np.array([ann.r_min_m, -math.pi, ann.psi_min_rad])
    hi = np.array([ann.r_max_m, math.pi, ann.psi_max_rad])
    s1 = ParticleSwarm(particles=16, iterations=2, patience=2)
    args = (full, full, lo, hi, (1,), np.tile((lo + hi) / 2, (15, 1)), None, sc.target[:2])
    rest = (np.array([0.15, 0.15, 0.175]), np.array([0.04, 0.04, 0.07]), _STENCIL, cfg)
    with pytest.raises(AnchorValueError, match="one row per stage-1 particle"):
        backend_mod.compiled_stages(s1, s1, *args, *rest, np.random.default_rng(0))
    other = ParticleSwarm(particles=8, iterations=2, velocity_clamp=0.5)
    good = (*args[:5], np.tile((lo + hi) / 2, (16, 1)), *args[6:])
    with pytest.raises(AnchorValueError, match="share inertia"):
        backend_mod.compiled_stages(s1, other, *good, *rest, np.random.default_rng(0))


@pytest.mark.parametrize("family", ["synthetic", "table_edge", "narrow_gap", "chairs"])
def test_compiled_split_gives_the_numpy_point_sets(family):
    pytest.importorskip("numba")
    from anchor.alignment.points import prepare_cloud

    cfg = RefinerConfig()
    for seed in (1000, 1001, 1002):
        sc = make_scene(seed, 2000, family)
        for own in (sc.target_points, None):
            a = prepare_cloud(sc.target, sc.approach, sc.cloud, cfg, target_points_world=own)
            b = backend_mod.compiled_prepare(
                sc.target, sc.approach, sc.cloud, cfg, target_points_world=own
            )
            assert np.array_equal(a.shell_local, b.shell_local)
            assert np.array_equal(a.chassis_local, b.chassis_local)
            assert a.stats == b.stats and a.normalizer == b.normalizer
            assert np.array_equal(a.approach_world, b.approach_world)
            assert a.stats["target"] > 0


@pytest.mark.parametrize("family", ["synthetic", "narrow_gap"])
def test_compiled_voxels_give_the_numpy_merge(family):
    # stage 1's merged cloud: the same centroids and weights bit for bit (0.01 m voxels take
    # the numpy function's sorting case, which the compiled merge hands back to it)
    pytest.importorskip("numba")
    from anchor.alignment.points import _weighted_voxels

    for seed in (1000, 1004):
        sc = make_scene(seed, 2000, family)
        full, _ = sc.objective(_refiner(family))
        rng = np.random.default_rng(seed)
        for pts in (full._shell_pts, full._chassis_pts):
            w = rng.uniform(0.5, 2.0, pts.shape[0])
            for voxel, planar in ((0.4, False), (0.15, True), (0.01, False)):
                a = _weighted_voxels(pts, w, voxel, planar)
                b = backend_mod.compiled_voxels(pts, w, voxel, planar)
                assert a[0].shape[0] < pts.shape[0] or voxel == 0.01
                assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


@pytest.mark.parametrize("family", ["synthetic", "table_edge", "narrow_gap"])
def test_compiled_objective_is_the_numpy_objective(family):
    # the full-resolution objective over the annulus: the same crop, points and features
    pytest.importorskip("numba")
    from anchor.alignment.points import CropRegion, prepare_cloud

    ref = _refiner(family)
    for seed in (1000, 1002, 1005):
        sc = make_scene(seed, 2000, family)
        full, ann = sc.objective(ref)
        prep = prepare_cloud(
            sc.target, sc.approach, sc.cloud, ref.config, target_points_world=sc.target_points
        )
        region = CropRegion((float(sc.target[0]), float(sc.target[1])), ann.r_max_m)
        got = backend_mod.compiled_objective(
            prep, ref.shell, ref.T_base_armbase, ref.footprint_radius_m, ref.config, region,
            ref.checked_box,
        )  # fmt: skip
        assert 0 < got.n_shell_points < prep.shell_local.shape[0]  # the crop dropped points
        assert got.stats == full.stats and got.normalizer == full.normalizer
        for a, b in (
            (full._shell_pts, got._shell_pts),
            (full._chassis_pts, got._chassis_pts),
            (full._shell_feat, got._shell_feat),
            (full._chassis_feat, got._chassis_feat),
        ):
            assert a.shape == b.shape and np.array_equal(a, b)


class _HalfPlane:
    """Occupancy double: free where the footprint disc lies left of ``x_max`` (Python-side)."""

    def __init__(self, x_max):
        self.x_max = x_max

    def footprint_free(self, centers_xy, radius_m):
        return np.asarray(centers_xy)[:, 0] + radius_m <= self.x_max


def test_numba_backend_with_an_occupancy_grid_matches_numpy():
    pytest.importorskip("numba")
    case = next(c for c in REFERENCE if c["family"] == "synthetic")
    sc = make_scene(case["seed"], case["points"], "synthetic")
    grid = _HalfPlane(float(sc.target[0]) + 0.2)
    got = []
    for name in ("numpy", "numba"):
        r = sc.refine(_refiner("synthetic", backend=name), occupancy=grid, seed=1)
        got.append(r)
    a, b = got
    assert a.feasible == b.feasible and a.stage == b.stage
    assert np.allclose(a.pose.as_array(), b.pose.as_array(), atol=1e-6, rtol=0)
    assert a.feasible and a.pose.x + R_B <= grid.x_max + 1e-9
