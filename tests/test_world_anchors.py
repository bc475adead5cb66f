import numpy as np
import pytest

from anchor.errors import AnchorValueError
from anchor.geometry import Pose2, Pose3
from anchor.types import GripperReading
from anchor.world import Anchors, ObjectAnchor, RobotAnchor


def _robot():
    return RobotAnchor(
        Pose2(0, 0, 0), Pose3.identity(), GripperReading(0.08, 0.0, False), Pose3.identity()
    )


def _obj(id_, label, conf, stable=True):
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 0.5], [2.0, 1.0, 1.0]])
    return ObjectAnchor(id_, label, conf, pts, 1.0, stable=stable)


def test_object_anchor_derived_geometry_is_exact_and_read_only():
    o = _obj("cup#0", "cup", 0.5)
    np.testing.assert_allclose(o.centroid, [1.0, 1.0, 0.5])
    np.testing.assert_array_equal(o.aabb.lo, [0, 0, 0])
    np.testing.assert_array_equal(o.aabb.hi, [2, 2, 1])
    assert o.box_xy.area == 4.0
    with pytest.raises(ValueError):
        o.points_world[0, 0] = 5.0


def test_object_anchor_rejects_bad_values_naming_the_id():
    with pytest.raises(AnchorValueError, match="'cup#0'"):
        _obj("cup#0", "cup", 1.5)
    with pytest.raises(AnchorValueError, match="'cup#1'"):
        ObjectAnchor("cup#1", "cup", 0.5, [[0, 0, np.inf]], 0.0)
    with pytest.raises(AnchorValueError, match="'cup#2'"):
        ObjectAnchor("cup#2", "cup", 0.5, np.zeros((0, 3)), 0.0)
    with pytest.raises(AnchorValueError):
        RobotAnchor(
            Pose2(0, 0),
            Pose3.identity(),
            GripperReading(0, 0, False),
            Pose3.identity(),
            np.array([[np.nan, 0, 0]]),
        )


def test_anchors_snapshot_lookup_and_ranking():
    objs = [
        _obj("cup#0", "cup", 0.5),
        _obj("cup#1", "cup", 0.9, stable=False),
        _obj("bowl#0", "bowl", 0.7),
    ]
    a = Anchors(2.0, _robot(), {o.id: o for o in objs})
    assert len(a) == 3 and set(a) == {"cup#0", "cup#1", "bowl#0"}
    assert [o.id for o in a.with_label("cup")] == ["cup#1", "cup#0"]
    assert a.best("cup").id == "cup#1"
    assert a.best("cup", stable_only=True).id == "cup#0"
    assert a.best("plate") is None
    with pytest.raises(AnchorValueError, match="no object anchor 'plate#0'"):
        a["plate#0"]
    with pytest.raises(TypeError):
        a.objects["x"] = objs[0]  # type: ignore[index]
    with pytest.raises(AnchorValueError, match="does not match"):
        Anchors(0.0, _robot(), {"cup#9": objs[0]})
