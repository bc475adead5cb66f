"""Scenario: detections -> tracker -> A_t -> G(A_t) over a short pick-and-place, known answers."""

import numpy as np

from anchor.geometry import Pose2
from anchor.predicates import ROBOT, Grounding, PredicateEvaluator, ShellLike, Thresholds
from anchor.reachability.shell import DualEllipsoidShell, Ellipsoid
from anchor.types import Detection, GripperReading
from anchor.world import ObjectTracker, RobotAnchor, build_anchors

SHELL = DualEllipsoidShell(Ellipsoid.sphere([0, 0, 0], 0.75), Ellipsoid.sphere([0, 0, 0], 0.2))
OPEN = GripperReading(0.08, 0.05, False)
LOADED = GripperReading(0.05, 1.1, True)


def blob(center, half, n, seed):
    rng = np.random.default_rng(seed)
    return np.asarray(center, float) + rng.uniform(-1, 1, (n, 3)) * np.asarray(half, float)


def robot(x, gripper=OPEN, roi=None, t=0.0):
    base = Pose2(x, 0.0, 0.0)
    return RobotAnchor(
        base,
        base.to_pose3(0.4),
        gripper,
        base.to_pose3(1.0),
        np.zeros((0, 3)) if roi is None else roi,
        timestamp=t,
    )


def test_dual_ellipsoid_shell_is_shell_like():
    assert isinstance(SHELL, ShellLike)


def test_pick_and_place_sequence():
    th = Thresholds()
    tracker = ObjectTracker(th.tracker_config())
    ev = PredicateEvaluator(th, shell=SHELL)
    orange_at = np.array([2.5, 0.0, 0.45])
    bowl_at = np.array([4.0, 0.0, 0.35])
    g = [Grounding("orange", "item", "orange#0"), Grounding("bowl", "container", "bowl#0")]
    t = 0.0

    def frame(robot_x, orange_c, gripper=OPEN, roi=None, seed=0):
        nonlocal t
        t += 0.2
        dets = [
            Detection("orange", 0.9, blob(orange_c, [0.03] * 3, 80, seed)),
            Detection("bowl", 0.8, blob(bowl_at, [0.12, 0.12, 0.05], 200, seed + 1)),
        ]
        tracker.update(dets, t)
        return ev.evaluate(build_anchors(robot(robot_x, gripper, roi, t), tracker), g)

    # first frame far away: seen but not yet stable -> not found
    s = frame(0.0, orange_at, seed=1)
    assert not s.holds("found", "orange") and s.holds("handempty", ROBOT)
    assert "not yet stable" in s.why("found", "orange").note
    frame(0.0, orange_at, seed=2)
    s = frame(0.0, orange_at, seed=3)  # k = 3 of the last 5 frames
    assert s.holds("found", "orange") and s.holds("found", "bowl")
    assert not s.holds("near", ROBOT, "orange")
    # drive to 0.5 m behind the orange: near and aligned (0.5 m ahead of the arm base)
    s = frame(2.0, orange_at, seed=4)
    assert s.holds("aligned", ROBOT, "orange") and s.holds("near", ROBOT, "orange")
    assert not s.holds("near", ROBOT, "bowl")
    # grasp: loaded gripper and the orange's points in the wrist ROI
    lifted = orange_at + np.array([0.0, 0.0, 0.2])
    roi = blob(lifted, [0.02] * 3, 40, 9)
    s = frame(2.0, lifted, LOADED, roi, seed=5)
    assert s.holds("holding", ROBOT, "orange") and not s.holds("handempty", ROBOT)
    assert not s.holds("aligned", ROBOT, "orange") and s.holds("near", ROBOT, "orange")
    # carry it over the bowl: still held, so not in the bowl
    over = bowl_at + np.array([0.0, 0.0, 0.15])
    s = frame(3.5, over, LOADED, blob(over, [0.02] * 3, 40, 10), seed=6)
    assert s.holds("holding", ROBOT, "orange") and not s.holds("in", "orange", "bowl")
    assert s.holds("aligned", ROBOT, "bowl")
    # release: the orange rests in the bowl, the gripper is empty
    inside = bowl_at + np.array([0.0, 0.0, 0.02])
    s = frame(3.5, inside, OPEN, seed=7)
    assert s.holds("in", "orange", "bowl") and s.holds("handempty", ROBOT)
    assert not s.holds("holding", ROBOT, "orange")
    ev_in = s.why("in", "orange", "bowl")
    assert ev_in.values["phi_xy"] == 1.0 and ev_in.anchors == ("orange#0", "bowl#0")
    # the orange kept its id through being carried (the carry steps were flagged as jumps)
    assert set(tracker.anchors()) == {"orange#0", "bowl#0"}
