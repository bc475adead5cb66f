"""Looking at remembered targets with the wrist camera, and the drop point of a one-sided view."""

import math

import numpy as np
import pytest

from anchor.geometry import Pose2
from anchor.planning import TaskObject, TaskSpec
from anchor.predicates.evaluator import PredicateEvaluator
from anchor.predicates.state import Atom
from anchor.primitives import GuardedRobot, WorldModel
from anchor.primitives.look import look_pose, point_camera_at
from anchor.primitives.place import container_centre_xy, drop_position


@pytest.mark.parametrize("along_bearing", [False, True])
def test_look_pose_aims_the_approach_at_the_target(along_bearing):
    target = np.array([0.2, -0.5, 0.05])
    T = look_pose(target, 0.15, 0.2, (0.0, 0.5), along_bearing=along_bearing)
    a = T.rotation[:, 0]
    to_target = (target - T.translation) / np.linalg.norm(target - T.translation)
    np.testing.assert_allclose(a, to_target, atol=1e-12)
    assert abs(T.rotation[2, 1]) < 1e-12  # closing axis horizontal
    np.testing.assert_allclose(T.rotation.T @ T.rotation, np.eye(3), atol=1e-12)
    assert T.translation[2] == pytest.approx(0.25)
    if along_bearing:
        bearing = target[:2] / np.linalg.norm(target[:2])
        np.testing.assert_allclose(T.translation[:2], 0.15 * bearing, atol=1e-12)
    else:
        np.testing.assert_allclose(T.translation[:2], [0.15, 0.0], atol=1e-12)
    # the height is clipped to the allowed range
    assert look_pose(target, 0.15, 2.0, (0.0, 0.5)).translation[2] == pytest.approx(0.5)


def one_sided_bowl(centre, radius, height, n=400, seed=0):
    """Points a camera at -x sees of an open cylinder: its near wall outside, far wall inside."""
    rng = np.random.default_rng(seed)
    phi = rng.uniform(-math.pi, math.pi, n)
    z = rng.uniform(0.0, height, n)
    ring = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    near = ring[:, 0] < 0.0  # normal towards the viewer: outer surface visible
    r = np.where(near, radius, radius - 0.01)  # far side: the inner surface of the wall
    xy = np.asarray(centre)[None] + r[:, None] * ring
    near_pts = np.column_stack([xy[near], z[near]])
    far_pts = np.column_stack([xy[~near], z[~near]])
    return np.concatenate([near_pts, near_pts, far_pts[: len(far_pts) // 3]])  # near side denser


def test_container_centre_is_not_biased_towards_the_viewer_like_the_centroid():
    centre = np.array([1.0, 2.0])
    pts = one_sided_bowl(centre, 0.09, 0.07)
    centroid_error = float(np.linalg.norm(pts[:, :2].mean(axis=0) - centre))
    box_error = float(np.linalg.norm(container_centre_xy(pts) - centre))
    assert centroid_error > 0.03
    assert box_error < 0.01
    drop = drop_position(pts, 0.06, 0.05)
    np.testing.assert_allclose(drop[:2], container_centre_xy(pts))
    assert drop[2] == pytest.approx(pts[:, 2].max() + 0.03 + 0.05)


sim = pytest.importorskip("anchor.sim")


def test_pointing_the_camera_finds_a_reachable_target_outside_the_stowed_view():
    """Lab orange (1.6, 5.21): the base turned 70 degrees away still reaches it, but the stowed
    wrist camera does not see it until the arm points the camera at its remembered anchor."""
    from anchor.agent import AnchorAgent

    scenario = sim.load_scenario("lab")
    target_xy = np.array([1.6, 5.21])
    start = Pose2(1.6, 4.62, math.pi / 2)
    world_sim = sim.HouseholdSim(scenario.with_start(start), seed=0)
    robot = world_sim.robot()
    agent = AnchorAgent(robot)
    spec = TaskSpec(
        (TaskObject("orange", "item", "orange"),), frozenset({Atom("holding", ("robot", "orange"))})
    )
    world = WorldModel(GuardedRobot(robot), spec, PredicateEvaluator(shell=agent.shell))
    world.perceive()
    anchor = world.anchor_of("orange")
    assert anchor is not None and world.seen_now(anchor)
    assert np.linalg.norm(anchor.centroid[:2] - target_xy) < 0.05
    assert robot.base.navigate_to(Pose2(1.6, 4.62, math.pi / 2 - math.radians(70))).ok
    world.perceive()
    assert not world.seen_now(world.anchor_of("orange")), "the stowed camera should miss it"
    status = point_camera_at(world, anchor.centroid, agent.ik_check())
    assert status == "succeeded"
    world.perceive()
    again = world.anchor_of("orange")
    assert again is not None and world.seen_now(again)
    assert np.linalg.norm(again.centroid[:2] - target_xy) < 0.05
