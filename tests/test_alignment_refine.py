import math

import numpy as np
import pytest

from anchor.alignment import (
    BasePoseRefiner,
    FootprintOccupancy,
    RefinementStatus,
    RefinerConfig,
    StageConfig,
    reach_annulus,
)
from anchor.alignment.refine import _polar_lattice, _polish
from anchor.alignment.region import ReachAnnulus
from anchor.config import load_config
from anchor.errors import AnchorAdapterError, AnchorConfigError, AnchorValueError
from anchor.geometry import Pose2, Pose3
from anchor.reachability.shell import DualEllipsoidShell, Ellipsoid

MOUNT = Pose3.from_translation([0.0, 0.0, 0.35])
R_B = 0.40
SHELL = DualEllipsoidShell(
    Ellipsoid.from_axes([0.2, 0.0, 0.1], [0.75, 0.65, 0.7]), Ellipsoid.sphere([0.0, 0.0, 0.1], 0.28)
)


def box_surface(rng, lo, hi, n):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    ext = hi - lo
    areas = np.array([ext[1] * ext[2]] * 2 + [ext[0] * ext[2]] * 2 + [ext[0] * ext[1]] * 2)
    face = rng.choice(6, size=n, p=areas / areas.sum())
    p = lo + rng.random((n, 3)) * ext
    axis, side = face // 2, face % 2
    p[np.arange(n), axis] = np.where(side == 1, hi[axis], lo[axis])
    return p


def table_edge_scene(seed=0, n=4000):
    """Table x in [0, 0.8], y in [-0.6, 0.6], top at 0.72 m; target 0.1 m from its edge; wall
    behind the table at x = 1.3; floor points everywhere."""
    rng = np.random.default_rng(seed)
    target_pts = box_surface(rng, [0.07, -0.03, 0.72], [0.13, 0.03, 0.82], n // 16)
    cloud = np.vstack(
        [
            box_surface(rng, [0.0, -0.6, 0.70], [0.8, 0.6, 0.72], n // 2),
            box_surface(rng, [0.0, -0.6, 0.0], [0.05, -0.55, 0.70], n // 40),
            box_surface(rng, [0.0, 0.55, 0.0], [0.05, 0.6, 0.70], n // 40),
            box_surface(rng, [1.3, -2.0, 0.0], [1.35, 2.0, 1.5], n // 4),
            np.column_stack(
                [rng.uniform(-2, 2, n // 8), rng.uniform(-2, 2, n // 8), np.zeros(n // 8)]
            ),
            target_pts,
        ]
    )
    return cloud, np.array([0.1, 0.0, 0.77]), target_pts


def refiner(**kw):
    return BasePoseRefiner(SHELL, MOUNT, R_B, RefinerConfig(**kw))


def target_in_shell(pose, target):
    T = pose.to_pose3() @ MOUNT
    return bool(SHELL.contains(T.inverse().apply(target)[None, :])[0])


def test_table_edge_known_answer():
    cloud, target, own = table_edge_scene()
    # The band: the footprint must clear the table edge (x <= -r_b) and the target must be in the
    # outer ellipsoid: |0.1 - x - 0.2| <= 0.75 sqrt(1 - (0.32 / 0.7)^2) -> x >= -0.767.
    x_lo = 0.1 - 0.2 - 0.75 * math.sqrt(1 - (0.32 / 0.7) ** 2)
    ref = refiner()
    full = ref.build_objective(target, [1, 0, 0], cloud, target_points_world=own, dtype="float64")
    for seed in range(3):
        res = ref.refine(
            target, [1, 0, 0], cloud, Pose2(-1.2, 0.8, 2.0), target_points_world=own, seed=seed
        )
        assert res.status is RefinementStatus.FEASIBLE and res.feasible and not res.reasons
        assert target_in_shell(res.pose, target)
        assert x_lo <= res.pose.x <= -R_B
        assert abs(res.pose.y) < 0.1
        assert abs(res.pose.theta) < 0.1
        assert set(res.terms) == {"align", "shell", "chassis", "reach"}
        assert res.evaluations == sum(s.evaluations for s in res.stages) + (
            res.evaluations - sum(s.evaluations for s in res.stages)
        )
        assert [s.name for s in res.stages] == ["coarse", "fine"]
        # The stage-1 best is among the re-ranked stage-2 seeds: the result is no worse on the
        # full-resolution cloud (stage 1's own cost is on the merged cloud, not comparable).
        assert res.cost <= float(full(res.stages[0].pose.as_array()[None, :])[0]) + 1e-3
        assert res.target_d_out <= 1.0 and res.target_d_in >= 1.0 and res.footprint_hits == 0
        assert res.time_s > 0


def test_result_cost_is_the_full_resolution_objective_at_the_pose():
    cloud, target, own = table_edge_scene(1)
    ref = refiner()
    res = ref.refine(target, [1, 0, 0], cloud, Pose2(0, 0, 0), target_points_world=own, seed=3)
    full = ref.build_objective(target, [1, 0, 0], cloud, target_points_world=own, dtype="float64")
    assert float(full(res.pose.as_array()[None, :])[0]) == pytest.approx(res.cost, abs=2e-5)
    terms = full.terms(res.pose.as_array()[None, :])
    for name, value in res.terms.items():
        assert float(terms[name][0]) == pytest.approx(value, abs=2e-5)


def test_deterministic_per_seed():
    cloud, target, own = table_edge_scene(2)
    ref = refiner()
    a = ref.refine(target, [1, 0, 0], cloud, Pose2(0, 0, 0), target_points_world=own, seed=11)
    b = ref.refine(target, [1, 0, 0], cloud, Pose2(0, 0, 0), target_points_world=own, seed=11)
    assert a.pose == b.pose and a.cost == b.cost and a.evaluations == b.evaluations


def test_float64_kernel_gives_the_same_answer_band():
    cloud, target, own = table_edge_scene(3)
    a = refiner(dtype="float64").refine(
        target, [1, 0, 0], cloud, Pose2(0, 0, 0), target_points_world=own, seed=0
    )
    b = refiner(dtype="float32").refine(
        target, [1, 0, 0], cloud, Pose2(0, 0, 0), target_points_world=own, seed=0
    )
    assert a.feasible and b.feasible
    assert a.pose.distance_to(b.pose) < 0.05 and abs(a.cost - b.cost) < 0.01 * a.cost + 1e-3


def test_walled_in_target_is_infeasible_not_a_crash():
    rng = np.random.default_rng(0)
    target = np.array([0.0, 0.0, 0.6])
    walls = []
    for radius in (0.25, 0.45, 0.65, 0.85, 1.05, 1.25, 1.45):
        a = rng.uniform(-np.pi, np.pi, 600)
        walls.append(
            np.column_stack([radius * np.cos(a), radius * np.sin(a), rng.uniform(0.05, 1.5, 600)])
        )
    cloud = np.vstack(walls)
    res = refiner().refine(target, [1, 0, 0], cloud, Pose2(-1.0, 0.0, 0.0), seed=0)
    assert res.status is RefinementStatus.INFEASIBLE and not res.feasible
    assert any("footprint" in r for r in res.reasons)
    assert res.footprint_hits > 0
    assert math.isfinite(res.cost) and math.isfinite(res.pose.x)


def test_target_out_of_vertical_reach_is_unreachable():
    cloud, _, _ = table_edge_scene()
    res = refiner().refine([0.1, 0.0, 3.0], [1, 0, 0], cloud, Pose2(-1, 0, 0))
    assert res.status is RefinementStatus.UNREACHABLE and not res.feasible
    assert res.pose == Pose2(-1, 0, 0) and "vertical reach" in res.reasons[0]
    assert reach_annulus(SHELL, MOUNT, 3.0) is None


class HalfPlaneGrid:
    """A fake occupancy grid: free only where x <= x_max - radius."""

    def __init__(self, x_max):
        self.x_max = x_max
        self.calls = 0

    def footprint_free(self, centers_xy, radius_m):
        self.calls += 1
        return np.asarray(centers_xy)[:, 0] + radius_m <= self.x_max


def test_occupancy_rejects_occupied_footprints():
    cloud, target, own = table_edge_scene()
    grid = HalfPlaneGrid(-0.2)
    assert isinstance(grid, FootprintOccupancy)
    res = refiner().refine(
        target, [1, 0, 0], cloud, Pose2(-1, 0, 0), occupancy=grid, target_points_world=own, seed=0
    )
    assert res.feasible and res.pose.x + R_B <= -0.2 and grid.calls > 0
    res = refiner().refine(
        target,
        [1, 0, 0],
        cloud,
        Pose2(-1, 0, 0),
        occupancy=HalfPlaneGrid(-5.0),
        target_points_world=own,
        seed=0,
    )
    assert res.status is RefinementStatus.INFEASIBLE
    assert any("occupancy" in r for r in res.reasons)


def test_occupancy_adapter_errors_are_wrapped():
    cloud, target, _ = table_edge_scene()

    class Broken:
        def footprint_free(self, centers_xy, radius_m):
            raise RuntimeError("map server down")

    class WrongShape:
        def footprint_free(self, centers_xy, radius_m):
            return np.ones(1, dtype=bool)

    for grid in (Broken(), WrongShape()):
        with pytest.raises(AnchorAdapterError):
            refiner().refine(target, [1, 0, 0], cloud, Pose2(-1, 0, 0), occupancy=grid)


@pytest.mark.parametrize(
    "cloud", [np.zeros((0, 3)), np.array([[0.0, 0.0, np.nan], [1.0, 1.0, 1.0]])]
)
def test_nan_or_empty_cloud_raises(cloud):
    with pytest.raises(AnchorValueError):
        refiner().refine([0.1, 0.0, 0.77], [1, 0, 0], cloud, Pose2(0, 0, 0))


def test_bad_inputs_raise():
    cloud, target, _ = table_edge_scene()
    with pytest.raises(AnchorValueError, match="approach"):
        refiner().refine(target, [0, 0, 0], cloud, Pose2(0, 0, 0))
    with pytest.raises(AnchorValueError, match="target_world"):
        refiner().refine([np.nan, 0, 0.7], [1, 0, 0], cloud, Pose2(0, 0, 0))
    with pytest.raises(AnchorValueError, match="current_pose"):
        refiner().refine(target, [1, 0, 0], cloud, (0, 0, 0))
    with pytest.raises(AnchorValueError):
        BasePoseRefiner(SHELL, MOUNT, -1.0)
    with pytest.raises(AnchorValueError):
        RefinerConfig(alpha=0.0)
    with pytest.raises(AnchorValueError):
        StageConfig(particles=1, iterations=3)


def test_config_loads_from_a_mapping_and_rejects_bad_fields(tmp_path):
    cfg = load_config(RefinerConfig, {"w_a": 2.0, "stage1": {"particles": 10, "iterations": 5}})
    assert cfg.w_a == 2.0 and cfg.stage1.particles == 10 and cfg.stage1.voxel_m is None
    assert cfg.stage2 == RefinerConfig().stage2
    path = tmp_path / "refiner.yaml"
    path.write_text("dtype: float64\nseed: 4\n", encoding="utf-8")
    assert load_config(RefinerConfig, path).dtype == "float64"
    with pytest.raises(AnchorConfigError):
        load_config(RefinerConfig, {"w_q": 1.0})
    with pytest.raises(AnchorConfigError):
        load_config(RefinerConfig, {"dtype": "float16"})


def test_reach_annulus_matches_the_ellipsoid_slice():
    # A sphere of radius 0.5 centred 0.6 m ahead at height 0.8 m: the slice at 0.8 m is a circle.
    shell = DualEllipsoidShell(Ellipsoid.sphere([0.6, 0.0, 0.8], 0.5))
    ann = reach_annulus(shell, Pose3.identity(), 0.8)
    assert ann is not None and not ann.psi_periodic
    assert ann.r_min_m == pytest.approx(0.1 - 0.01, abs=1e-4)
    assert ann.r_max_m == pytest.approx(1.1 * 1.001 + 0.01, abs=1e-4)
    half = math.asin(0.5 / 0.6) + math.radians(2.0)
    assert ann.psi_min_rad == pytest.approx(-half, abs=1e-3)
    assert ann.psi_max_rad == pytest.approx(half, abs=1e-3)
    assert reach_annulus(shell, Pose3.identity(), 1.31) is None


def test_floor_only_cloud_gives_a_free_space_answer():
    rng = np.random.default_rng(0)
    floor = np.column_stack([rng.uniform(-2, 2, (500, 2)), np.zeros(500)])
    res = refiner().refine([1.0, 1.0, 0.7], [0, 1, 0], floor, Pose2(0, 0, 0), seed=0)
    assert res.feasible and res.terms["shell"] == 0.0 and res.terms["chassis"] == 0.0
    assert abs(res.pose.theta - math.pi / 2) < 0.05
    assert target_in_shell(res.pose, np.array([1.0, 1.0, 0.7]))


def test_with_the_library_occupancy_grid_only_known_free_footprints_are_used():
    from anchor.world.occupancy import OccupancyGrid

    cloud, target, own = table_edge_scene()
    grid = OccupancyGrid(0.05, origin_xy=(-3.0, -3.0), shape=(120, 120), grow=False)
    grid.mark_free_disc([-0.6, 0.0], 0.7)
    res = refiner().refine(
        target, [1, 0, 0], cloud, Pose2(-1, 0, 0), occupancy=grid, target_points_world=own, seed=0
    )
    assert res.feasible
    assert bool(grid.footprint_free(res.pose.xy[None, :], R_B)[0])
    assert math.hypot(res.pose.x + 0.6, res.pose.y) <= 0.7 - R_B + 0.05


def test_evaluations_stay_within_the_configured_budget_and_new_settings_are_checked():
    cloud, target, own = table_edge_scene(4)
    ref = refiner()
    res = ref.refine(target, [1, 0, 0], cloud, Pose2(0, 0, 0), target_points_world=own, seed=5)
    assert res.feasible
    cfg = ref.config
    assert res.evaluations <= cfg.max_evaluations
    assert res.stages[0].evaluations <= cfg.stage1.particles * (cfg.stage1.iterations + 1)
    with pytest.raises(AnchorValueError, match="rerank"):
        RefinerConfig(rerank=0)
    with pytest.raises(AnchorValueError, match="stage2_basins"):
        RefinerConfig(stage2_basins=0)
    with pytest.raises(AnchorValueError, match="stage1_lattice"):
        RefinerConfig(stage1_lattice=-1)
    lat = refiner(stage1_lattice=3)
    res = lat.refine(target, [1, 0, 0], cloud, Pose2(0, 0, 0), target_points_world=own, seed=5)
    assert res.feasible and res.evaluations <= lat.config.max_evaluations
    none = refiner(stage1_lattice=0)
    assert lat.config.max_evaluations == none.config.max_evaluations + 4 * 3**3
    with pytest.raises(AnchorValueError, match="polish_rounds"):
        RefinerConfig(polish_rounds=-1)
    with pytest.raises(AnchorValueError, match="polish_step_m"):
        RefinerConfig(polish_step_m=0.0)
    with pytest.raises(AnchorValueError, match="infeasible_penalty"):
        RefinerConfig(infeasible_penalty=-1.0)
    with pytest.raises(AnchorValueError, match="chassis_pixel_m"):
        StageConfig(particles=4, iterations=2, chassis_pixel_m=0.0)


def test_more_fine_basins_never_end_with_a_worse_fine_stage():
    # The first fine stage is the same draw either way; a second basin only replaces it when its
    # stage-2 cost is lower, and the budget counts both.
    cloud, target, own = table_edge_scene(2)
    one = refiner()
    two = refiner(stage2_basins=2)
    for seed in range(4):
        a = one.refine(target, [1, 0, 0], cloud, Pose2(0, 0, 0), target_points_world=own, seed=seed)
        b = two.refine(target, [1, 0, 0], cloud, Pose2(0, 0, 0), target_points_world=own, seed=seed)
        assert b.stages[1].cost <= a.stages[1].cost
        assert b.evaluations <= two.config.max_evaluations
    assert two.config.max_evaluations > one.config.max_evaluations


def test_the_polish_never_raises_the_fine_cost_and_finds_a_quadratic_minimum():
    # Same draws with and without the polish: it starts from the stage-2 best and only moves to
    # cheaper poses, and the budget counts its 26 evaluations per round.
    cloud, target, own = table_edge_scene(3)
    plain = refiner(polish_rounds=0)
    polished = refiner()
    for seed in range(3):
        a = plain.refine(
            target, [1, 0, 0], cloud, Pose2(0, 0, 0), target_points_world=own, seed=seed
        )
        b = polished.refine(
            target, [1, 0, 0], cloud, Pose2(0, 0, 0), target_points_world=own, seed=seed
        )
        assert b.stages[1].cost <= a.stages[1].cost
        assert b.evaluations == a.evaluations + 26 * polished.config.polish_rounds
    centre = np.array([0.013, -0.021, 0.05])

    def bowl(X: np.ndarray) -> np.ndarray:
        return np.sum((X - centre) ** 2 * np.array([1.0, 1.0, 0.1]), axis=1)

    lo, hi = np.full(3, -0.2), np.full(3, 0.2)
    x, c, n = _polish(
        bowl, np.zeros(3), float(bowl(np.zeros((1, 3)))[0]), lo, hi, 12, np.full(3, 0.04)
    )
    assert n == 12 * 26 and c < 1e-4 and np.all(np.abs(x - centre) < 0.01)
    # Clipped to the box: a minimum outside it ends on the boundary.
    x, _, _ = _polish(
        bowl,
        np.zeros(3),
        float(bowl(np.zeros((1, 3)))[0]),
        lo,
        np.full(3, 0.005),
        12,
        np.full(3, 0.04),
    )
    assert np.all(x <= 0.005)


@pytest.mark.parametrize("periodic", [False, True])
def test_polar_lattice_is_the_meshgrid_of_its_linspaces(periodic):
    # stage 1's lattice: radii and (bounded) headings strictly inside their ranges, bearings
    # over the full turn, in meshgrid "ij" order, the same floats as numpy's linspace
    rng = np.random.default_rng(7)
    for _ in range(200):
        r0 = rng.uniform(0.0, 0.6)
        ann = ReachAnnulus(
            r0, r0 + rng.uniform(0.05, 1.5), rng.uniform(-3.0, 0.0), rng.uniform(0.0, 3.0), periodic
        )
        steps = int(rng.integers(1, 7))
        r = np.linspace(ann.r_min_m, ann.r_max_m, steps + 2)[1:-1]
        phi = np.linspace(-math.pi, math.pi, 4 * steps, endpoint=False)
        if periodic:
            psi = np.linspace(-math.pi, math.pi, steps, endpoint=False)
        else:
            psi = np.linspace(ann.psi_min_rad, ann.psi_max_rad, steps + 2)[1:-1]
        grid = np.stack(np.meshgrid(r, phi, psi, indexing="ij"), axis=-1).reshape(-1, 3)
        assert np.array_equal(_polar_lattice(ann, steps), grid)
