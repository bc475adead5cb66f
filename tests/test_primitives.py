import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anchor.agent import shrunk_shell
from anchor.errors import AnchorValueError
from anchor.geometry import Box2, Pose2, Pose3
from anchor.planning import ReferencePlanner, TaskObject, TaskSpec
from anchor.predicates.evaluator import PredicateEvaluator
from anchor.predicates.state import Atom
from anchor.primitives import GuardedRobot, PrimitiveConfig, WorldModel, score_grasps, tilt_penalty
from anchor.primitives.align import naive_endpoint
from anchor.primitives.find import ObjFind, path_via
from anchor.primitives.grasp import _rotation_angles, repeats_empty_grasp
from anchor.primitives.place import drop_position, top_down_rotation
from anchor.reachability.shell import DualEllipsoidShell, Ellipsoid
from anchor.testing import ScriptedScene, scripted_shell
from anchor.types import GraspCandidates
from anchor.world.scene_graph import SceneGraph

CFG = PrimitiveConfig()


def top_down(yaw):
    a = np.array([0.0, 0.0, -1.0])
    c = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    return np.column_stack([a, c, np.cross(a, c)])


def tilted(deg):
    t = math.radians(deg)
    a = np.array([math.sin(t), 0.0, -math.cos(t)])
    c = np.array([0.0, 1.0, 0.0])
    return np.column_stack([a, c, np.cross(a, c)])


def cands(rots, trans, scores):
    k = len(rots)
    return GraspCandidates(
        np.asarray(scores, float),
        np.full(k, 0.05),
        np.full(k, 0.02),
        np.full(k, 0.02),
        np.array(rots),
        np.array(trans, float),
    )


def test_tilt_penalty_is_free_then_sharp():
    f = tilt_penalty(
        np.array([tilted(0)[:, 0], tilted(20)[:, 0], tilted(33)[:, 0], tilted(60)[:, 0]]),
        math.radians(25),
        math.radians(8),
    )
    assert f[0] == pytest.approx(1.0) and f[1] == pytest.approx(1.0)
    assert f[2] == pytest.approx(math.exp(-1.0))
    assert f[3] < 1e-6


def test_tilt_penalty_keeps_level_approaches_and_penalises_oblique_and_rolled_ones():
    approach = np.array([tilted(0)[:, 0], tilted(90)[:, 0], tilted(70)[:, 0], tilted(45)[:, 0]])
    free, scale = math.radians(25), math.radians(8)
    f = tilt_penalty(approach, free, scale, side_weight=0.5)
    # top-down 1, level and 20 degrees down both within the free band of the horizontal: 0.5
    assert f[:3] == pytest.approx([1.0, 0.5, 0.5])
    # 45 degrees is 20 degrees past the free band of both: exp(-(20/8)^2)
    assert f[3] == pytest.approx(math.exp(-((20 / 8) ** 2)))
    # roll: a level approach whose closing axis tilts 30 degrees out of the horizontal plane
    t = math.radians(30)
    closing = np.array([[0.0, 1.0, 0.0], [0.0, math.cos(t), math.sin(t)]])
    level = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    g = tilt_penalty(level, free, scale, 0.5, closing, math.radians(10))
    assert g[0] == pytest.approx(0.5)
    assert g[1] == pytest.approx(0.5 * math.exp(-((20 / 8) ** 2)))


def test_eq11_prefers_consistent_upright_grasp_over_higher_raw_score():
    prev = cands(
        [top_down(0.0), tilted(60), top_down(1.0)],
        [[0, 0, 0.5], [0, 0, 0.5], [0.2, 0, 0.5]],
        [0.8, 0.95, 0.9],
    )
    # current frame: same grasps jittered by 5 mm, plus one new grasp with no match
    curr = cands(
        [top_down(0.02), tilted(60), top_down(1.0), top_down(0.0)],
        [[0.005, 0, 0.5], [0, 0.005, 0.5], [0.2, 0.0, 0.5], [0.5, 0.5, 0.5]],
        [0.7, 0.99, 0.9, 1.0],
    )
    # the paper's top-down-only penalty (no level approaches): 60 degrees is steep
    s = score_grasps(curr, prev, dataclasses.replace(CFG, side_grasp_weight=0.0))
    assert s.match.tolist() == [0.0, 1.0, 2.0, -1.0]
    assert s.score[3] == 0.0  # unmatched: dropped
    assert s.score[1] < 1e-6  # steep tilt sharply penalised despite the best raw score
    assert s.score[2] == pytest.approx(0.9)  # exact match, upright: R = confidence
    c0 = math.exp(-((0.005 / CFG.match_translation_m) ** 2) - (0.02 / CFG.match_rotation_rad) ** 2)
    assert s.score[0] == pytest.approx(0.7 * c0, rel=1e-6)
    assert s.order() == [2, 0, 1]  # F only orders: the tilted grasp comes last
    assert s.order(0.05) == [2, 0]


def test_gripper_symmetry_is_one_grasp():
    R = top_down(0.3)
    flipped = R @ np.diag([1.0, -1.0, -1.0])
    assert _rotation_angles(R[None], flipped[None])[0, 0] == pytest.approx(0.0, abs=1e-6)


def test_no_previous_frame_gives_no_consistent_grasp():
    curr = cands([top_down(0.0)], [[0, 0, 0.5]], [0.9])
    s = score_grasps(curr, GraspCandidates.empty(), CFG)
    assert s.order() == [] and score_grasps(GraspCandidates.empty(), curr, CFG).order() == []


@settings(max_examples=50, deadline=None)
@given(st.floats(-math.pi, math.pi), st.floats(-1, 1), st.floats(-1, 1))
def test_score_invariant_under_yaw_of_the_scene(yaw, x, y):
    """Rotating both frames about gravity changes nothing (F and R depend on relative poses)."""
    prev = cands([top_down(0.0), tilted(30)], [[x, y, 0.5], [x + 0.1, y, 0.5]], [0.8, 0.6])
    curr = cands(
        [top_down(0.1), tilted(30)], [[x + 0.004, y, 0.5], [x + 0.1, y + 0.003, 0.5]], [0.7, 0.9]
    )
    Rz = Pose3.from_rpy(0, 0, yaw).rotation
    rot = lambda g: cands(Rz @ g.rotations, (Rz @ g.translations.T).T, g.scores)  # noqa: E731
    np.testing.assert_allclose(
        score_grasps(curr, prev, CFG).score,
        score_grasps(rot(curr), rot(prev), CFG).score,
        atol=1e-9,
    )


def test_drop_pose_and_top_down_rotation():
    pts = np.array([[0.0, 0.0, 0.40], [0.2, 0.2, 0.48], [0.1, 0.1, 0.45]])
    np.testing.assert_allclose(drop_position(pts, 0.06, 0.05), [0.1, 0.1, 0.48 + 0.03 + 0.05])
    R = top_down_rotation(0.7)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0) and R[2, 0] == pytest.approx(-1.0)


def test_naive_endpoint_and_path_via():
    p = naive_endpoint(np.array([2.0, 0.0]), np.array([0.0, 0.0]), 0.5)
    assert (p.x, p.y) == pytest.approx((1.5, 0.0)) and p.theta == pytest.approx(0.0)
    via = path_via(np.array([[0, 0], [1, 0], [1, 1]]), 0.5)
    assert [(v.x, v.y) for v in via] == [
        pytest.approx((0.5, 0)),
        pytest.approx((1, 0)),
        pytest.approx((1, 0.5)),
    ]
    assert via[-1].theta == pytest.approx(math.pi / 2)
    assert path_via(np.array([[0, 0], [1, 0]])) == ()


def test_shrunk_shell_keeps_a_margin():
    shell = scripted_shell()
    s = shrunk_shell(shell, 0.04)
    np.testing.assert_allclose(s.outer.semi_axes, 0.31)
    np.testing.assert_allclose(s.inner.semi_axes, 0.24)
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.8, 0.8, (4000, 3))
    inside = pts[s.contains(pts)]
    for d in np.eye(3):
        assert shell.contains(inside + 0.039 * d).all() and shell.contains(inside - 0.039 * d).all()
    thin = DualEllipsoidShell(Ellipsoid.from_axes(np.zeros(3), [0.05, 0.5, 0.5]))
    assert shrunk_shell(thin, 0.04) is thin


def world_for(scene, spec):
    return WorldModel(GuardedRobot(scene.robot()), spec, PredicateEvaluator(shell=scripted_shell()))


SPEC = TaskSpec(
    (TaskObject("orange", "item", "orange"),), frozenset({Atom("holding", ("robot", "orange"))})
)


def test_the_arm_base_comes_from_the_pose_the_observation_was_computed_with():
    """A target seen in one reading of a noisy pose and reached in another would miss it by
    both readings' noise; the arm base follows the observation's own pose estimate."""
    from anchor.types import Observation

    s = ScriptedScene()
    s.add_object("orange", "orange", (1.3, 0.0, 0.435), (0.07, 0.07, 0.07))
    w = world_for(s, SPEC)
    seen = Pose2(0.03, -0.02, 0.01)  # the estimate the frame was back-projected with
    s.perception.frames.extend(
        [Observation(timestamp=1.0, camera_pose=Pose3.identity(), base_pose=seen)]
    )
    w.perceive()
    assert w.anchors.robot.base_pose == seen
    expected = w.model.arm_base_in_world(seen)
    assert np.allclose(w.arm_base().translation, expected.translation)
    assert np.allclose(w.arm_base().rotation, expected.rotation)
    # without one, the base's own reading (the scripted base reports its pose exactly)
    s.perception.frames.extend([Observation(timestamp=2.0, camera_pose=Pose3.identity())])
    w.perceive()
    assert w.anchors.robot.base_pose == s.base.pose()
    with pytest.raises(AnchorValueError, match="base_pose"):
        Observation(timestamp=3.0, camera_pose=Pose3.identity(), base_pose=(0.0, 0.0, 0.0))


def test_frontier_utility_prefers_the_believed_region():
    s = ScriptedScene()
    for lo, hi in (
        ((-3, -3), (3, -2.9)),
        ((-3, 2.9), (3, 3)),
        ((-3, -3), (-2.9, 3)),
        ((2.9, -3), (3, 3)),
    ):
        s.add_wall(lo, hi)
    w = world_for(s, SPEC)
    graph = SceneGraph()
    graph.add_room("room")
    graph.add_region("room", "west", Box2(np.array([-3.0, -3.0]), np.array([0.0, 3.0])), prior=0.1)
    graph.add_region("room", "east", Box2(np.array([0.0, -3.0]), np.array([3.0, 3.0])), prior=0.9)
    w.scene_graph = graph
    w.perceive()
    ranked = ObjFind().candidates(w, "orange", [np.zeros(2)])
    assert ranked
    assert ranked[0][1][0] > 0.0  # the best goal lies in the high-belief east region
    for utility, goal, travel, _ in ranked:
        assert utility == pytest.approx(float(graph.belief_at(goal, "orange")[0]) / (travel + 0.5))
    assert [u[0] for u in ranked] == sorted((u[0] for u in ranked), reverse=True)
    east = max(u[0] for u in ranked if u[1][0] > 0)
    west = max(u[0] for u in ranked if u[1][0] < 0)
    assert east > 3 * west


def test_primitive_argument_errors():
    s = ScriptedScene()
    w = world_for(s, SPEC)
    with pytest.raises(AnchorValueError):
        ObjFind().run(w, ("orange", "bowl"), 1.0)
    with pytest.raises(AnchorValueError):
        ObjFind().run(w, ("apple",), 1.0)
    with pytest.raises(AnchorValueError):
        PrimitiveConfig(look_headings=0)


def test_find_timeout_is_a_typed_failure():
    s = ScriptedScene()
    w = world_for(s, SPEC)
    result = ObjFind().run(w, ("orange",), 1e-9)
    assert not result.ok and result.failure.kind.value == "timeout"


def test_world_model_grounds_held_object_by_roi():
    s = ScriptedScene()
    s.add_object("orange", "orange", (0.6, 0.0, 0.35), (0.07, 0.07, 0.07))
    w = world_for(s, SPEC)
    state = w.refresh(3)
    assert state.holds("found", "orange")
    s.T_armbase_ee = Pose3.from_translation((0.6, 0.0, 0.05))
    s.arm.close_gripper()
    w.held = "orange"
    s.base.navigate_to(Pose2(0.0, 0.0, math.pi / 2))  # turn: the held object jumps in the world
    state = w.refresh(1)
    assert state.holds("holding", "robot", "orange"), state.why("holding", "robot", "orange")


def test_gripper_path_clearance():
    from anchor.primitives.grasp import gripper_path_clear

    T = Pose3(top_down(0.0), np.array([0.0, 0.0, 0.5]))  # approach straight down
    behind = np.array([[0.0, 0.0, 0.6], [0.01, 0.0, 0.62], [0.0, 0.01, 0.58], [0.0, 0.0, 0.65]])
    assert not gripper_path_clear(T, behind, 0.04, 0.18, 3)
    assert gripper_path_clear(T, behind[:3], 0.04, 0.18, 3)  # within the noise allowance
    table = np.array(
        [[x, y, 0.45] for x in np.linspace(-0.2, 0.2, 9) for y in np.linspace(-0.2, 0.2, 9)]
    )
    assert gripper_path_clear(
        T, table, 0.04, 0.18, 3
    )  # the surface below the TCP is not in the way
    assert gripper_path_clear(T, np.zeros((0, 3)), 0.04, 0.18, 0)


def _lab_agent():
    """An agent on the lab scene's reference robot (its arm model gives the clearance checks)."""
    sim = pytest.importorskip("anchor.sim")
    from anchor.agent import AnchorAgent

    world = sim.HouseholdSim(sim.load_scenario("lab"), seed=0)
    return AnchorAgent(world.robot(), planner=ReferencePlanner())


def test_arm_clearance_from_the_reference_arm_model():
    agent = _lab_agent()
    clear = agent.arm_clearance()
    assert clear is not None
    T = Pose3(top_down(0.0), np.array([0.45, 0.0, 0.05]))
    assert agent.ik_check()(T)
    assert clear(T, np.zeros((0, 3)))
    assert clear(T, np.array([[2.0, 2.0, 2.0]]))
    arm = agent._arm()
    ik = arm.ik(T, restarts=4)
    elbow = arm.frame_placements(ik.q, ["joint4"])["joint4"].translation
    assert not clear(T, elbow[None] + np.array([0.0, 0.0, 0.01]))
    # link4's collision box (0.116 x 0.062 x 0.104 m, 3.45 cm below the joint) reaches 8.7 cm
    # below joint4's origin: a point
    # 11 cm down in the link frame is within the clearance of the box, not of its axis line
    T4 = arm.frame_placements(ik.q, ["arm_link4"])["arm_link4"]
    below = T4.apply(np.array([[0.041, 0.0, -0.11]]))
    assert arm.points_near_links(ik.q, below, 0.03, hand=False) == 1
    assert arm.points_near_links(ik.q, below, 0.0, hand=False) == 0
    assert not clear(T, below)


def test_arm_path_clearance_checks_the_hand_away_from_the_object():
    agent = _lab_agent()
    path_clear = agent.arm_path_clearance()
    assert path_clear is not None
    arm = agent._arm()
    T_pre = Pose3(top_down(0.0), np.array([0.35, 0.0, 0.1]))
    T_grasp = Pose3(top_down(0.0), np.array([0.35, 0.0, 0.05]))
    ik = arm.ik(T_pre, q0=np.asarray(arm.home_q), rng=0, restarts=8)  # as the check solves it
    assert ik.success
    # a point at a fingertip halfway from the stowed arm to the pre-grasp: the links' polyline
    # (joints to the wrist) keeps 4 cm from it, the open hand does not
    q_mid = 0.5 * (np.asarray(arm.home_q) + np.asarray(ik.q))
    T_mid = arm.fk(q_mid)
    tip = T_mid.apply(np.array([[0.0, 0.05, 0.0]]))
    placed = arm.frame_placements(q_mid, list(arm.joint_names))
    chain = np.array([placed[f].translation for f in arm.joint_names])
    assert float(np.min(np.linalg.norm(chain - tip, axis=1))) > 0.06
    bump = tip + np.array(
        [[0.0, 0.0, 0.0], [0.005, 0.0, 0.0], [0.0, 0.005, 0.0], [0.0, 0.0, 0.005]]
    )
    assert path_clear([None, T_pre, T_grasp], np.zeros((0, 3)))
    assert not path_clear([None, T_pre, T_grasp], bump)
    # the same points on the final approach only (pre-grasp -> grasp) are the hand's business
    # at the object: the grasp's hand_clear checks that segment
    at_object = T_grasp.apply(
        np.array([[0.0, 0.05, 0.0], [0.0, 0.055, 0.0], [0.0, 0.05, 0.005], [0.005, 0.05, 0.0]])
    )
    assert path_clear([T_pre, T_grasp], at_object)


def test_voxel_map_keeps_the_latest_frames_point_per_voxel_in_first_seen_order():
    from anchor.primitives.context import _VoxelMap

    rng = np.random.default_rng(3)
    vm = _VoxelMap(0.03)
    ref: dict[tuple[int, ...], np.ndarray] = {}
    for _ in range(20):
        pts = rng.uniform(-1.0, 1.0, (int(rng.integers(0, 400)), 3))
        vm.insert(pts)
        keys = np.floor(pts / 0.03).astype(np.int64)
        if pts.shape[0]:
            _, first = np.unique(keys, axis=0, return_index=True)
            for i in first:
                ref[tuple(keys[i].tolist())] = pts[i]
        want = np.array(list(ref.values())).reshape(-1, 3)
        assert len(vm) == len(ref)
        assert np.array_equal(vm.points(), want)
    vm.insert(np.array([[1e6, 0.0, 0.0]]))  # beyond the packed key range: ignored
    assert len(vm) == len(ref)


def _room_with_orange(misses):
    from anchor.testing import MISS

    s = ScriptedScene(view_range_m=2.0)
    for lo, hi in (
        ((-2, -2), (2, -1.9)),
        ((-2, 1.9), (2, 2)),
        ((-2, -2), (-1.9, 2)),
        ((1.9, -2), (2, 2)),
    ):
        s.add_wall(lo, hi)
    s.add_object("orange", "orange", (1.2, 1.2, 0.35), (0.07, 0.07, 0.07))
    s.perception.frames.extend([MISS] * misses)
    w = world_for(s, SPEC)
    # a detector that misses half the time: the misses leave the regions some belief
    graph = SceneGraph(detection_probability=0.5)
    graph.add_room("room")
    graph.add_region("room", "corner", Box2(np.array([0.6, 0.6]), np.array([1.9, 1.9])))
    graph.add_region("room", "rest", Box2(np.array([-1.9, -1.9]), np.array([0.6, 0.6])))
    w.scene_graph = graph
    return s, w


def test_find_takes_a_second_look_before_confirming_the_target_missing():
    """A target missed in every frame of the first pass (occluded, detector misses) is found by
    the second look at its region; without second looks it is wrongly confirmed missing."""
    off = dataclasses.replace(CFG, second_look_belief=2.0)
    s, w = _room_with_orange(10_000)
    first = ObjFind(off).run(w, ("orange",), 60.0)
    assert not first.ok and first.failure.kind.value == "target_missing"
    assert first.failure.evidence["second_looks"] == 0
    n_first = len(s.perception.calls)
    assert n_first > 4
    # the same first pass, then the detector works again
    s, w = _room_with_orange(n_first)
    again = ObjFind(off).run(w, ("orange",), 60.0)
    assert not again.ok and again.failure.kind.value == "target_missing"
    s, w = _room_with_orange(n_first)
    found = ObjFind(CFG).run(w, ("orange",), 60.0)
    assert found.ok, found
    assert np.linalg.norm(np.asarray(found.geometry["target_xyz"])[:2] - (1.2, 1.2)) < 0.05
    # a target that stays unseen is confirmed missing after the second looks
    s, w = _room_with_orange(10_000)
    missing = ObjFind(CFG).run(w, ("orange",), 60.0)
    assert not missing.ok and missing.failure.kind.value == "target_missing"
    assert missing.failure.evidence["second_looks"] >= 1


def test_second_look_belief_must_be_non_negative():
    with pytest.raises(AnchorValueError):
        PrimitiveConfig(second_look_belief=-0.1)


def test_repeats_empty_grasp_matches_offset_and_approach_not_roll():
    centroid = np.array([1.0, 2.0, 0.5])
    c = cands(
        [top_down(0.0), top_down(1.2), tilted(40), top_down(0.0)],
        [[1.0, 2.0, 0.55], [1.01, 2.0, 0.56], [1.0, 2.0, 0.55], [1.0, 2.0, 0.50]],
        [0.9, 0.8, 0.7, 0.6],
    )
    failed = [(np.array([0.0, 0.0, 0.05]), np.array([0.0, 0.0, -1.0]))]
    got = repeats_empty_grasp(c, centroid, failed, CFG)
    # same offset and approach (any roll) repeat it; another approach or 5 cm deeper does not
    assert got.tolist() == [True, True, False, False]
    # offsets are relative to the (re-anchored) centroid: the object moved, the grasp with it
    moved = repeats_empty_grasp(c, centroid + np.array([0.3, 0.0, 0.0]), failed, CFG)
    assert not moved.any()
    assert not repeats_empty_grasp(c, centroid, [], CFG).any()


class _Evidence:
    def __init__(self, note):
        self.note = note


class _State:
    def __init__(self, holds, note=""):
        self._holds, self._note = holds, note

    def holds(self, *atom):
        return self._holds

    def why(self, *atom):
        return _Evidence(self._note)


class _StabiliseWorld:
    def __init__(self, states, seen=True):
        self.states, self.seen, self.refreshes = list(states), seen, 0

    def anchor_of(self, name):
        return object()

    def seen_now(self, anchor):
        return self.seen

    def refresh(self, frames=1):
        self.refreshes += 1
        return self.states.pop(0)


def test_align_observes_more_frames_only_while_stability_alone_fails():
    from anchor.primitives.align import Align

    align = Align(CFG, use_refiner=False)
    unstable = _State(False, "target not stably segmented")
    # stabilises on the second extra frame
    w = _StabiliseWorld([unstable, _State(True)])
    assert align._stabilise(w, "bowl", unstable, "aligned").holds()
    assert w.refreshes == 2
    # never stabilises: at most confirm_frames extra frames
    w = _StabiliseWorld([unstable] * 10)
    assert not align._stabilise(w, "bowl", unstable, "aligned").holds()
    assert w.refreshes == CFG.confirm_frames
    # another reason (outside the shell), or the target not seen now: no extra frames
    w = _StabiliseWorld([_State(True)])
    outside = _State(False, "target outside the reachability shell")
    assert align._stabilise(w, "bowl", outside, "aligned") is outside and w.refreshes == 0
    w = _StabiliseWorld([_State(True)], seen=False)
    assert align._stabilise(w, "bowl", unstable, "aligned") is unstable and w.refreshes == 0


def test_grasp_second_frame_waits_out_a_single_frame_miss():
    from anchor.primitives.grasp import Grasp
    from anchor.testing import AUTO, MISS

    def run(frames, cfg=CFG):
        s = ScriptedScene()
        s.add_object("orange", "orange", (0.6, 0.0, 0.35), (0.07, 0.07, 0.07))
        s.perception.frames.extend(frames)
        return Grasp(cfg, s.ik_check).run(world_for(s, SPEC), ("orange",), 30.0)

    # the frame after the first proposal misses the orange, the next one shows it again
    result = run([AUTO, MISS, AUTO])
    assert result.ok, result
    # missing in every frame the primitive waits for: the segmentation is lost
    lost = run([AUTO] + [MISS] * CFG.confirm_frames)
    assert not lost.ok and lost.failure.kind.value == "unstable_segmentation"
    # with one frame only (confirm_frames=1) a single miss already counts as lost
    one = run([AUTO, MISS, AUTO], dataclasses.replace(CFG, confirm_frames=1))
    assert not one.ok and one.failure.kind.value == "unstable_segmentation"


def test_box_in_frame_bounds_the_world_box_in_a_rotated_frame():
    from anchor.primitives.context import box_in_frame

    # the frame at (1, 0, 0) turned 90 deg about z: world +x is the frame's -y
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    box = box_in_frame(np.array([1.0, -0.1, 0.0]), np.array([1.2, 0.1, 0.3]), Pose3(R, [1, 0, 0]))
    np.testing.assert_allclose(box, [[-0.1, -0.2, 0.0], [0.1, 0.0, 0.3]], atol=1e-12)


def test_body_boxes_are_the_fixed_geometries_of_the_reference_robot():
    arm = _lab_agent()._arm()
    names = {name for name, *_ in arm.body_boxes()}
    assert {"trunk_0", "head_0", "FR_hip_0"} <= names
    moving = {link for link, *_ in arm.link_boxes()}
    assert not names & moving and "ground" not in names


def test_arm_path_clearance_keeps_a_carried_load_off_the_body():
    from anchor.primitives.context import box_in_frame

    agent = _lab_agent()
    path_clear = agent.arm_path_clearance()
    arm = agent._arm()
    T_home = arm.fk(np.asarray(arm.home_q))
    T_front = Pose3(top_down(0.0), np.array([0.35, 0.0, 0.1]))
    empty = np.zeros((0, 3))
    tcp = T_home.translation

    def hanging(depth_m):  # a 6 cm wide load from the TCP down by depth_m (arm-base frame)
        lo, hi = tcp - np.array([0.03, 0.03, depth_m]), tcp + np.array([0.03, 0.03, 0.0])
        return box_in_frame(lo, hi, T_home)

    assert path_clear([None, T_front], empty)
    assert path_clear([None, T_front], empty, hanging(0.05))
    # hanging 0.30 m below the stowed TCP, the load reaches into the Go2's head
    assert not path_clear([None, T_front], empty, hanging(0.30))
    # and an obstacle point inside the load's box on the way is a hit as for the hand
    T_up = Pose3(T_home.rotation, tcp + np.array([0.0, 0.0, 0.15]))
    q_mid = 0.5 * (np.asarray(arm.home_q) + np.asarray(arm.ik(T_up, q0=arm.home_q, rng=0).q))
    # a few points at the TCP halfway up (the hand's boxes reach past the TCP: a load sits
    # there); without a load no link or hand box holds more than max_obstacle_points of them
    box = np.array([[-0.04, -0.04, -0.04], [0.04, 0.04, 0.04]])
    cluster = arm.fk(q_mid).apply(
        np.array([[0.0, dy, -0.03] for dy in (-0.02, -0.01, 0.0, 0.01, 0.02)])
    )
    assert path_clear([None, T_up, T_home], cluster)
    assert not path_clear([None, T_up, T_home], cluster, box)


def test_choose_drop_route_goes_over_when_the_straight_swing_is_not_clear():
    from types import SimpleNamespace

    from anchor.primitives.place import DROP_VIA_LIFTS_M, choose_drop_route

    world = SimpleNamespace(
        arm_base=lambda: Pose3.identity(),
        robot=SimpleNamespace(pose=lambda: Pose2(0.0, 0.0, 0.0)),
    )
    cfg = PrimitiveConfig()
    drop = np.array([0.4, -0.1, 0.1])
    straight, _ = choose_drop_route(world, drop, lambda T: True, cfg)
    assert len(straight) == 2
    tried = []

    def only_high(route):
        tried.append(route)
        return len(route) == 3 and route[0].translation[2] > route[1].translation[2] + 0.15

    route, _ = choose_drop_route(world, drop, lambda T: True, cfg, only_high)
    assert len(route) == 3
    np.testing.assert_allclose(
        route[0].translation - route[1].translation, [0, 0, DROP_VIA_LIFTS_M[1]]
    )
    np.testing.assert_allclose(route[-1].translation, straight[-1].translation)
    assert len(tried) == 3  # straight, then each lift of the first candidate
    # nothing clear: the first IK-feasible straight route, as without the check
    route, _ = choose_drop_route(world, drop, lambda T: True, cfg, lambda r: False)
    assert len(route) == 2


def test_drop_look_targets_start_past_the_side_the_item_slid_off():
    from anchor.primitives.find import drop_look_targets
    from anchor.types import FootprintBox

    box = FootprintBox(-0.38, 0.34, -0.165, 0.165)
    pose = Pose2(1.0, 2.0, math.pi / 2)  # facing +y
    # held over the head: it slides off the front, then beside the body left and right
    over_head = np.array([1.0 - 0.02, 2.0 + 0.25, 0.55])
    front, left, right = drop_look_targets(pose, box, over_head)
    assert np.allclose(front, [1.0 - 0.02, 2.0 + 0.34 + 0.15, 0.0])
    assert np.allclose(left, [1.0 - 0.165 - 0.15, 2.0 + 0.25, 0.0])
    assert np.allclose(right, [1.0 + 0.165 + 0.15, 2.0 + 0.25, 0.0])
    # held out to the right of the body: that side first
    beside = np.array([1.0 + 0.30, 2.0 + 0.10, 0.40])
    first, *_ = drop_look_targets(pose, box, beside)
    assert np.allclose(first, [1.0 + 0.165 + 0.15, 2.0 + 0.10, 0.0])


def _dropped_orange_world():
    """The lab's robot with the orange on the floor against its front, as it lands when it
    slips from the stowed hand over the head (kinematic simulator)."""
    sim = pytest.importorskip("anchor.sim")
    from anchor.agent import AnchorAgent

    world = sim.HouseholdSim(sim.load_scenario("lab"), sim.SimSettings(slip_rate_per_s=0.0), seed=0)
    agent = AnchorAgent(world.robot(), planner=ReferencePlanner())
    pose = world.true_base_pose
    floor = pose.to_pose3().apply(np.array([0.34 + 0.06, 0.03, 0.0]))
    size_z = float(world.world.object("orange_1").spec.size[2])
    world.world.set_object_pose("orange_1", np.array([floor[0], floor[1], 0.0]))
    assert world.world.object("orange_1").center[2] == pytest.approx(0.5 * size_z, abs=0.01)
    spec = TaskSpec(
        (TaskObject("orange", "item", "orange"),), frozenset({Atom("holding", ("robot", "orange"))})
    )
    w = WorldModel(
        GuardedRobot(world.robot()),
        spec,
        PredicateEvaluator(agent.thresholds, agent.shell),
        tracker_config=agent.thresholds.tracker_config(),
    )
    w.perceive()  # the cycle's observation before the action runs
    return world, agent, w, pose


def test_find_looks_at_the_floor_where_the_item_fell_before_moving():
    world, agent, w, pose = _dropped_orange_world()
    w.dropped = ("orange", pose.to_pose3().apply(np.array([0.25, 0.0, 0.55])))
    found = ObjFind(CFG, agent.ik_check()).run(w, ("orange",), 60.0)
    assert found.ok, found
    assert found.geometry["viewpoints"] == 0
    orange = world.world.object("orange_1").center
    assert np.linalg.norm(np.asarray(found.geometry["target_xyz"])[:2] - orange[:2]) < 0.05
    after = world.true_base_pose
    assert after.distance_to(pose) < 0.01 and abs(after.theta - pose.theta) < 0.02
    assert w.dropped is None
    assert not [r for r in world.step_log if r.event == "collision"]
    # without the hint the stowed camera does not see it there: the search turns the base
    world, agent, w, pose = _dropped_orange_world()
    ObjFind(CFG, agent.ik_check()).run(w, ("orange",), 60.0)
    after = world.true_base_pose
    assert after.distance_to(pose) > 0.01 or abs(after.theta - pose.theta) > 0.02


def test_seat_on_pads_moves_the_tcp_past_the_grasp_point_short_of_the_palm():
    from anchor.primitives import seat_on_pads

    R = np.stack([top_down(0.0), Pose3.from_rpy(0.0, 0.0, 0.3).rotation])
    c = GraspCandidates(
        scores=np.array([0.9, 0.8]),
        widths=np.array([0.08, 0.06]),
        heights=np.full(2, 0.03),
        depths=np.array([0.01, 0.0375]),
        rotations=R,
        translations=np.array([[0.5, 0.0, 0.3], [0.4, 0.1, 0.5]]),
    )
    seated = seat_on_pads(c, CFG)
    mid_pad = 0.5 * CFG.finger_length_m - CFG.finger_tip_m
    # a shallow object: the tips would pass its far side, so it stays as proposed; a deep one
    # stops seat_palm_gap_m short of the palm, and the proposed pose follows it
    assert len(seated) == 3
    assert np.array_equal(seated.translations[0], c.translations[0])
    advance = float((seated.translations[1] - c.translations[1]) @ R[1, :, 0])
    assert advance == pytest.approx(CFG.palm_offset_m - CFG.seat_palm_gap_m - 0.0375)
    off_axis = seated.translations[1] - c.translations[1] - advance * R[1, :, 0]
    assert np.abs(off_axis).max() < 1e-12
    assert np.array_equal(seated.translations[2], c.translations[1])
    assert np.allclose(seated.rotations, c.rotations[[0, 1, 1]])
    assert np.allclose(seated.scores, c.scores[[0, 1, 1]])
    c3 = dataclasses.replace(c, depths=np.array([0.03, 0.025]))
    s3 = seat_on_pads(c3, CFG)
    advance3 = np.einsum("ki,ki->k", s3.translations[[0, 2]] - c.translations, R[:, :, 0])
    assert advance3 == pytest.approx([0.03 - CFG.finger_tip_m, 0.025 - CFG.finger_tip_m])
    assert mid_pad > advance3.max()
    off = seat_on_pads(c, dataclasses.replace(CFG, seat_on_pads=False))
    assert np.array_equal(off.translations, c.translations)


def test_grasp_lever_is_large_for_a_top_grasp_of_a_bottle_small_at_its_middle():
    from anchor.primitives.grasp import grasp_lever

    # the visible half of an upright bottle: radius 33 mm, 0.22 m tall, standing at z = 0.4
    rng = np.random.default_rng(0)
    phi = rng.uniform(-math.pi / 2, math.pi / 2, 2000)
    z = rng.uniform(0.4, 0.62, 2000)
    pts = np.column_stack([1.0 - 0.033 * np.cos(phi), 0.033 * np.sin(phi), z])
    side = np.column_stack([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    mid_pad = 0.5 * CFG.finger_length_m - CFG.finger_tip_m
    # a top grasp 50 mm into the bottle's top; a level one at mid-height with the pads centred
    top_tcp = np.array([1.0, 0.0, 0.62 - 0.05])
    side_tcp = np.array([1.0 + mid_pad, 0.0, 0.51])
    c = GraspCandidates(
        scores=np.array([0.9, 0.8]),
        widths=np.full(2, 0.08),
        heights=np.full(2, 0.03),
        depths=np.full(2, 0.033),
        rotations=np.stack([top_down(0.0), side]),
        translations=np.stack([top_tcp, side_tcp]),
    )
    lever = grasp_lever(c, pts, CFG)
    # top: the pads' middle 27 mm below the top, the centroid 110 mm below it
    assert lever[0] == pytest.approx(math.hypot(0.11 - 0.05 + mid_pad, 0.021), abs=0.003)
    assert lever[0] > CFG.max_grasp_lever_m
    # level, pads on the axis at mid-height: only the visible surface's offset (2 r / pi)
    assert lever[1] == pytest.approx(2 * 0.033 / math.pi, abs=0.002)
    assert lever[1] < CFG.max_grasp_lever_m
    assert grasp_lever(c, np.zeros((0, 3)), CFG).tolist() == [0.0, 0.0]
    with pytest.raises(AnchorValueError, match="max_grasp_lever_m"):
        PrimitiveConfig(max_grasp_lever_m=float("nan"))


def test_path_via_keeps_the_corners_of_a_grid_staircase():
    from anchor.primitives.find import simplify_path

    # 5 cm grid steps: east 1.0 m, then a 45-degree staircase 0.5 m north-east, then north 1.2 m
    east = [(0.05 * i, 0.0) for i in range(21)]
    diag = [(1.0 + 0.05 * i, 0.05 * i) for i in range(1, 8)]
    north = [(1.35, 0.35 + 0.05 * i) for i in range(1, 25)]
    path = np.array(east + diag + north)
    corners = simplify_path(path, 0.02)
    assert np.allclose(corners, [[0.0, 0.0], [1.0, 0.0], [1.35, 0.35], [1.35, 1.55]])
    via = path_via(path, 0.5)
    xy = np.array([(v.x, v.y) for v in via])
    # both corners are waypoints; no waypoint leaves the path; no gap longer than the spacing
    assert any(np.allclose(p, (1.0, 0.0)) for p in xy)
    assert any(np.allclose(p, (1.35, 0.35)) for p in xy)
    gaps = np.linalg.norm(np.diff(np.vstack([path[0], xy, path[-1]]), axis=0), axis=1)
    assert gaps.max() <= 0.5 + 1e-9
    dist = np.min(np.linalg.norm(xy[:, None] - path[None], axis=2), axis=1)
    assert dist.max() < 0.04


def test_a_grasp_whose_approach_touched_the_scene_is_tried_after_the_others():
    from anchor.primitives.grasp import Grasp
    from anchor.types import MotionStatus

    s = ScriptedScene()
    s.add_object("orange", "orange", (0.6, 0.0, 0.35), (0.07, 0.07, 0.07))
    w = world_for(s, SPEC)
    s.arm.move.extend([MotionStatus.COLLISION])
    first = Grasp(CFG, s.ik_check).run(w, ("orange",), 30.0)
    assert not first.ok and first.failure.kind.value == "collision", first
    assert len(w.empty_grasps["orange"]) == 1
    again = Grasp(CFG, s.ik_check).run(w, ("orange",), 30.0)
    assert again.ok, again
    moved = np.linalg.norm(
        np.subtract(again.geometry["grasp_position"], first.geometry["grasp_position"])
    )
    turned = float(
        np.dot(
            np.asarray(again.geometry["grasp_rotation"])[:, 0],
            np.asarray(first.geometry["grasp_rotation"])[:, 0],
        )
    )
    assert moved > CFG.match_translation_m or turned < math.cos(0.3)


def test_after_a_seated_grasp_touched_the_scene_its_proposed_pose_goes_first():
    """With one approach only, the retry of a seated grasp that hit something is the proposed
    pose of the same candidate (farther from the failed one), not the seated pose again."""
    from anchor.primitives.grasp import Grasp
    from anchor.types import MotionStatus

    s = ScriptedScene()
    s.add_object("orange", "orange", (0.6, 0.0, 0.35), (0.07, 0.07, 0.07))
    w = world_for(s, SPEC)
    one = GraspCandidates(
        np.array([0.9]),
        np.array([0.088]),
        np.array([0.03]),
        np.array([0.035]),
        top_down(0.0)[None],
        np.array([[0.6, 0.0, 0.35]]),
    )
    s.grasps.proposals.extend([one] * 8)
    s.arm.move.extend([MotionStatus.COLLISION])
    first = Grasp(CFG, s.ik_check).run(w, ("orange",), 30.0)
    assert not first.ok and first.failure.kind.value == "collision", first
    assert first.geometry["grasp_seated"] is True
    again = Grasp(CFG, s.ik_check).run(w, ("orange",), 30.0)
    assert again.ok, again
    assert again.geometry["grasp_seated"] is False
    assert again.geometry["grasp_position"][2] == pytest.approx(0.35, abs=1e-6)
