import math

import numpy as np
import pytest

from anchor.errors import AnchorValueError
from anchor.geometry import Pose2, Pose3
from anchor.types import CameraSpec, Detection, GripperReading
from anchor.world import ObjectTracker, RobotAnchor, TrackerConfig, build_anchors
from anchor.world.tracking import frustum_visibility


def _blob(center, n=60, seed=0, r=0.03):
    rng = np.random.default_rng(seed)
    return np.asarray(center, dtype=float) + rng.uniform(-r, r, (n, 3))


def _det(label, center, n=60, seed=0, conf=0.9):
    return Detection(label, conf, _blob(center, n, seed))


def test_slowly_moving_object_keeps_one_id_without_flag():
    tr = ObjectTracker()
    ids = set()
    for k in range(40):
        a = tr.update([_det("orange", [1.0 + 0.02 * k, 0.5, 0.4], seed=k)], t=0.1 * k)
        assert len(a) == 1
        ids |= set(a)
        (anchor,) = a.values()
        assert not anchor.displaced
    assert ids == {"orange#0"}
    assert anchor.centroid[0] == pytest.approx(1.78, abs=0.02)


def test_jump_keeps_id_and_flags_displacement_then_clears():
    cfg = TrackerConfig(displaced_hold_s=1.0)
    tr = ObjectTracker(cfg)
    for k in range(5):
        tr.update([_det("orange", [1.0, 0.5, 0.4], seed=k)], t=0.1 * k)
    a = tr.update([_det("orange", [1.8, 0.9, 0.4], seed=9)], t=0.5)
    assert list(a) == ["orange#0"]
    assert a["orange#0"].displaced
    assert a["orange#0"].stable
    a = tr.update([_det("orange", [1.8, 0.9, 0.4], seed=10)], t=1.0)
    assert a["orange#0"].displaced
    a = tr.update([_det("orange", [1.8, 0.9, 0.4], seed=11)], t=1.6)
    assert not a["orange#0"].displaced


def test_stability_k_of_m_and_min_points():
    cfg = TrackerConfig(stability_k=3, stability_m=5, min_points=30)
    tr = ObjectTracker(cfg)
    a = tr.update([_det("cup", [0, 0, 0])], 0.0)
    assert not a["cup#0"].stable and a["cup#0"].stability == pytest.approx(0.2)
    a = tr.update([_det("cup", [0, 0, 0], n=10)], 0.1)  # too few points: does not count
    assert a["cup#0"].stability == pytest.approx(0.2)
    a = tr.update([_det("cup", [0, 0, 0])], 0.2)
    assert not a["cup#0"].stable
    a = tr.update([_det("cup", [0, 0, 0])], 0.3)
    assert a["cup#0"].stable and a["cup#0"].stability == pytest.approx(0.6)


def test_two_objects_same_label_get_distinct_ids_and_keep_them():
    tr = ObjectTracker()
    for k in range(5):
        a = tr.update(
            [_det("cup", [2.0, 0, 0], seed=2 * k), _det("cup", [0.0, 0, 0], seed=2 * k + 1)],
            0.1 * k,
        )
    cents = {i: a[i].centroid[0] for i in a}
    assert set(cents) == {"cup#0", "cup#1"}
    assert cents["cup#0"] == pytest.approx(2.0, abs=0.05)
    assert cents["cup#1"] == pytest.approx(0.0, abs=0.05)


def test_label_mismatch_never_associates():
    tr = ObjectTracker()
    tr.update([_det("cup", [0, 0, 0])], 0.0)
    a = tr.update([_det("bowl", [0, 0, 0]), _det("cup", [0, 0, 0])], 0.1)
    assert set(a) == {"cup#0", "bowl#0"}


def test_in_view_miss_expires_out_of_view_keeps_stability():
    cfg = TrackerConfig(max_missed_in_view=3)
    tr = ObjectTracker(cfg)
    for k in range(5):
        tr.update([_det("cup", [0, 0, 0], seed=k)], 0.1 * k)
    # not looked at: nothing changes, however long
    never = lambda pts: np.zeros(len(pts), dtype=bool)  # noqa: E731
    for k in range(20):
        a = tr.update([], 1.0 + k, in_view=never)
    assert a["cup#0"].stable and a["cup#0"].stability == pytest.approx(1.0)
    # looked at and not seen: stability drops, then the track expires
    a = tr.update([], 30.0)
    assert a["cup#0"].stability == pytest.approx(0.8)
    tr.update([], 30.1)
    a = tr.update([], 30.2)
    assert "cup#0" not in a


def test_max_age_expiry():
    tr = ObjectTracker(TrackerConfig(max_age_s=5.0))
    tr.update([_det("cup", [0, 0, 0])], 0.0)
    never = lambda pts: np.zeros(len(pts), dtype=bool)  # noqa: E731
    assert "cup#0" in tr.update([], 5.0, in_view=never)
    assert "cup#0" not in tr.update([], 5.1, in_view=never)


def test_bad_updates_leave_tracker_unchanged():
    tr = ObjectTracker()
    tr.update([_det("cup", [0, 0, 0])], 1.0)
    before = dict(tr.anchors())
    with pytest.raises(AnchorValueError, match="time"):
        tr.update([_det("cup", [0, 0, 0])], 0.5)
    with pytest.raises(AnchorValueError, match="time"):
        tr.update([], math.nan)
    with pytest.raises(AnchorValueError, match="Detection"):
        tr.update(["cup"], 2.0)  # type: ignore[list-item]
    with pytest.raises(AnchorValueError, match="in_view"):
        tr.update([], 2.0, in_view=lambda p: np.ones(7, dtype=bool))
    after = tr.anchors()
    assert set(after) == set(before) and tr.t == 1.0
    assert after["cup#0"].stability == before["cup#0"].stability
    with pytest.raises(AnchorValueError, match="non-finite"):
        Detection("cup", 0.9, [[0, np.nan, 0]])
    # empty detections are ignored, not turned into anchors
    assert "cup#1" not in tr.update([Detection("cup", 0.9, np.zeros((0, 3)))], 2.0)


def test_frustum_visibility_camera_looking_along_world_x():
    # optical axis +z of the camera along world +x: R columns are camera axes in world
    R = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    cam = Pose3(R, [0.0, 0.0, 1.0])
    spec = CameraSpec(math.radians(90), math.radians(60), 0.2, 3.0)
    vis = frustum_visibility(cam, spec)
    pts = np.array(
        [[1.0, 0.0, 1.0], [1.0, 0.9, 1.0], [1.0, 1.1, 1.0], [-1.0, 0, 1.0], [4.0, 0, 1.0]]
    )
    assert vis(pts).tolist() == [True, True, False, False, False]


def test_build_anchors_snapshot():
    tr = ObjectTracker()
    tr.update([_det("cup", [1, 0, 0.5])], 3.0)
    robot = RobotAnchor(
        Pose2(0, 0, 0),
        Pose3.identity(),
        GripperReading(0.08, 0.1, False),
        Pose3.identity(),
        timestamp=3.0,
    )
    snap = build_anchors(robot, tr)
    assert snap.t == 3.0 and list(snap) == ["cup#0"] and snap.robot is robot
    assert tr.snapshot(robot, t=4.0).t == 4.0
