"""The shared navigation helpers: goal tolerance and driving in legs into unknown space."""

import numpy as np
import pytest

from anchor.geometry import Pose2
from anchor.primitives.find import _replan_cut, clear_goal
from anchor.world.occupancy import OccupancyGrid


def walled_grid():
    """4 x 4 m, 5 cm cells, all free, with a wall along x = 3.0 m for y in [1, 3]."""
    g = OccupancyGrid(0.05, (0.0, 0.0), (80, 80), grow=False)
    g.mark_free_disc((2.0, 2.0), 3.0)
    hits = np.column_stack([np.full(41, 3.02), np.linspace(1.0, 3.0, 41), np.full(41, 0.3)])
    for _ in range(5):  # from confidently free (l_min) to occupied
        g.update(np.array([1.0, 2.0, 0.3]), hits)
    return g


def test_clear_goal_moves_a_goal_out_of_the_inflation_to_the_nearest_clear_cell():
    g = walled_grid()
    assert g.is_occupied([[3.02, 2.0]]).all()
    start = Pose2(1.0, 2.0, 0.0)
    goal = Pose2(2.8, 2.0, 0.3)
    info: dict[str, object] = {}
    moved = clear_goal(g, start, goal, 0.4, info)
    occupied = g.cell_to_world(np.argwhere(g.occupied_mask()))
    clearance = float(np.min(np.linalg.norm(occupied - moved.xy[None], axis=1)))
    assert clearance > 0.4
    assert moved.theta == goal.theta
    # the nearest such cell: about 0.2-0.3 m back from the wall side, not anywhere farther
    assert 0.15 <= float(info["goal_adjusted_m"]) <= 0.35
    assert abs(moved.y - 2.0) < 0.1
    # a goal already clear is returned as it is
    clear = Pose2(1.5, 2.0, 0.0)
    assert clear_goal(g, start, clear, 0.4, {}) is clear


def test_clear_goal_gives_up_beyond_its_tolerance():
    g = walled_grid()
    goal = Pose2(3.0, 2.0, 0.0)  # on the wall: nothing clear within 5 cm
    assert clear_goal(g, Pose2(1.0, 2.0, 0.0), goal, 0.4, {}, tolerance_m=0.05) is goal


def test_replan_cut_stops_short_of_unknown_space_far_ahead():
    g = OccupancyGrid(0.05, (0.0, 0.0), (80, 80), grow=False)
    g.mark_free_disc((1.0, 2.0), 1.0)  # known free: a disc of 1 m; the rest unknown
    xs = np.arange(0.5, 3.51, 0.05)
    waypoints = np.column_stack([xs, np.full(xs.size, 2.0)])
    cut = _replan_cut(g, waypoints, 0.3, 1.0)
    assert cut is not None
    # the footprint first leaves known space near x = 1.7 (s ~ 1.2 m): stop 0.5 m before it
    assert waypoints[cut, 0] == pytest.approx(1.2, abs=0.11)
    # unknown space nearer than replan_ahead_m: drive the whole path
    assert _replan_cut(g, waypoints, 0.3, 1.5) is None
    # an all-known path is driven whole
    assert _replan_cut(g, waypoints[:10], 0.3, 1.0) is None


sim = pytest.importorskip("anchor.sim")


def lab_bench_world(start):
    """The agent's align primitive and a world model at ``start`` facing the lab workbench
    orange (1.6, 5.21), with a fixed grid whose only known-free floor is a 0.7 m disc about
    (1.6, 4.4), up to y = 5.1 (the bench starts at 5.15). Returns (align, world, grid, target)."""
    from anchor.agent import AnchorAgent
    from anchor.planning import TaskObject, TaskSpec
    from anchor.predicates.evaluator import PredicateEvaluator
    from anchor.predicates.state import Atom
    from anchor.primitives import GuardedRobot, WorldModel

    world_sim = sim.HouseholdSim(sim.load_scenario("lab").with_start(start), seed=0)
    agent = AnchorAgent(world_sim.robot())
    align = agent.build_primitives()["align"]
    spec = TaskSpec(
        (TaskObject("orange", "item", "orange"),), frozenset({Atom("found", ("orange",))})
    )
    world = WorldModel(GuardedRobot(world_sim.robot()), spec, PredicateEvaluator(shell=agent.shell))
    world.perceive()
    grid = OccupancyGrid(0.05, (0.0, 3.0), (60, 80), grow=False)
    grid.mark_free_disc((1.6, 4.4), 0.7)
    world.grid = grid
    return align, world, grid, world.anchor_of("orange").centroid


def test_refine_finds_an_operable_pose_on_the_known_free_strip():
    """Lab workbench orange (1.6, 5.21): with only a strip in front of the bench known free, the
    refiner (swarms, then its grid) returns a pose on it whose footprint is free and which holds
    the target in the shell; the grid search lists only such poses, cheapest first."""
    import math

    start = Pose2(1.6, 4.3, math.pi / 2)
    align, world, grid, target = lab_bench_world(start)
    obs = world.observation
    refiner = align.refiner
    approach = np.array([0.0, 1.0, 0.0])
    result = refiner.refine(target, approach, obs.cloud_world, start, occupancy=grid, seed=0)
    assert result.feasible and result.stage in ("fine", "coarse", "grid")
    objective = refiner.build_objective(target, approach, obs.cloud_world)
    found = refiner.grid_search(target, approach, obs.cloud_world, occupancy=grid)
    assert found is not None and found.poses.shape[0] > 0
    assert np.all(np.diff(found.costs) >= 0.0)
    assert found.certificate.feasible == found.poses.shape[0]
    for pose in (result.pose.as_array(), found.poses[0], found.poses[-1]):
        assert bool(refiner.footprint_free(grid, pose[None])[0])
        d_out, d_in = objective.target_quadrics(pose[None])
        assert float(d_out[0]) <= 1.0 and float(d_in[0]) >= 1.0


def test_traversable_at_matches_the_traversable_mask():
    g = walled_grid()
    pts = np.array([[1.5, 2.0], [2.8, 2.0], [3.02, 2.0], [50.0, 2.0]])
    mask = g.traversable(0.4, allow_unknown=True)
    cells = g.world_to_cell(pts[:3])
    expected = [bool(mask[r, c]) for r, c in cells] + [False]  # outside the grid
    assert g.traversable_at(pts, 0.4, allow_unknown=True).tolist() == expected
    assert expected[:3] == [True, False, False]


def test_operable_goal_moves_to_a_grid_pose_from_which_a_grasp_is_executable():
    """Lab workbench orange: with an IK check that only accepts grasps left of the arm base, a
    base pose holding the orange straight ahead is replaced by a grid pose with the orange on
    the left; an IK check that accepts everything keeps the pose, one that accepts nothing too."""
    import dataclasses
    import math

    start = Pose2(1.6, 4.5, math.pi / 2)
    align, world, grid, target = lab_bench_world(start)
    approach = np.array([0.0, 1.0, 0.0])
    cloud = world.observation.cloud_world
    result = align.refiner.refine(target, approach, cloud, start, occupancy=grid, seed=0)
    align._refined = (align.refiner, result, approach, cloud)
    here = world.anchors.robot.base_pose
    align.arm_clear = None  # the IK checks below decide alone

    def left_of_arm(T):
        return float(T.translation[1]) > 0.1

    info = {}
    align.grasp_ik = left_of_arm
    moved = align.operable_goal(world, "orange", here, target, info)
    assert moved is not here and "grid pose" in info["grasp_check"]
    local = world.model.arm_base_in_world(moved).inverse().apply(target[None])[0]
    assert local[1] > 0.05  # the orange now lies left of the arm base
    assert bool(grid.footprint_free(moved.xy[None], world.model.footprint_radius_m)[0])
    info = {}
    align.grasp_ik = lambda T: True
    assert align.operable_goal(world, "orange", here, target, info) is here
    assert info["grasp_check"] == "operable"
    info = {}
    align.grasp_ik = lambda T: False
    assert align.operable_goal(world, "orange", here, target, info) is here
    assert info["grasp_check"].startswith("no operable pose")
    align.config = dataclasses.replace(align.config, operable_poses=0)
    info = {}
    assert align.operable_goal(world, "orange", here, target, info) is here and not info
