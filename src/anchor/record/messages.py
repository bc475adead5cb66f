"""ROS 2 message conversions for anchor's value types, offline through ``rosbags`` (extra ``ros``).

Standard types carry what ROS has a type for (``sensor_msgs/msg/PointCloud2`` with float32 x, y,
z fields, ``geometry_msgs/msg/PoseStamped``, ``std_msgs/msg/String``); anchor's own types
(``anchor_msgs/msg/...``, defined in :data:`ANCHOR_MSGS`) carry detections, gripper readings and
grasp arrays. Every function works on the message classes of a rosbags ``Typestore`` (ROS 2
Humble definitions plus anchor's), so the same conversions serve a bag recorded on a robot and a
live rclpy node whose messages have the same fields.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import numpy as np

from anchor.errors import AnchorValueError, require
from anchor.geometry import FloatArray, Pose2, Pose3
from anchor.types import GRASPNET_ROW, Detection, GraspCandidates, GripperReading

__all__ = [
    "ANCHOR_MSGS",
    "cloud_from_msg",
    "cloud_to_msg",
    "detections_from_msg",
    "detections_to_msg",
    "grasps_from_msg",
    "grasps_to_msg",
    "gripper_from_msg",
    "gripper_to_msg",
    "pose2_to_msg",
    "pose3_from_msg",
    "pose3_to_msg",
    "stamp_ns",
    "typestore",
]

ANCHOR_MSGS: dict[str, str] = {
    "anchor_msgs/msg/Detection": (
        "string label\nfloat64 confidence\nint32 mask_id\nsensor_msgs/PointCloud2 points\n"
    ),
    "anchor_msgs/msg/Detections": (
        "std_msgs/Header header\nstring[] queries\nint32 cycle\nuint32 frame\n"
        "anchor_msgs/Detection[] detections\n"
    ),
    "anchor_msgs/msg/GripperReading": (
        "std_msgs/Header header\nfloat64 width_m\nfloat64 current_a\nbool closed\n"
    ),
    "anchor_msgs/msg/GraspArray": ("std_msgs/Header header\nuint32 rows\nfloat64[] data\n"),
}
"""anchor's message definitions (``.msg`` syntax); ``GraspArray.data`` is (rows, 17) graspnet
rows, row-major."""


@lru_cache(maxsize=1)
def typestore() -> Any:
    """The rosbags typestore: ROS 2 Humble types plus :data:`ANCHOR_MSGS`.

    Raises:
        AnchorDependencyError: rosbags is missing (``pip install 'anchor-robotics[ros]'``).
    """
    require("rosbags", "ros")
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    types: dict[str, Any] = {}
    for name, text in ANCHOR_MSGS.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def _msg(name: str) -> Any:
    return typestore().types[name]


def _header(stamp_s: float, frame_id: str) -> Any:
    if not math.isfinite(stamp_s) or stamp_s < 0.0:
        raise AnchorValueError(f"a ROS stamp needs a finite time >= 0 [s], got {stamp_s}")
    ns = round(stamp_s * 1e9)
    Time = _msg("builtin_interfaces/msg/Time")
    return _msg("std_msgs/msg/Header")(
        stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=frame_id
    )


def stamp_ns(msg: Any) -> int:
    """A stamped message's header time [ns]."""
    return int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec)


def cloud_to_msg(points: FloatArray, stamp_s: float, frame_id: str = "map") -> Any:
    """``sensor_msgs/msg/PointCloud2`` (float32 x, y, z, unorganised) of ``(N, 3)`` points [m]."""
    pts = np.ascontiguousarray(np.asarray(points, dtype=np.float32).reshape(-1, 3))
    Field = _msg("sensor_msgs/msg/PointField")
    fields = [
        Field(name=n, offset=4 * i, datatype=Field.FLOAT32, count=1) for i, n in enumerate("xyz")
    ]
    return _msg("sensor_msgs/msg/PointCloud2")(
        header=_header(stamp_s, frame_id),
        height=1,
        width=pts.shape[0],
        fields=fields,
        is_bigendian=False,
        point_step=12,
        row_step=12 * pts.shape[0],
        data=np.frombuffer(pts.tobytes(), dtype=np.uint8),
        is_dense=True,
    )


def cloud_from_msg(msg: Any) -> FloatArray:
    """``(N, 3)`` float64 points of a ``PointCloud2`` with float32 x, y, z fields (any layout).

    Raises:
        AnchorValueError: Missing x/y/z float32 fields or a big-endian cloud.
    """
    offsets = {f.name: (int(f.offset), int(f.datatype)) for f in msg.fields}
    if any(n not in offsets or offsets[n][1] != 7 for n in "xyz"):
        raise AnchorValueError(
            f"PointCloud2 needs float32 x, y, z fields, got {sorted(offsets)}; convert it first"
        )
    if msg.is_bigendian:
        raise AnchorValueError("big-endian PointCloud2 is not supported")
    n = int(msg.width) * int(msg.height)
    raw = np.asarray(msg.data, dtype=np.uint8)
    step = int(msg.point_step)
    if raw.size < n * step:
        raise AnchorValueError(f"PointCloud2 data holds {raw.size} bytes, expected {n * step}")
    rows = raw[: n * step].reshape(n, step)
    out = np.empty((n, 3))
    for k, name in enumerate("xyz"):
        off = offsets[name][0]
        out[:, k] = rows[:, off : off + 4].copy().view(np.float32)[:, 0]
    return out[np.all(np.isfinite(out), axis=1)]


def pose3_to_msg(pose: Pose3, stamp_s: float, frame_id: str = "map") -> Any:
    """``geometry_msgs/msg/PoseStamped`` of a pose in ``frame_id``."""
    ros = pose.to_ros()
    Point, Quat = _msg("geometry_msgs/msg/Point"), _msg("geometry_msgs/msg/Quaternion")
    body = _msg("geometry_msgs/msg/Pose")(
        position=Point(**ros["position"]), orientation=Quat(**ros["orientation"])
    )
    return _msg("geometry_msgs/msg/PoseStamped")(header=_header(stamp_s, frame_id), pose=body)


def pose2_to_msg(pose: Pose2, stamp_s: float, frame_id: str = "map") -> Any:
    """``geometry_msgs/msg/PoseStamped`` of a planar pose (z = 0, yaw-only quaternion)."""
    return pose3_to_msg(pose.to_pose3(), stamp_s, frame_id)


def pose3_from_msg(msg: Any) -> Pose3:
    """The pose of a ``PoseStamped`` / ``Pose`` message."""
    return Pose3.from_ros(msg)


def gripper_to_msg(reading: GripperReading, stamp_s: float) -> Any:
    """``anchor_msgs/msg/GripperReading``."""
    return _msg("anchor_msgs/msg/GripperReading")(
        header=_header(stamp_s, "gripper"),
        width_m=float(reading.width_m),
        current_a=float(reading.current_a),
        closed=bool(reading.closed),
    )


def gripper_from_msg(msg: Any) -> GripperReading:
    """A :class:`GripperReading` of an ``anchor_msgs/msg/GripperReading``."""
    return GripperReading(float(msg.width_m), float(msg.current_a), bool(msg.closed))


def detections_to_msg(
    detections: tuple[Detection, ...],
    queries: tuple[str, ...],
    cycle: int,
    stamp_s: float,
    frame: int = 0,
) -> Any:
    """``anchor_msgs/msg/Detections`` (labels, confidences, mask ids and world-frame points)."""
    Det = _msg("anchor_msgs/msg/Detection")
    return _msg("anchor_msgs/msg/Detections")(
        header=_header(stamp_s, "map"),
        queries=list(queries),
        cycle=int(cycle),
        frame=int(frame),
        detections=[
            Det(
                label=d.label,
                confidence=float(d.confidence),
                mask_id=int(d.mask_id),
                points=cloud_to_msg(d.points_world, stamp_s),
            )
            for d in detections
        ],
    )


def detections_from_msg(msg: Any) -> tuple[Detection, ...]:
    """The :class:`Detection` tuple of an ``anchor_msgs/msg/Detections``."""
    return tuple(
        Detection(d.label, float(d.confidence), cloud_from_msg(d.points), int(d.mask_id))
        for d in msg.detections
    )


def grasps_to_msg(candidates: GraspCandidates, stamp_s: float) -> Any:
    """``anchor_msgs/msg/GraspArray`` of the candidates' graspnet rows."""
    arr = candidates.to_graspnet()
    return _msg("anchor_msgs/msg/GraspArray")(
        header=_header(stamp_s, "map"), rows=arr.shape[0], data=arr.reshape(-1)
    )


def grasps_from_msg(msg: Any) -> GraspCandidates:
    """The candidates of an ``anchor_msgs/msg/GraspArray``."""
    data = np.asarray(msg.data, dtype=np.float64)
    return GraspCandidates.from_graspnet(data.reshape(int(msg.rows), GRASPNET_ROW))
