"""Hypothesis properties of G(A_t): axioms, invariances, hysteresis, agreement with the loop."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from anchor.geometry import Pose2
from anchor.predicates import ROBOT, Grounding, PredicateEvaluator, Thresholds, phi_xy
from anchor.predicates.reference import evaluate_reference
from anchor.reachability.shell import DualEllipsoidShell, Ellipsoid
from anchor.types import GripperReading
from anchor.world import Anchors, ObjectAnchor, RobotAnchor

SHELL = DualEllipsoidShell(
    Ellipsoid.from_axes([0.1, 0, 0.1], [0.7, 0.6, 0.5]), Ellipsoid.sphere([0.05, 0, 0.05], 0.2)
)
ARM_Z = 0.4
coord = st.floats(-3.0, 3.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.tuples(coord, coord, st.floats(0, 2), st.floats(0, 2)), min_size=1, max_size=6),
    st.lists(st.tuples(coord, coord, st.floats(0, 2), st.floats(0, 2)), min_size=1, max_size=6),
    coord,
    coord,
    st.integers(0, 3),
)
def test_phi_in_unit_interval_and_invariant_under_rigid_motion(objs, conts, tx, ty, quarter):
    lo_o = np.array([[x, y] for x, y, _, _ in objs])
    hi_o = lo_o + np.array([[w, h] for _, _, w, h in objs])
    lo_c = np.array([[x, y] for x, y, _, _ in conts])
    hi_c = lo_c + np.array([[w, h] for _, _, w, h in conts])
    phi = phi_xy(lo_o, hi_o, lo_c, hi_c)
    assert phi.shape == (len(objs), len(conts))
    assert np.all((phi >= 0.0) & (phi <= 1.0))
    # rigid planar motions that keep boxes axis-aligned: quarter turns + any translation
    pose = Pose2(tx, ty, quarter * math.pi / 2)

    def move(lo, hi):
        corners = np.stack(
            [lo, hi, np.column_stack([lo[:, 0], hi[:, 1]]), np.column_stack([hi[:, 0], lo[:, 1]])],
            axis=1,
        )
        moved = pose.apply(corners.reshape(-1, 2)).reshape(-1, 4, 2)
        return moved.min(axis=1), moved.max(axis=1)

    phi2 = phi_xy(*move(lo_o, hi_o), *move(lo_c, hi_c))
    # degenerate (zero-area) object boxes sit on a boundary case; compare the others
    area = np.prod(hi_o - lo_o, axis=1)
    ok = area > 1e-6
    np.testing.assert_allclose(phi2[ok], phi[ok], atol=1e-6)


def _scene(draw):
    """A random finite scene: objects (items and containers), robot, gripper, ROI points."""
    n = draw(st.integers(1, 7))
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    objs, gs = {}, []
    for k in range(n):
        kind = "container" if draw(st.booleans()) else "item"
        c = np.array([draw(coord) * 0.5, draw(coord) * 0.5, draw(st.floats(0.0, 1.0))])
        if objs and draw(st.booleans()):
            # stack it on (or next to) an earlier object so that `in` is exercised
            c = next(reversed(objs.values())).centroid + rng.normal(0, 0.05, 3)
        ext = np.array(
            [draw(st.floats(0.0, 0.4)), draw(st.floats(0.0, 0.4)), draw(st.floats(0.0, 0.3))]
        )
        m = draw(st.integers(1, 80))
        pts = c + rng.uniform(-0.5, 0.5, (m, 3)) * ext
        stable = draw(st.booleans())
        oid = f"o{k}#0"
        objs[oid] = ObjectAnchor(
            oid, f"o{k}", 0.5, pts, 0.0, stability=float(stable), stable=stable
        )
        anchor_id = oid if draw(st.integers(0, 5)) else draw(st.sampled_from([None, "ghost#1"]))
        gs.append(Grounding(f"o{k}", kind, anchor_id))
    base = Pose2(draw(coord) * 0.3, draw(coord) * 0.3, draw(st.floats(-math.pi, math.pi)))
    gripper = GripperReading(
        draw(st.floats(0.0, 0.09)), draw(st.floats(0.0, 1.5)), draw(st.booleans())
    )
    roi_parts = [np.zeros((0, 3))]
    for oid in draw(st.lists(st.sampled_from(sorted(objs)), max_size=2)):
        roi_parts.append(objs[oid].centroid + rng.normal(0, 0.01, (draw(st.integers(0, 40)), 3)))
    robot = RobotAnchor(
        base, base.to_pose3(ARM_Z), gripper, base.to_pose3(1.0), np.vstack(roi_parts)
    )
    return Anchors(0.0, robot, objs), gs


scenes = st.composite(lambda draw: _scene(draw))()


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(scenes, min_size=1, max_size=3), st.booleans())
def test_evaluator_matches_loop_reference_and_axioms(seq, use_shell):
    """Over a sequence of cycles (hysteresis included) the vectorised evaluator agrees with the
    per-object loop, never raises on finite input, and aligned => near always holds."""
    th = Thresholds(shell_margin_m=0.03)
    shell = SHELL if use_shell else None
    ev = PredicateEvaluator(th, shell=shell)
    prev, prev_loaded = frozenset(), False
    for anchors, gs in seq:
        # the reference needs the same names across cycles to mean the same objects
        s = ev.evaluate(anchors, gs)
        ref, _, prev_loaded = evaluate_reference(anchors, gs, th, shell, prev, prev_loaded)
        assert s.atoms == ref
        prev = ref
        for g in gs:
            if s.holds("aligned", ROBOT, g.name):
                assert s.holds("near", ROBOT, g.name)
        held = [g.name for g in gs if s.holds("holding", ROBOT, g.name)]
        assert len(held) <= 1
        if held:
            assert not s.holds("handempty", ROBOT)
        for atom in s.atoms:
            assert s.evidence[atom].holds


@settings(max_examples=100, deadline=None)
@given(scenes, coord, coord)
def test_near_unchanged_under_common_translation(scene, dx, dy):
    anchors, gs = scene
    r = anchors.robot
    base = Pose2(r.base_pose.x + dx, r.base_pose.y + dy, r.base_pose.theta)
    shift = np.array([dx, dy, 0.0])
    moved = {
        k: ObjectAnchor(
            o.id, o.label, o.confidence, o.points_world + shift, 0.0, o.stability, o.stable
        )
        for k, o in anchors.objects.items()
    }
    robot2 = RobotAnchor(
        base, base.to_pose3(ARM_Z), r.gripper, r.camera_pose, r.wrist_roi_points + shift
    )
    s1 = PredicateEvaluator().evaluate(anchors, gs)
    s2 = PredicateEvaluator().evaluate(Anchors(0.0, robot2, moved), gs)
    for g in gs:
        d1 = s1.why("near", ROBOT, g.name).values.get("distance_m")
        d2 = s2.why("near", ROBOT, g.name).values.get("distance_m")
        if d1 is not None:
            assert d2 == pytest.approx(d1, abs=1e-9)
            # exact threshold ties could flip by rounding; away from them the verdict is equal
            if abs(d1 - Thresholds().eps_near_m) > 1e-9:
                assert s1.holds("near", ROBOT, g.name) == s2.holds("near", ROBOT, g.name)


def _one(d, y=0.0):
    pts = np.array([[d, y, 0.4]]) + np.array([[0.01, 0, 0], [-0.01, 0, 0]])
    return ObjectAnchor("o#0", "o", 0.9, pts, 0.0)


OPEN = GripperReading(0.08, 0.0, False)


def _robot(gripper=OPEN, roi=None):
    base = Pose2(0, 0, 0)
    return RobotAnchor(
        base,
        base.to_pose3(ARM_Z),
        gripper,
        base.to_pose3(1.0),
        np.zeros((0, 3)) if roi is None else roi,
    )


@settings(max_examples=100, deadline=None)
@given(st.booleans(), st.lists(st.floats(0.0, 1.0), min_size=1, max_size=10))
def test_no_toggle_inside_the_near_band(start_on, fractions):
    th = Thresholds(eps_near_m=0.8, near_band_m=0.1)
    ev = PredicateEvaluator(th)
    g = [Grounding("o", "item", "o#0")]
    first = ev.evaluate(Anchors(0.0, _robot(), {"o#0": _one(0.5 if start_on else 1.5)}), g)
    assert first.holds("near", ROBOT, "o") is start_on
    for f in fractions:
        d = 0.8 + 1e-6 + f * (0.1 - 2e-6)  # strictly inside (eps, eps + band)
        s = ev.evaluate(Anchors(0.0, _robot(), {"o#0": _one(d)}), g)
        assert s.holds("near", ROBOT, "o") is start_on


@settings(max_examples=100, deadline=None)
@given(st.booleans(), st.lists(st.floats(0.0, 1.0), min_size=1, max_size=10))
def test_no_toggle_inside_the_current_band(start_on, fractions):
    th = Thresholds(loaded_current_a=0.6, current_band_a=0.2, min_roi_points=5, roi_points_band=0)
    ev = PredicateEvaluator(th)
    g = [Grounding("o", "item", "o#0")]
    obj = {"o#0": _one(0.5)}
    roi = np.tile([[0.5, 0.0, 0.4]], (10, 1))
    first = ev.evaluate(
        Anchors(0.0, _robot(GripperReading(0.04, 1.0 if start_on else 0.1, True), roi), obj), g
    )
    assert first.holds("holding", ROBOT, "o") is start_on
    for f in fractions:
        current = 0.4 + 1e-6 + f * (0.2 - 2e-6)
        s = ev.evaluate(Anchors(0.0, _robot(GripperReading(0.04, current, True), roi), obj), g)
        assert s.holds("holding", ROBOT, "o") is start_on
        assert s.holds("handempty", ROBOT) is not start_on
