"""The chassis footprint box: its geometry, the refiner's hard checks with it, straight legs."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anchor.alignment import BasePoseRefiner, RefinementStatus, RefinerConfig
from anchor.errors import AnchorValueError
from anchor.geometry import Pose2
from anchor.primitives.context import PrimitiveConfig
from anchor.primitives.find import occupied_within, straight_leg
from anchor.robots.go2_arx.model import robot_model
from anchor.types import FootprintBox
from anchor.world.occupancy import OccupancyGrid
from test_alignment_refine import MOUNT, R_B, SHELL, box_surface

BODY = FootprintBox(-0.38, 0.34, -0.165, 0.165)


# ---------------------------------------------------------------- the rectangle itself
def test_box_validation_names_the_bad_extents():
    with pytest.raises(AnchorValueError, match="x_min < x_max"):
        FootprintBox(0.3, -0.3, -0.1, 0.1)
    with pytest.raises(AnchorValueError, match="base origin"):
        FootprintBox(0.1, 0.5, -0.1, 0.1)
    with pytest.raises(AnchorValueError, match="finite"):
        FootprintBox(-0.3, math.nan, -0.1, 0.1)
    with pytest.raises(AnchorValueError, match="margin_m"):
        BODY.grown(-0.01)


def test_box_radii_contains_and_growth():
    assert BODY.circumradius_m == pytest.approx(math.hypot(0.38, 0.165))
    assert BODY.inradius_m == pytest.approx(0.165)
    inside = BODY.contains(np.array([[0.0, 0.0], [0.33, 0.16], [0.0, 0.3], [0.35, 0.0]]))
    assert inside.tolist() == [True, True, False, False]
    big = BODY.grown(0.03)
    assert (big.x_min, big.x_max, big.y_min, big.y_max) == pytest.approx(
        (-0.41, 0.37, -0.195, 0.195)
    )


@settings(max_examples=60, deadline=None)
@given(
    st.floats(0.05, 0.6),
    st.floats(0.05, 0.6),
    st.floats(0.05, 0.4),
    st.floats(0.05, 0.4),
    st.integers(0, 2**32 - 1),
)
def test_covering_discs_cover_the_rectangle(rear, front, right, left, seed):
    box = FootprintBox(-rear, front, -right, left)
    centres, radius = box.covering_discs()
    rng = np.random.default_rng(seed)
    p = np.column_stack(
        [rng.uniform(box.x_min, box.x_max, 500), rng.uniform(box.y_min, box.y_max, 500)]
    )
    corners = np.array([[box.x_min, box.y_min], [box.x_min, box.y_max]])
    corners = np.vstack([corners, [[box.x_max, box.y_min], [box.x_max, box.y_max]], p])
    d = np.linalg.norm(corners[:, None, :] - centres[None, :, :], axis=2).min(axis=1)
    assert np.all(d <= radius + 1e-12)
    # and they stay close to the rectangle: at most 12 % wider than its short side
    short = min(box.x_max - box.x_min, box.y_max - box.y_min)
    assert radius <= 0.5 * short * math.hypot(1.0, 0.5) + 1e-12


def test_reference_robot_has_the_published_body_rectangle():
    model = robot_model()
    assert model.footprint_box == BODY
    # the disc bounds the rectangle: what the body sweeps turning in place
    assert model.footprint_box.circumradius_m <= model.footprint_radius_m
    assert model.footprint_radius_m - model.footprint_box.circumradius_m < 0.005


# ---------------------------------------------------------------- the refiner's hard checks
def corridor_scene(seed=0, n=6000, half_gap=0.33):
    """A table x in [0, 0.8] |y| <= 0.6, top 0.72 m, target 0.1 m from its front edge; cabinets
    on both sides (|y| in [half_gap, 1.2], x in [-1.6, 0.8]) leave a corridor of 2 half_gap in
    front of it; a wall behind. A 0.8 m disc does not fit the corridor, the 0.33 m body does."""
    rng = np.random.default_rng(seed)
    target_pts = box_surface(rng, [0.07, -0.03, 0.72], [0.13, 0.03, 0.82], n // 16)
    cloud = np.vstack(
        [
            box_surface(rng, [0.0, -0.6, 0.70], [0.8, 0.6, 0.72], n // 3),
            box_surface(rng, [-1.6, half_gap, 0.0], [0.8, 1.2, 0.9], n // 4),
            box_surface(rng, [-1.6, -1.2, 0.0], [0.8, -half_gap, 0.9], n // 4),
            box_surface(rng, [1.3, -2.0, 0.0], [1.35, 2.0, 1.5], n // 8),
            np.column_stack(
                [rng.uniform(-2, 2, n // 8), rng.uniform(-2, 2, n // 8), np.zeros(n // 8)]
            ),
            target_pts,
        ]
    )
    return cloud, np.array([0.1, 0.0, 0.77]), target_pts


def test_box_hits_count_only_points_inside_the_rotated_rectangle():
    ref = BasePoseRefiner(SHELL, MOUNT, R_B, footprint_box=BODY)
    disc = BasePoseRefiner(SHELL, MOUNT, R_B)
    # obstacle points 0.3 m to the side of the chassis origin and 0.3 m ahead of it
    cloud = np.array([[0.0, 0.3, 0.3], [0.3, 0.0, 0.3], [2.0, 2.0, 0.0]])
    target = np.array([1.0, 0.0, 0.6])
    obj_box = ref.build_objective(target, [1, 0, 0], cloud, dtype="float64")
    obj_disc = disc.build_objective(target, [1, 0, 0], cloud, dtype="float64")
    poses = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, math.pi / 2], [0.0, 0.0, math.pi]])
    # heading 0: the side point is outside the box (|y| 0.3 > 0.195), the front one inside
    # heading pi/2: the side point is ahead (inside), the front one beside (outside)
    # heading pi: the front point is 0.3 m behind, inside (x_min -0.41)
    assert obj_box.footprint_hits(poses).tolist() == [1, 1, 1]
    assert obj_disc.footprint_hits(poses).tolist() == [2, 2, 2]
    far = np.array([[0.0, -0.25, 0.0]])  # side point now 0.55 m away, front one 0.39 m
    assert obj_box.footprint_hits(far).tolist() == [0]
    assert obj_disc.footprint_hits(far).tolist() == [1]


def test_the_swarm_penalty_agrees_with_the_box_hard_check():
    cloud, target, own = corridor_scene()
    ref = BasePoseRefiner(SHELL, MOUNT, R_B, RefinerConfig(dtype="float64"), footprint_box=BODY)
    obj = ref.build_objective(target, [1, 0, 0], cloud, target_points_world=own)
    rng = np.random.default_rng(3)
    X = np.column_stack(
        [rng.uniform(-1.2, 0.0, 400), rng.uniform(-0.5, 0.5, 400), rng.uniform(-0.6, 0.6, 400)]
    )
    penalty = (obj.evaluator(infeasible_cost=10.0)(X) - obj.evaluator()(X)) / 10.0
    bad = (obj.footprint_hits(X) > 0) | ~obj.target_in_shell(X)
    assert bad.any() and (~bad).any()
    assert np.allclose(penalty, bad.astype(float), atol=1e-9)


def test_a_corridor_the_disc_cannot_enter_is_feasible_for_the_box():
    cloud, target, own = corridor_scene()
    disc = BasePoseRefiner(SHELL, MOUNT, R_B)
    box = BasePoseRefiner(SHELL, MOUNT, R_B, footprint_box=BODY)
    start = Pose2(-1.8, 0.0, 0.0)
    assert not disc.refine(target, [1, 0, 0], cloud, start, target_points_world=own).feasible
    for seed in range(3):
        res = box.refine(target, [1, 0, 0], cloud, start, target_points_world=own, seed=seed)
        assert res.status is RefinementStatus.FEASIBLE and res.footprint_hits == 0
        # in the corridor, long axis along it: the body's corners clear the cabinets
        c, s = math.cos(res.pose.theta), math.sin(res.pose.theta)
        checked = box.checked_box
        assert checked is not None
        xs = [checked.x_min, checked.x_min, checked.x_max, checked.x_max]
        ys = [checked.y_min, checked.y_max, checked.y_min, checked.y_max]
        corners = np.column_stack([xs, ys])
        world_y = res.pose.y + s * corners[:, 0] + c * corners[:, 1]
        assert np.all(np.abs(world_y) < 0.33)
        assert res.pose.x < 0.0


class RecordingGrid:
    """Free where the disc lies left of x_max; records the discs asked about."""

    def __init__(self, x_max):
        self.x_max = x_max
        self.asked = []

    def footprint_free(self, centers_xy, radius_m):
        self.asked.append((np.array(centers_xy), radius_m))
        return np.asarray(centers_xy)[:, 0] + radius_m <= self.x_max


def test_box_occupancy_check_asks_for_the_covering_discs_at_each_heading():
    ref = BasePoseRefiner(SHELL, MOUNT, R_B, footprint_box=BODY)
    X = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, math.pi / 2]])
    grid = RecordingGrid(0.45)
    free = ref.footprint_free(grid, X)
    centres, radius = ref.footprint_discs(X)
    ((asked, asked_r),) = grid.asked
    assert asked_r == radius and np.allclose(asked, centres.reshape(-1, 2))
    # heading 0 the box reaches x = 0.37 (+ the discs' overhang), heading pi/2 only 0.195
    expected = (centres[:, :, 0] + radius <= 0.45).all(axis=1)
    assert free.tolist() == expected.tolist() == [False, True]
    # without a box: the disc r_b about each position, one call
    plain = BasePoseRefiner(SHELL, MOUNT, R_B)
    assert plain.footprint_free(RecordingGrid(0.5), X).tolist() == [True, True]
    assert plain.footprint_free(RecordingGrid(0.3), X).tolist() == [False, False]


def test_bad_footprint_box_argument_is_rejected():
    with pytest.raises(AnchorValueError, match="FootprintBox"):
        BasePoseRefiner(SHELL, MOUNT, R_B, footprint_box=(-0.3, 0.3, -0.1, 0.1))


# ---------------------------------------------------------------- walking straight in and out
def slot_world():
    """4 x 4 m free floor, two cabinets leaving a 0.56 m slot along x (|y - 2| < 0.28) for
    x in [2.0, 3.0]; the robot's disc is free only for x < ~1.6."""
    g = OccupancyGrid(0.05, (0.0, 0.0), (80, 80), grow=False)
    g.mark_free_disc((2.0, 2.0), 3.0)
    xs = np.linspace(2.0, 3.0, 41)
    hits = np.vstack(
        [
            np.column_stack([xs, np.full(41, 2.3), np.full(41, 0.3)]),
            np.column_stack([xs, np.full(41, 1.7), np.full(41, 0.3)]),
        ]
    )
    for _ in range(5):
        g.update(np.array([1.0, 2.0, 0.3]), hits)
    world = SimpleNamespace(grid=g, config=PrimitiveConfig(), model=robot_model())
    return world


def test_straight_leg_enters_a_slot_from_where_the_disc_is_free():
    world = slot_world()
    box = world.model.footprint_box.grown(0.03)
    goal = Pose2(2.4, 2.0, 0.0)  # in the slot, facing along it
    assert not world.grid.footprint_free(goal.xy[None], R_B)[0]
    entry = straight_leg(world, goal, box)
    assert entry is not None and entry.theta == goal.theta and abs(entry.y - 2.0) < 1e-9
    assert entry.x < goal.x and world.grid.footprint_free(entry.xy[None], R_B)[0]
    # the shortest such leg: one step shorter would leave the disc over a cabinet
    lengths = world.config.final_approach_m
    k = lengths.index(round(goal.x - entry.x, 10))
    if k > 0:
        shorter = goal.xy - np.array([lengths[k - 1], 0.0])
        assert not world.grid.footprint_free(shorter[None], R_B)[0]


def test_straight_leg_refuses_a_pose_across_the_slot():
    world = slot_world()
    box = world.model.footprint_box.grown(0.03)
    # facing across the slot, the box overlaps a cabinet along the way out
    assert straight_leg(world, Pose2(2.4, 2.0, math.pi / 2), box) is None
    # a blocked way back: a wall behind the slot's mouth
    hits = np.column_stack([np.full(41, 1.2), np.linspace(1.0, 3.0, 41), np.full(41, 0.3)])
    for _ in range(5):
        world.grid.update(np.array([1.0, 2.0, 0.3]), hits)
    assert straight_leg(world, Pose2(2.4, 2.0, 0.0), box) is None


def test_final_approach_lengths_are_validated():
    with pytest.raises(AnchorValueError, match="final_approach_m"):
        PrimitiveConfig(final_approach_m=(0.3, -0.1))
    with pytest.raises(AnchorValueError, match="final_reverse_max_m"):
        PrimitiveConfig(final_reverse_max_m=-1.0)


def test_discs_at_places_the_covering_discs_and_the_refiner_uses_them():
    centres, radius = BODY.discs_at(np.array([[1.0, 2.0, math.pi / 2]]))
    local, r = BODY.covering_discs()
    assert radius == r
    # heading pi/2: base x is world +y, base y is world -x
    assert np.allclose(centres[0], np.column_stack([1.0 - local[:, 1], 2.0 + local[:, 0]]))
    ref = BasePoseRefiner(SHELL, MOUNT, R_B, footprint_box=BODY)
    X = np.array([[0.3, -0.2, 0.7], [1.0, 1.0, -2.0]])
    got, got_r = ref.footprint_discs(X)
    want, want_r = BODY.grown(0.03).discs_at(X)
    assert got_r == want_r and np.array_equal(got, want)


def test_occupied_within_takes_one_centre_or_many():
    world = slot_world()
    grid = world.grid
    assert occupied_within(grid, np.array([2.5, 2.0]), 0.2) is False
    assert occupied_within(grid, np.array([2.5, 2.0]), 0.35) is True
    many = np.array([[0.5, 0.5], [2.5, 2.0]])
    assert occupied_within(grid, many, 0.35) is True
    assert occupied_within(grid, many[:1], 0.35) is False
    assert occupied_within(grid, np.zeros((0, 2)), 1.0) is False
