"""Hand geometry of the grasp, drop orientations, look-around headings, carried anchors."""

import math

import numpy as np
import pytest

from anchor.errors import AnchorValueError
from anchor.geometry import Pose3
from anchor.primitives import PrimitiveConfig
from anchor.primitives.find import ObjFind
from anchor.primitives.grasp import hand_boxes, hand_clear, support_height
from anchor.primitives.place import pitched_rotation, top_down_rotation
from anchor.types import Detection
from anchor.world import ObjectTracker

CFG = PrimitiveConfig()
TABLE_Z = 0.45


def grasp_frame(approach, closing):
    a = np.asarray(approach, float)
    a /= np.linalg.norm(a)
    c = np.asarray(closing, float)
    c -= (c @ a) * a
    c /= np.linalg.norm(c)
    return np.column_stack([a, c, np.cross(a, c)])


def table_points(n=2000, seed=0):
    rng = np.random.default_rng(seed)
    xy = rng.uniform([-0.3, -0.3], [0.3, 0.3], (n, 2))
    return np.column_stack([xy, np.full(n, TABLE_Z)])


def test_hand_boxes_layout():
    boxes = hand_boxes(0.088, CFG)
    lo, hi = boxes[:, 0], boxes[:, 1]
    # fingers: inner faces at +-44 mm, tips 13 mm past the TCP, 71.4 mm long
    assert lo[0, 1] == pytest.approx(0.044) and hi[1, 1] == pytest.approx(-0.044)
    assert hi[0, 0] == pytest.approx(0.013) and hi[0, 0] - lo[0, 0] == pytest.approx(0.0714)
    # housing: 174 mm wide along the closing axis, its front face 61 mm behind the TCP
    assert hi[2, 1] - lo[2, 1] == pytest.approx(0.174) and hi[2, 0] == pytest.approx(-0.061)
    swept = hand_boxes(0.088, CFG, 0.08)
    assert np.allclose(swept[:, 0, 0], lo[:, 0] - 0.08) and np.allclose(swept[:, 1], hi)


def test_tilted_closing_axis_drives_the_lower_finger_into_the_table():
    # a 45-degree approach to an orange (centre 38 mm above the table)
    centre = np.array([0.0, 0.0, TABLE_Z + 0.038])
    approach = [math.cos(math.pi / 4), 0.0, -math.sin(math.pi / 4)]
    level_closing = Pose3(grasp_frame(approach, [0, 1, 0]), centre)
    # closing axis in the vertical plane (the failure the simulator reported as arm_collision)
    vertical_closing = Pose3(grasp_frame(approach, [1, 0, 1]), centre)
    pts = table_points()
    assert hand_clear(level_closing, 0.088, pts, TABLE_Z, CFG)
    assert not hand_clear(vertical_closing, 0.088, pts, TABLE_Z, CFG)
    # the support plane alone decides it too (no points seen)
    assert not hand_clear(vertical_closing, 0.088, np.zeros((0, 3)), TABLE_Z, CFG)


def test_level_grasp_needs_room_for_the_housing():
    approach = [1.0, 0.0, 0.0]
    R = grasp_frame(approach, [0, 1, 0])
    pts = table_points()
    # the 60 mm housing is centred on the TCP: 38 mm up it clears the table, 20 mm up it does not
    assert hand_clear(Pose3(R, [0, 0, TABLE_Z + 0.038]), 0.088, pts, TABLE_Z, CFG)
    assert not hand_clear(Pose3(R, [0, 0, TABLE_Z + 0.020]), 0.088, pts, TABLE_Z, CFG)


def test_obstacle_points_in_the_finger_path_block_the_grasp():
    R = grasp_frame([0, 0, -1.0], [0, 1, 0])  # top-down, closing along y
    T = Pose3(R, [0.0, 0.0, TABLE_Z + 0.04])
    post = np.column_stack(
        [np.zeros(20), np.full(20, 0.05), np.linspace(TABLE_Z + 0.03, TABLE_Z + 0.09, 20)]
    )  # a thin post where the +y finger descends
    assert hand_clear(T, 0.088, table_points(), TABLE_Z, CFG)
    assert not hand_clear(T, 0.088, np.vstack([table_points(), post]), TABLE_Z, CFG)
    # with a narrower opening the finger passes inside the post
    assert hand_clear(T, 0.06, np.vstack([table_points(), post]), TABLE_Z, CFG)


def test_support_height_is_the_table_around_the_object():
    rng = np.random.default_rng(1)
    obj = rng.normal([0, 0, TABLE_Z + 0.04], 0.015, (300, 3))
    obj[:, 2] = np.maximum(obj[:, 2], TABLE_Z + 0.012)  # lowest visible point above the table
    assert support_height(obj, table_points()) == pytest.approx(TABLE_Z, abs=1e-9)
    assert support_height(obj, np.zeros((0, 3))) == pytest.approx(obj[:, 2].min())


def test_pitched_rotation_spans_top_down_to_level():
    for yaw in (0.0, 0.7, -2.0):
        assert np.allclose(pitched_rotation(yaw, math.pi / 2), top_down_rotation(yaw), atol=1e-12)
        R = pitched_rotation(yaw, math.radians(30))
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.linalg.det(R) == pytest.approx(1)
        assert R[2, 0] == pytest.approx(-0.5) and R[2, 1] == pytest.approx(0.0)  # closing level
        assert np.allclose(pitched_rotation(yaw, 0.0)[:, 0], [math.cos(yaw), math.sin(yaw), 0])


def test_look_around_covers_the_camera_fov():
    find = ObjFind(CFG)
    # the D435i model's 79.8-degree FOV needs 6 headings with 10 % overlap (4 leave gaps)
    assert find.headings(math.radians(79.8)) == 6
    assert find.headings(math.radians(150.0)) == CFG.look_headings
    assert ObjFind(PrimitiveConfig(look_overlap=0.0)).headings(math.pi / 2) == 4
    with pytest.raises(AnchorValueError, match="look_overlap"):
        PrimitiveConfig(look_overlap=1.0)


def test_tracker_carries_a_held_track_rigidly():
    tracker = ObjectTracker()
    pts = np.random.default_rng(2).normal([1.0, 0.0, 0.5], 0.02, (50, 3))
    tracker.update([Detection("apple", 0.9, pts)], 0.0)
    (tid,) = tracker.anchors()
    c, s = math.cos(0.3), math.sin(0.3)
    move = Pose3(np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]), [0.1, -0.2, 0.3])
    tracker.carry(tid, move, 1.0)
    anchor = tracker.anchors()[tid]
    assert np.allclose(anchor.points_world, move.apply(pts))
    assert anchor.last_seen == 1.0
    with pytest.raises(AnchorValueError, match="no track"):
        tracker.carry("mug#7", move, 1.0)
