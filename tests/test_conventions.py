"""ROS conventions: quaternions in (x, y, z, w), Pose-shaped mappings, graspnetAPI arrays."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anchor.errors import AnchorValueError
from anchor.geometry import Pose2, Pose3
from anchor.types import GRASPNET_ROW, GraspCandidates

finite = st.floats(-3.0, 3.0, allow_nan=False)


def test_quaternion_known_values() -> None:
    # 90 deg about z: (0, 0, sin 45, cos 45) in ROS order
    T = Pose3.from_rpy(0.0, 0.0, math.pi / 2)
    np.testing.assert_allclose(T.quaternion, [0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)])
    R = Pose3.from_quaternion([1.0, 0.0, 0.0, 0.0]).rotation  # 180 deg about x
    np.testing.assert_allclose(R, np.diag([1.0, -1.0, -1.0]), atol=1e-12)
    # not normalised (a rounded message) is normalised; -q is the same rotation
    a = Pose3.from_quaternion([0.0, 0.0, 2.0, 2.0], (1.0, 2.0, 3.0))
    b = Pose3.from_quaternion([0.0, 0.0, -1.0, -1.0], (1.0, 2.0, 3.0))
    assert a.isclose(b) and a.isclose(Pose3.from_rpy(0, 0, math.pi / 2, (1, 2, 3)))
    with pytest.raises(AnchorValueError, match="zero norm"):
        Pose3.from_quaternion([0.0, 0.0, 0.0, 0.0])
    with pytest.raises(AnchorValueError, match="4 finite"):
        Pose3.from_quaternion([0.0, 0.0, 1.0])


@settings(max_examples=60, deadline=None)
@given(finite, finite, finite)
def test_quaternion_roundtrip(roll: float, pitch: float, yaw: float) -> None:
    T = Pose3.from_rpy(roll, pitch, yaw, (0.1, -0.2, 0.3))
    q = T.quaternion
    assert q[3] >= 0.0 and np.linalg.norm(q) == pytest.approx(1.0)
    assert Pose3.from_quaternion(q, T.translation).isclose(T, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(finite, finite, finite)
def test_quaternion_agrees_with_scipy(roll: float, pitch: float, yaw: float) -> None:
    from scipy.spatial.transform import Rotation

    T = Pose3.from_rpy(roll, pitch, yaw)
    ref = Rotation.from_matrix(T.rotation).as_quat()
    assert np.allclose(T.quaternion, ref, atol=1e-9) or np.allclose(T.quaternion, -ref, atol=1e-9)
    q = np.random.default_rng(abs(hash((roll, pitch, yaw))) % 2**32).normal(size=4)
    np.testing.assert_allclose(
        Pose3.from_quaternion(q).rotation, Rotation.from_quat(q).as_matrix(), atol=1e-12
    )


def test_ros_pose_mappings_and_messages() -> None:
    p = Pose2(1.0, -2.0, 2.5)
    msg = p.to_ros(z=0.4)
    assert msg["position"] == {"x": 1.0, "y": -2.0, "z": 0.4}
    assert Pose2.from_ros(msg).as_array() == pytest.approx(p.as_array())
    # a message object (rclpy / rosbags) and a PoseStamped wrapper read the same
    obj = SimpleNamespace(
        header=SimpleNamespace(frame_id="map"),
        pose=SimpleNamespace(
            position=SimpleNamespace(**msg["position"]),
            orientation=SimpleNamespace(**msg["orientation"]),
        ),
    )
    assert Pose2.from_ros(obj).as_array() == pytest.approx(p.as_array())
    T = Pose3.from_rpy(0.3, -0.2, 1.0, (0.5, 0.6, 0.7))
    assert Pose3.from_ros(T.to_ros()).isclose(T, atol=1e-12)
    tf = {"translation": msg["position"], "rotation": msg["orientation"]}  # geometry_msgs/Transform
    assert Pose3.from_ros(tf).to_pose2().as_array() == pytest.approx(p.as_array())
    with pytest.raises(AnchorValueError, match="'orientation' missing"):
        Pose2.from_ros({"position": {"x": 0, "y": 0, "z": 0}})


def _grasps(k: int, seed: int) -> GraspCandidates:
    rng = np.random.default_rng(seed)
    R = np.stack([Pose3.from_rpy(*rng.uniform(-3, 3, 3)).rotation for _ in range(k)])
    return GraspCandidates(
        rng.random(k),
        rng.random(k) * 0.1,
        np.full(k, 0.02),
        np.full(k, 0.03),
        R,
        rng.random((k, 3)),
    )


def test_graspnet_roundtrip_and_layout() -> None:
    g = _grasps(5, 0)
    arr = g.to_graspnet(object_id=7)
    assert arr.shape == (5, GRASPNET_ROW)
    # graspnetAPI's column layout: score, width, height, depth, R row-major, t, object id
    np.testing.assert_array_equal(arr[:, 0], g.scores)
    np.testing.assert_array_equal(arr[2, 4:13].reshape(3, 3), g.rotations[2])
    np.testing.assert_array_equal(arr[:, 13:16], g.translations)
    assert np.all(arr[:, 16] == 7)
    back = GraspCandidates.from_graspnet(arr)
    for name in ("scores", "widths", "heights", "depths", "rotations", "translations"):
        np.testing.assert_array_equal(getattr(back, name), getattr(g, name))
    assert len(GraspCandidates.from_graspnet(np.zeros((0, GRASPNET_ROW)))) == 0
    with pytest.raises(AnchorValueError, match=r"\(K, 17\)"):
        GraspCandidates.from_graspnet(np.zeros((3, 16)))
    bad = arr.copy()
    bad[1, 4:13] = 2.0
    with pytest.raises(AnchorValueError, match=r"rows \[1\]"):
        GraspCandidates.from_graspnet(bad)
