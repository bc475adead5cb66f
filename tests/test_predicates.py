"""Hand-computed cases for each rule of G(A_t), evidence, hysteresis, errors, extension point."""

import math

import numpy as np
import pytest

from anchor.config import load_config
from anchor.errors import AnchorAdapterError, AnchorConfigError, AnchorTypeError, AnchorValueError
from anchor.geometry import Box2, Pose2, Pose3
from anchor.predicates import (
    ROBOT,
    Atom,
    Grounding,
    PredicateEvaluator,
    Rule,
    RuleContext,
    Thresholds,
    Verdict,
    overlap_ratio,
    phi_xy,
)
from anchor.reachability.shell import DualEllipsoidShell, Ellipsoid
from anchor.types import GripperReading
from anchor.world import Anchors, ObjectAnchor, RobotAnchor

SHELL = DualEllipsoidShell(Ellipsoid.sphere([0, 0, 0], 0.7), Ellipsoid.sphere([0, 0, 0], 0.2))
ARM_Z = 0.4


def box_points(lo, hi):
    """The 8 corners of a box: exact centroid (lo + hi) / 2 and exact AABB."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )


def cube(id_, center, half=0.03, n_rep=5, stable=True):
    c = np.asarray(center, float)
    pts = np.repeat(box_points(c - half, c + half), n_rep, axis=0)  # 40 points
    return ObjectAnchor(id_, id_.split("#")[0], 0.9, pts, 0.0, stable=stable)


def robot_at(x=0.0, y=0.0, theta=0.0, gripper=None, roi=None):
    base = Pose2(x, y, theta)
    return RobotAnchor(
        base,
        base.to_pose3(ARM_Z),
        gripper or GripperReading(0.08, 0.0, False),
        Pose3.identity(),
        np.zeros((0, 3)) if roi is None else roi,
    )


def snap(robot, *objs, t=0.0):
    return Anchors(t, robot, {o.id: o for o in objs})


G_ORANGE = Grounding("orange", "item", "orange#0")
G_BOWL = Grounding("bowl", "container", "bowl#0")


# ----------------------------------------------------------------- near
@pytest.mark.parametrize(("eps", "expected"), [(1.24, False), (1.25, True), (1.3, True)])
def test_near_hand_computed(eps, expected):
    # robot at (1, 1), orange centroid at (1.75, 2.0): planar distance exactly 1.25
    a = snap(robot_at(1.0, 1.0), cube("orange#0", [1.75, 2.0, 3.0], half=0.125))
    s = PredicateEvaluator(Thresholds(eps_near_m=eps)).evaluate(a, [G_ORANGE])
    assert s.holds("near", ROBOT, "orange") is expected
    ev = s.why("near", ROBOT, "orange")
    assert ev.values["distance_m"] == 1.25
    assert ev.margin == pytest.approx(eps - 1.25)
    assert ev.anchors == (ROBOT, "orange#0")


# ----------------------------------------------------------------- in / phi_xy
def test_phi_xy_hand_computed():
    assert overlap_ratio(Box2([0, 0], [2, 1]), Box2([1, 0], [3, 2])) == pytest.approx(0.5)
    assert overlap_ratio(Box2([0, 0], [1, 1]), Box2([-1, -1], [2, 2])) == 1.0
    assert overlap_ratio(Box2([0, 0], [1, 1]), Box2([5, 5], [6, 6])) == 0.0
    # container inside a larger object: ratio is relative to the object's area
    assert overlap_ratio(Box2([0, 0], [4, 4]), Box2([1, 1], [2, 2])) == pytest.approx(1 / 16)
    # zero-area objects: 1 inside, 0 outside
    assert overlap_ratio(Box2([1, 1], [1, 1]), Box2([0, 0], [2, 2])) == 1.0
    assert overlap_ratio(Box2([3, 1], [3, 1.5]), Box2([0, 0], [2, 2])) == 0.0
    phi = phi_xy(
        np.array([[0, 0], [5, 5.0]]),
        np.array([[2, 1], [6, 6.0]]),
        np.array([[1, 0.0]]),
        np.array([[3, 2.0]]),
    )
    np.testing.assert_allclose(phi, [[0.5], [0.0]])


def _in_scene(obj_lo, obj_hi, bowl_lo=(1.0, -0.2, 0.30), bowl_hi=(1.375, 0.2, 0.40)):
    orange = ObjectAnchor(
        "orange#0", "orange", 0.9, np.repeat(box_points(obj_lo, obj_hi), 5, 0), 0.0
    )
    bowl = ObjectAnchor("bowl#0", "bowl", 0.9, np.repeat(box_points(bowl_lo, bowl_hi), 5, 0), 0.0)
    return snap(robot_at(), orange, bowl)


def test_in_overlap_threshold_and_vertical_band():
    ev = PredicateEvaluator(Thresholds(eps_in=0.5))
    # object box x in [1.25, 1.5] over bowl x <= 1.375: phi = 0.5 exactly -> in holds (>=)
    s = ev.evaluate(_in_scene((1.25, -0.0625, 0.32), (1.5, 0.0625, 0.38)), [G_ORANGE, G_BOWL])
    assert s.holds("in", "orange", "bowl")
    assert s.why("in", "orange", "bowl").values["phi_xy"] == 0.5
    ev.reset()
    s = ev.evaluate(_in_scene((1.3125, -0.0625, 0.32), (1.5625, 0.0625, 0.38)), [G_ORANGE, G_BOWL])
    assert not s.holds("in", "orange", "bowl")
    assert s.why("in", "orange", "bowl").values["phi_xy"] == pytest.approx(0.25)
    # fully over the bowl but floating 0.3 m above its rim: the vertical check rejects it
    floating = _in_scene((1.1, -0.05, 0.75), (1.2, 0.05, 0.8))
    s = PredicateEvaluator().evaluate(floating, [G_ORANGE, G_BOWL])
    assert not s.holds("in", "orange", "bowl")
    assert "height band" in s.why("in", "orange", "bowl").note
    s = PredicateEvaluator(Thresholds(in_vertical_check=False)).evaluate(
        floating, [G_ORANGE, G_BOWL]
    )
    assert s.holds("in", "orange", "bowl")


# ----------------------------------------------------------------- aligned
def test_aligned_with_analytic_shell():
    ev = PredicateEvaluator(shell=SHELL)
    # arm base at (0, 0, 0.4); target 0.5 m ahead at arm-base height: inside the shell
    s = ev.evaluate(snap(robot_at(), cube("orange#0", [0.5, 0.0, ARM_Z])), [G_ORANGE])
    assert s.holds("aligned", ROBOT, "orange") and s.holds("near", ROBOT, "orange")
    e = s.why("aligned", ROBOT, "orange")
    assert e.values["target_armbase_x_m"] == pytest.approx(0.5)
    assert e.values["shell_probes_inside"] == 1.0
    # 0.1 m ahead: inside the inner (core) ellipsoid -> not in the shell, still near
    ev.reset()
    s = ev.evaluate(snap(robot_at(), cube("orange#0", [0.1, 0.0, ARM_Z])), [G_ORANGE])
    assert s.holds("near", ROBOT, "orange") and not s.holds("aligned", ROBOT, "orange")
    assert s.why("aligned", ROBOT, "orange").note == "target outside the reachability shell"
    # near and in the shell but not stably segmented
    ev.reset()
    s = ev.evaluate(snap(robot_at(), cube("orange#0", [0.5, 0, ARM_Z], stable=False)), [G_ORANGE])
    assert not s.holds("aligned", ROBOT, "orange") and not s.holds("found", "orange")
    assert s.why("aligned", ROBOT, "orange").note == "target not stably segmented"


def test_aligned_uses_arm_base_frame_of_a_rotated_robot():
    ev = PredicateEvaluator(shell=SHELL)
    # robot at (2, 1) facing +y: a target at (2, 1.5) is 0.5 m straight ahead
    s = ev.evaluate(
        snap(robot_at(2, 1, math.pi / 2), cube("orange#0", [2, 1.5, ARM_Z])), [G_ORANGE]
    )
    e = s.why("aligned", ROBOT, "orange")
    assert e.values["target_armbase_x_m"] == pytest.approx(0.5)
    assert e.values["target_armbase_y_m"] == pytest.approx(0.0, abs=1e-12)
    assert s.holds("aligned", ROBOT, "orange")


def test_shell_margin_and_its_hysteresis():
    th = Thresholds(shell_margin_m=0.05)
    ev = PredicateEvaluator(th, shell=SHELL)
    # 0.67 m ahead: centroid inside (0.67 < 0.7) but not with a 5 cm margin
    far = snap(robot_at(), cube("orange#0", [0.67, 0, ARM_Z]))
    assert not ev.evaluate(far, [G_ORANGE]).holds("aligned", ROBOT, "orange")
    ok = snap(robot_at(), cube("orange#0", [0.5, 0, ARM_Z]))
    assert ev.evaluate(ok, [G_ORANGE]).holds("aligned", ROBOT, "orange")
    # once aligned, the margin is the band: stays aligned at 0.67 m
    assert ev.evaluate(far, [G_ORANGE]).holds("aligned", ROBOT, "orange")
    out = snap(robot_at(), cube("orange#0", [0.72, 0, ARM_Z]))
    assert not ev.evaluate(out, [G_ORANGE]).holds("aligned", ROBOT, "orange")


def test_aligned_without_shell_uses_reach_ball():
    ev = PredicateEvaluator(Thresholds(max_reach_m=0.6, shell_margin_m=0.0))
    assert ev.evaluate(snap(robot_at(), cube("orange#0", [0.5, 0, ARM_Z])), [G_ORANGE]).holds(
        "aligned", ROBOT, "orange"
    )
    ev.reset()
    assert not ev.evaluate(snap(robot_at(), cube("orange#0", [0.7, 0, ARM_Z])), [G_ORANGE]).holds(
        "aligned", ROBOT, "orange"
    )


# ----------------------------------------------------------------- holding / handempty
LOADED = GripperReading(0.04, 1.0, True)


def _roi_on(center, n):
    return np.tile(np.asarray(center, float), (n, 1))


def test_holding_needs_current_width_and_roi_points():
    orange = cube("orange#0", [0.5, 0, 0.5])
    th = Thresholds(loaded_current_a=0.6, min_closed_width_m=0.005, min_roi_points=20)
    cases = [
        (LOADED, 25, True, False),
        (GripperReading(0.04, 0.3, True), 25, False, True),  # current too low
        (GripperReading(0.001, 1.0, True), 25, False, True),  # closed on nothing
        (GripperReading(0.04, 1.0, False), 25, False, True),  # not closed
        (LOADED, 10, False, False),  # loaded but the object is not in the ROI
    ]
    for gripper, n_roi, holding, empty in cases:
        a = snap(robot_at(gripper=gripper, roi=_roi_on([0.5, 0, 0.5], n_roi)), orange)
        s = PredicateEvaluator(th).evaluate(a, [G_ORANGE])
        assert s.holds("holding", ROBOT, "orange") is holding, (gripper, n_roi)
        assert s.holds("handempty", ROBOT) is empty, (gripper, n_roi)
        assert s.why("holding", ROBOT, "orange").values["roi_points"] == n_roi


def test_at_most_one_held_object_and_held_semantics():
    orange = cube("orange#0", [0.5, 0, 0.5])
    apple = cube("apple#0", [0.5, 0.3, 0.5])
    bowl = ObjectAnchor(
        "bowl#0", "bowl", 0.9, np.repeat(box_points([0.3, -0.2, 0.3], [0.7, 0.4, 0.6]), 5, 0), 0.0
    )
    roi = np.vstack([_roi_on([0.5, 0, 0.5], 30), _roi_on([0.5, 0.3, 0.5], 25)])
    a = snap(robot_at(gripper=LOADED, roi=roi), orange, apple, bowl)
    g = [G_ORANGE, Grounding("apple", "item", "apple#0"), G_BOWL]
    s = PredicateEvaluator(shell=SHELL).evaluate(a, g)
    assert s.holds("holding", ROBOT, "orange") and not s.holds("holding", ROBOT, "apple")
    assert s.why("holding", ROBOT, "apple").note == "another object has more ROI points"
    # the held orange: near, not aligned, not in the bowl it is carried over
    assert s.holds("near", ROBOT, "orange")
    assert not s.holds("aligned", ROBOT, "orange")
    assert (
        not s.holds("in", "orange", "bowl")
        and s.why("in", "orange", "bowl").note == "object is held"
    )
    assert s.holds("in", "apple", "bowl")


# ----------------------------------------------------------------- found / grounding
def test_found_and_ungrounded_objects():
    a = snap(robot_at(), cube("orange#0", [1, 0, 0.4]), cube("cup#0", [1, 1, 0.4], stable=False))
    g = [
        G_ORANGE,
        Grounding("cup", "item", "cup#0"),
        Grounding("mug", "item", None),
        Grounding("plate", "container", "plate#7"),
    ]
    s = PredicateEvaluator().evaluate(a, g)
    assert s.holds("found", "orange") and not s.holds("found", "cup")
    assert not s.holds("found", "mug") and not s.holds("near", ROBOT, "mug")
    assert s.why("near", ROBOT, "mug").note == "not grounded (no anchor id yet)"
    assert "not in A_t" in s.why("found", "plate").note
    assert not s.holds("in", "orange", "plate")


def test_evidence_for_every_evaluated_atom():
    a = snap(robot_at(), cube("orange#0", [0.5, 0, 0.4]), cube("bowl#0", [1, 0, 0.4], half=0.1))
    g = [G_ORANGE, Grounding("apple", "item", None), G_BOWL]
    s = PredicateEvaluator().evaluate(a, g)
    keys = list(s.evidence)
    # found/near/aligned x 3, holding x 2, handempty, in x 2
    assert len(keys) == len(s.evidence) == 9 + 2 + 1 + 2
    assert len(set(keys)) == len(keys)
    for atom in keys:
        e = s.evidence[atom]
        assert e.atom == atom and e.holds == (atom in s.atoms)
    for atom in s.atoms:
        assert atom in s.evidence
    assert Atom("near", (ROBOT, "ghost")) not in s.evidence
    assert s.why("near", ROBOT, "ghost") is None


# ----------------------------------------------------------------- hysteresis
def test_near_hysteresis_band_hand_computed():
    th = Thresholds(eps_near_m=0.8, near_band_m=0.1)
    ev = PredicateEvaluator(th)

    def near_at(d):
        return ev.evaluate(snap(robot_at(), cube("orange#0", [d, 0, 0.4])), [G_ORANGE]).holds(
            "near", ROBOT, "orange"
        )

    assert not near_at(0.85)  # from off: needs <= 0.8
    assert near_at(0.8)
    assert near_at(0.85) and near_at(0.9)  # stays on inside the band
    assert not near_at(0.91)
    assert not near_at(0.85)
    ev.reset()
    assert near_at(0.78)
    ev.reset()
    assert not near_at(0.85)


def test_raising_call_leaves_hysteresis_unchanged():
    th = Thresholds(eps_near_m=0.8, near_band_m=0.1)
    ev = PredicateEvaluator(th)
    assert ev.evaluate(snap(robot_at(), cube("orange#0", [0.7, 0, 0.4])), [G_ORANGE]).holds(
        "near", ROBOT, "orange"
    )
    bad = cube("orange#0", [0.7, 0, 0.4])
    object.__setattr__(bad, "centroid", np.array([np.nan, 0.0, 0.4]))
    with pytest.raises(AnchorValueError, match=r"'orange#0'.*'orange'"):
        ev.evaluate(snap(robot_at(), bad), [G_ORANGE])
    with pytest.raises(AnchorValueError, match="duplicate"):
        ev.evaluate(snap(robot_at()), [G_ORANGE, G_ORANGE])
    # still remembers near: 0.85 is inside the band
    assert ev.evaluate(snap(robot_at(), cube("orange#0", [0.85, 0, 0.4])), [G_ORANGE]).holds(
        "near", ROBOT, "orange"
    )


# ----------------------------------------------------------------- bad input
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_clouds_raise_naming_the_anchor(bad):
    pts = np.repeat(box_points([0, 0, 0], [0.1, 0.1, 0.1]), 5, 0)
    pts[3, 1] = bad
    with pytest.raises(AnchorValueError, match="'orange#0'"):
        ObjectAnchor("orange#0", "orange", 0.9, pts, 0.0)
    # an anchor whose points were swapped after construction is caught by the evaluator
    o = cube("orange#0", [0.5, 0, 0.4])
    object.__setattr__(o, "aabb", type(o.aabb)(np.zeros(3), np.ones(3)))
    object.__setattr__(o, "centroid", np.array([0.0, bad, 0.0]))
    with pytest.raises(AnchorValueError, match=r"orange#0.*non-finite"):
        PredicateEvaluator().evaluate(snap(robot_at(), o), [G_ORANGE])


def test_empty_cloud_raises_naming_the_anchor():
    with pytest.raises(AnchorValueError, match=r"'orange#0'.*empty"):
        ObjectAnchor("orange#0", "orange", 0.9, np.zeros((0, 3)), 0.0)
    o = cube("orange#0", [0.5, 0, 0.4])
    object.__setattr__(o, "points_world", np.zeros((0, 3)))
    with pytest.raises(AnchorValueError, match=r"'orange#0'.*no points"):
        PredicateEvaluator().evaluate(snap(robot_at(), o), [G_ORANGE])


def test_bad_arguments():
    with pytest.raises(AnchorTypeError):
        PredicateEvaluator().evaluate({"orange#0": None}, [G_ORANGE])  # type: ignore[arg-type]
    with pytest.raises(AnchorTypeError):
        PredicateEvaluator(thresholds={"eps_near_m": 1.0})  # type: ignore[arg-type]
    with pytest.raises(AnchorTypeError):
        PredicateEvaluator(shell=object())  # type: ignore[arg-type]
    with pytest.raises(AnchorValueError, match="reserved"):
        Grounding(ROBOT, "item", None)
    with pytest.raises(AnchorValueError, match="PDDL-safe"):
        Grounding("Red Mug", "item", None)
    with pytest.raises(AnchorValueError, match="kind"):
        Grounding("mug", "thing", None)  # type: ignore[arg-type]


# ----------------------------------------------------------------- thresholds config
def test_thresholds_load_from_yaml_and_mapping(tmp_path):
    p = tmp_path / "th.yaml"
    p.write_text("eps_near_m: 1.2\neps_in: 0.6\nmin_roi_points: 10\n", encoding="utf-8")
    th = load_config(Thresholds, p)
    assert th.eps_near_m == 1.2 and th.eps_in == 0.6 and th.min_roi_points == 10
    assert th.loaded_current_a == Thresholds().loaded_current_a
    with pytest.raises(AnchorConfigError, match="eps_nearr"):
        load_config(Thresholds, {"eps_nearr": 1.0})
    with pytest.raises(AnchorConfigError, match="eps_in"):
        load_config(Thresholds, {"eps_in": 1.5})
    with pytest.raises(AnchorConfigError, match="min_roi_points"):
        load_config(Thresholds, {"min_roi_points": "many"})
    cfg = Thresholds(stability_k=2, stability_m=4, stability_min_points=12).tracker_config(
        match_distance_m=0.4
    )
    assert (cfg.stability_k, cfg.stability_m, cfg.min_points, cfg.match_distance_m) == (
        2,
        4,
        12,
        0.4,
    )


# ----------------------------------------------------------------- extension point
class Open(Rule):
    """open(c): the drawer's box is deeper than 15 cm along x."""

    predicate = "open"
    parameters = ("container",)

    def evaluate(self, context: RuleContext, args):
        drawer = context.anchor(args[0])
        if drawer is None:
            return Verdict(False, note="not found")
        depth = float(drawer.aabb.extent[0])
        thr = 0.12 if context.was_true("open", *args) else 0.15
        return Verdict(
            depth >= thr, {"depth_m": depth}, {"min_depth_m": thr}, depth - thr, (drawer.id,)
        )


class ReachableWhileEmpty(Rule):
    predicate = "reachable-empty"
    parameters = ("robot", "thing")

    def evaluate(self, context, args):
        ok = context.holds("aligned", *args) and context.holds("handempty", ROBOT)
        return Verdict(ok)


def _drawer(depth):
    return ObjectAnchor(
        "drawer#0",
        "drawer",
        0.9,
        np.repeat(box_points([1, 0, 0.3], [1 + depth, 0.4, 0.5]), 5, 0),
        0.0,
    )


def test_user_rule_registered_without_editing_the_library():
    ev = PredicateEvaluator(shell=SHELL)
    ev.register(Open())
    ev.register(ReachableWhileEmpty())
    g = [Grounding("drawer", "container", "drawer#0"), G_ORANGE]
    s = ev.evaluate(snap(robot_at(), _drawer(0.2), cube("orange#0", [0.5, 0, ARM_Z])), g)
    assert s.holds("open", "drawer")
    assert s.why("open", "drawer").values["depth_m"] == pytest.approx(0.2)
    assert s.holds("reachable-empty", ROBOT, "orange")
    assert not s.holds("reachable-empty", ROBOT, "drawer")
    # the user rule's own hysteresis sees the previous verdict
    assert ev.evaluate(snap(robot_at(), _drawer(0.13)), g).holds("open", "drawer")
    assert not ev.evaluate(snap(robot_at(), _drawer(0.11)), g).holds("open", "drawer")
    with pytest.raises(AnchorValueError, match="already defined"):
        ev.register(Open())
    with pytest.raises(AnchorValueError, match="already defined"):

        class Near(Open):
            predicate = "near"

        ev.register(Near())
    with pytest.raises(AnchorTypeError):
        ev.register(object())  # type: ignore[arg-type]
    ev.unregister("open")
    assert Atom("open", ("drawer",)) not in ev.evaluate(snap(robot_at(), _drawer(0.2)), g).evidence


def test_user_rule_that_raises_is_wrapped_and_state_kept():
    class Broken(Rule):
        predicate = "broken"
        parameters = ("item",)

        def evaluate(self, context, args):
            raise ZeroDivisionError("oops")

    th = Thresholds(eps_near_m=0.8, near_band_m=0.1)
    ev = PredicateEvaluator(th)
    ev.evaluate(snap(robot_at(), cube("orange#0", [0.7, 0, 0.4])), [G_ORANGE])
    ev.register(Broken())
    with pytest.raises(AnchorAdapterError, match=r"broken.*ZeroDivisionError"):
        ev.evaluate(snap(robot_at(), cube("orange#0", [0.85, 0, 0.4])), [G_ORANGE])
    ev.unregister("broken")
    assert ev.evaluate(snap(robot_at(), cube("orange#0", [0.85, 0, 0.4])), [G_ORANGE]).holds(
        "near", ROBOT, "orange"
    )


def test_no_groundings_gives_only_handempty():
    s = PredicateEvaluator().evaluate(snap(robot_at(gripper=LOADED)), [])
    assert s.atoms == frozenset() and list(s.evidence) == [Atom("handempty", (ROBOT,))]
    assert s.why("handempty", ROBOT).note.startswith("gripper closed")


def test_state_with_lazy_evidence_pickles():
    import pickle

    a = snap(robot_at(), cube("orange#0", [0.5, 0, 0.4]), cube("bowl#0", [1, 0, 0.4], half=0.1))
    s = PredicateEvaluator(shell=SHELL).evaluate(a, [G_ORANGE, G_BOWL])
    s2 = pickle.loads(pickle.dumps(s))
    assert s2.atoms == s.atoms
    assert list(s2.evidence) == list(s.evidence)
    assert all(s2.evidence[k] == s.evidence[k] for k in s.evidence)


def test_loaded_reading_needs_both_the_current_and_the_width():
    th = Thresholds()
    c, w = th.loaded_current_a, th.min_closed_width_m
    assert th.loaded(GripperReading(w, c, True))
    assert not th.loaded(GripperReading(w, c - 1e-6, True))
    assert not th.loaded(GripperReading(w - 1e-6, c, True))
