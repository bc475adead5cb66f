"""Rigid transforms, boxes and point-cloud helpers.

Conventions: the world frame is the map frame with z up; lengths are metres, angles radians.
``Pose2`` is a planar pose (x, y, theta) of a frame in its parent, ``Pose3`` a rotation matrix and
translation. Arrays are float64; point clouds are ``(N, 3)``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anchor.errors import AnchorValueError

if TYPE_CHECKING:
    import pinocchio

FloatArray = NDArray[np.float64]

__all__ = [
    "AABB",
    "Box2",
    "FloatArray",
    "Pose2",
    "Pose3",
    "as_points",
    "column_max",
    "column_min",
    "crop_box",
    "crop_radius",
    "drop_nonfinite",
    "points_in_box",
    "rotation_about_z",
    "voxel_downsample",
    "wrap_angle",
]


def wrap_angle(angle: ArrayLike) -> Any:
    """Wrap angles to [-pi, pi).

    Args:
        angle: Scalar or array of angles [rad].

    Returns:
        The wrapped angle(s), a float for a scalar input, else an array.
    """
    wrapped = np.mod(np.asarray(angle, dtype=np.float64) + np.pi, 2.0 * np.pi) - np.pi
    return float(wrapped) if wrapped.ndim == 0 else wrapped


def rotation_about_z(theta: float) -> FloatArray:
    """Rotation matrix (3, 3) of ``theta`` [rad] about +z."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def points_in_box(points: FloatArray, lo: ArrayLike, hi: ArrayLike) -> NDArray[np.bool_]:
    """Which rows of ``points`` ``(N, D)`` lie in the box ``lo <= p <= hi`` (boundary included).

    The same booleans as ``np.all((points >= lo) & (points <= hi), axis=1)``, tested column by
    column: no ``(N, D)`` temporaries and no short-row reduction (a hot path in the simulator's
    perception and the agent's clearance checks).
    """
    lo_ = np.asarray(lo, dtype=np.float64).reshape(-1)
    hi_ = np.asarray(hi, dtype=np.float64).reshape(-1)
    col = points[:, 0]
    inside: NDArray[np.bool_] = (col >= lo_[0]) & (col <= hi_[0])
    for k in range(1, points.shape[1]):
        col = points[:, k]
        inside &= (col >= lo_[k]) & (col <= hi_[k])
    return inside


def column_min(points: NDArray[Any]) -> NDArray[Any]:
    """Per-column minimum of ``(N, D)`` rows: ``points.min(axis=0)``, one column at a time."""
    return np.array([points[:, k].min() for k in range(points.shape[1])])


def column_max(points: NDArray[Any]) -> NDArray[Any]:
    """Per-column maximum of ``(N, D)`` rows: ``points.max(axis=0)``, one column at a time."""
    return np.array([points[:, k].max() for k in range(points.shape[1])])


def _finite_scalar(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise AnchorValueError(f"{name} must be finite, got {value!r}")
    return value


@dataclass(frozen=True, slots=True)
class Pose2:
    """A planar pose in SE(2): the frame's origin (x, y) and heading theta in its parent frame."""

    x: float
    """Origin x in the parent frame [m]."""
    y: float
    """Origin y in the parent frame [m]."""
    theta: float = 0.0
    """Heading about +z [rad], stored wrapped to [-pi, pi)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "x", _finite_scalar("Pose2.x", self.x))
        object.__setattr__(self, "y", _finite_scalar("Pose2.y", self.y))
        theta = _finite_scalar("Pose2.theta", self.theta)
        object.__setattr__(self, "theta", wrap_angle(theta))

    @classmethod
    def identity(cls) -> Pose2:
        """The identity pose."""
        return cls(0.0, 0.0, 0.0)

    @classmethod
    def from_array(cls, xyt: ArrayLike) -> Pose2:
        """Build from an array ``(3,)`` of (x [m], y [m], theta [rad])."""
        arr = np.asarray(xyt, dtype=np.float64).reshape(-1)
        if arr.shape != (3,):
            raise AnchorValueError(
                f"Pose2.from_array expects 3 values (x, y, theta), got {arr.shape}"
            )
        return cls(float(arr[0]), float(arr[1]), float(arr[2]))

    def as_array(self) -> FloatArray:
        """(x, y, theta) as an array ``(3,)``."""
        return np.array([self.x, self.y, self.theta])

    @property
    def xy(self) -> FloatArray:
        """The origin (x, y) [m] as an array ``(2,)``."""
        return np.array([self.x, self.y])

    @property
    def heading(self) -> FloatArray:
        """Unit heading vector (cos theta, sin theta), ``(2,)``."""
        return np.array([math.cos(self.theta), math.sin(self.theta)])

    def compose(self, other: Pose2) -> Pose2:
        """``self * other``: ``other`` expressed in this pose's parent frame."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        return Pose2(
            self.x + c * other.x - s * other.y,
            self.y + s * other.x + c * other.y,
            self.theta + other.theta,
        )

    def __matmul__(self, other: Pose2) -> Pose2:
        return self.compose(other)

    def inverse(self) -> Pose2:
        """The inverse transform."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        return Pose2(-c * self.x - s * self.y, s * self.x - c * self.y, -self.theta)

    def apply(self, points: ArrayLike) -> FloatArray:
        """Map points from this frame to the parent frame.

        Args:
            points: ``(N, 2)`` or ``(N, 3)`` points; z passes through unchanged.

        Returns:
            The transformed points, same shape.
        """
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] not in (2, 3):
            raise AnchorValueError(f"Pose2.apply expects (N, 2) or (N, 3) points, got {pts.shape}")
        c, s = math.cos(self.theta), math.sin(self.theta)
        out = pts.copy()
        out[:, 0] = c * pts[:, 0] - s * pts[:, 1] + self.x
        out[:, 1] = s * pts[:, 0] + c * pts[:, 1] + self.y
        return out

    def distance_to(self, other: Pose2) -> float:
        """Planar distance between the two origins [m]."""
        return math.hypot(self.x - other.x, self.y - other.y)

    @classmethod
    def from_ros(cls, pose: Any) -> Pose2:
        """From a ROS ``geometry_msgs/Pose`` (or ``PoseStamped``), a message or a mapping.

        ``{"position": {"x", "y", "z"}, "orientation": {"x", "y", "z", "w"}}`` or any object with
        those attributes (rclpy, rosbags); theta is the yaw of the quaternion, z is dropped.

        Raises:
            AnchorValueError: A missing field or a zero quaternion.
        """
        return Pose3.from_ros(pose).to_pose2()

    def to_ros(self, z: float = 0.0) -> dict[str, dict[str, float]]:
        """A ``geometry_msgs/Pose``-shaped mapping at height ``z`` [m] (yaw-only quaternion)."""
        return self.to_pose3(z).to_ros()

    def to_pose3(self, z: float = 0.0) -> Pose3:
        """Lift to SE(3) at height ``z`` [m]."""
        rot = rotation_about_z(self.theta)
        trans = np.array([self.x, self.y, z], dtype=np.float64)
        if trans.shape != (3,) or not math.isfinite(trans[2]):
            return Pose3(rot, trans)  # the checked constructor reports it
        # a rotation about z by a finite angle passes Pose3's checks (x, y, theta are finite):
        # the same arrays without them (this runs once per simulator step)
        return Pose3._unchecked(rot, trans)


def _has_field(obj: Any, name: str) -> bool:
    return name in obj if isinstance(obj, Mapping) else hasattr(obj, name)


def _ros_field(obj: Any, name: str) -> Any:
    """``obj[name]`` of a mapping or ``obj.name`` of a message; a clear error when missing."""
    if _has_field(obj, name):
        return obj[name] if isinstance(obj, Mapping) else getattr(obj, name)
    raise AnchorValueError(
        f"ROS pose field {name!r} missing in {type(obj).__name__}; expected a geometry_msgs/Pose "
        "shape {position: {x, y, z}, orientation: {x, y, z, w}}"
    )


_EYE3 = np.eye(3)
_ORTHO_TOL = 1e-6 + 1e-5 * np.eye(3)
"""Elementwise bound of ``np.allclose(R @ R.T, I, atol=1e-6)``."""


@dataclass(frozen=True, slots=True, eq=False)
class Pose3:
    """A rigid transform in SE(3): rotation matrix and translation of a frame in its parent."""

    rotation: FloatArray
    """Rotation matrix ``(3, 3)``, orthonormal with determinant +1."""
    translation: FloatArray
    """Translation ``(3,)`` [m]."""

    def __post_init__(self) -> None:
        rot = np.array(self.rotation, dtype=np.float64)
        trans = np.array(self.translation, dtype=np.float64).reshape(-1)
        if rot.shape != (3, 3) or trans.shape != (3,):
            raise AnchorValueError(
                f"Pose3 needs a (3, 3) rotation and a (3,) translation, got {rot.shape} and "
                f"{trans.shape}"
            )
        # np.isfinite(...).all() on the 12 entries, and the test of np.allclose(R R^T, I,
        # atol=1e-6) (rtol 1e-5) and det(R) >= 0, written out: this constructor runs tens of
        # thousands of times per simulated episode
        r = rot.ravel().tolist()
        if not (all(map(math.isfinite, r)) and all(map(math.isfinite, trans.tolist()))):
            raise AnchorValueError(
                f"Pose3 has non-finite entries: R={rot.tolist()}, t={trans.tolist()}"
            )
        det = (
            r[0] * (r[4] * r[8] - r[5] * r[7])
            - r[1] * (r[3] * r[8] - r[5] * r[6])
            + r[2] * (r[3] * r[7] - r[4] * r[6])
        )
        if not (np.abs(rot @ rot.T - _EYE3) <= _ORTHO_TOL).all() or det < 0.0:
            raise AnchorValueError(
                f"Pose3.rotation is not a rotation matrix (R R^T != I or det < 0): {rot.tolist()}"
            )
        rot.flags.writeable = False
        trans.flags.writeable = False
        object.__setattr__(self, "rotation", rot)
        object.__setattr__(self, "translation", trans)

    @classmethod
    def _unchecked(cls, rotation: FloatArray, translation: FloatArray) -> Pose3:
        """Wrap fresh float64 arrays known to form a rigid transform (products of Pose3s)."""
        self = object.__new__(cls)
        rotation.flags.writeable = False
        translation.flags.writeable = False
        object.__setattr__(self, "rotation", rotation)
        object.__setattr__(self, "translation", translation)
        return self

    @classmethod
    def identity(cls) -> Pose3:
        """The identity transform."""
        return cls(np.eye(3), np.zeros(3))

    @classmethod
    def from_matrix(cls, matrix: ArrayLike) -> Pose3:
        """Build from a homogeneous ``(4, 4)`` matrix."""
        mat = np.asarray(matrix, dtype=np.float64)
        if mat.shape != (4, 4):
            raise AnchorValueError(f"Pose3.from_matrix expects a (4, 4) matrix, got {mat.shape}")
        if not np.allclose(mat[3], [0.0, 0.0, 0.0, 1.0]):
            raise AnchorValueError(
                f"last row of a homogeneous matrix must be [0 0 0 1], got {mat[3]}"
            )
        return cls(mat[:3, :3], mat[:3, 3])

    @classmethod
    def from_translation(cls, translation: ArrayLike) -> Pose3:
        """A pure translation [m]."""
        return cls(np.eye(3), np.asarray(translation, dtype=np.float64))

    @classmethod
    def from_rpy(
        cls, roll: float, pitch: float, yaw: float, translation: ArrayLike = (0, 0, 0)
    ) -> Pose3:
        """From roll-pitch-yaw [rad] (URDF convention, R = Rz(yaw) Ry(pitch) Rx(roll))."""
        cr, sr = math.cos(roll), math.sin(roll)
        cp, sp = math.cos(pitch), math.sin(pitch)
        cy, sy = math.cos(yaw), math.sin(yaw)
        rot = np.array(
            [
                [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                [-sp, cp * sr, cp * cr],
            ]
        )
        return cls(rot, np.asarray(translation, dtype=np.float64))

    @classmethod
    def from_quaternion(cls, xyzw: ArrayLike, translation: ArrayLike = (0, 0, 0)) -> Pose3:
        """From a unit quaternion in ROS order ``(x, y, z, w)`` and a translation [m].

        The quaternion is normalised first (ROS messages carry rounding).

        Raises:
            AnchorValueError: Not 4 finite numbers, or a (near-)zero quaternion.
        """
        q = np.asarray(xyzw, dtype=np.float64).reshape(-1)
        if q.shape != (4,) or not np.all(np.isfinite(q)):
            raise AnchorValueError(f"a quaternion is 4 finite numbers (x, y, z, w), got {q}")
        norm = math.sqrt(float(q @ q))
        if norm < 1e-9:
            raise AnchorValueError(f"quaternion {q.tolist()} has zero norm; expected a unit one")
        x, y, z, w = (q / norm).tolist()
        rot = np.array(
            [
                [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)],
                [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)],
                [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)],
            ]
        )
        return cls(rot, np.asarray(translation, dtype=np.float64))

    @property
    def quaternion(self) -> FloatArray:
        """The rotation as a unit quaternion ``(4,)`` in ROS order ``(x, y, z, w)``, w >= 0.

        Shepperd's method (the largest of w, x, y, z is computed from the diagonal first); this
        runs for every recorded pose, where ``scipy``'s ``Rotation`` costs 0.8 ms a call.
        """
        (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = self.rotation.tolist()
        tr = m00 + m11 + m22
        if tr > 0.0:
            s = 2.0 * math.sqrt(tr + 1.0)
            q = [(m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s]
        elif m00 > m11 and m00 > m22:
            s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
            q = [0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s]
        elif m11 > m22:
            s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
            q = [(m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s]
        else:
            s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
            q = [(m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s]
        out: FloatArray = np.array(q) / math.sqrt(sum(v * v for v in q))
        return -out if out[3] < 0.0 else out

    @classmethod
    def from_ros(cls, pose: Any) -> Pose3:
        """From a ROS ``geometry_msgs/Pose`` / ``PoseStamped`` / ``Transform``, message or mapping.

        Raises:
            AnchorValueError: A missing field or a zero quaternion.
        """
        msg = _ros_field(pose, "pose") if _has_field(pose, "pose") else pose
        if _has_field(msg, "translation"):  # geometry_msgs/Transform
            pos, ori = _ros_field(msg, "translation"), _ros_field(msg, "rotation")
        else:
            pos, ori = _ros_field(msg, "position"), _ros_field(msg, "orientation")
        t = [float(_ros_field(pos, k)) for k in ("x", "y", "z")]
        q = [float(_ros_field(ori, k)) for k in ("x", "y", "z", "w")]
        return cls.from_quaternion(q, t)

    def to_ros(self) -> dict[str, dict[str, float]]:
        """A ``geometry_msgs/Pose``-shaped mapping (position, orientation as x, y, z, w)."""
        t = self.translation
        q = self.quaternion
        return {
            "position": {"x": float(t[0]), "y": float(t[1]), "z": float(t[2])},
            "orientation": {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])},
        }

    @classmethod
    def from_pinocchio(cls, se3: pinocchio.SE3) -> Pose3:
        """From a ``pinocchio.SE3``."""
        return cls(np.array(se3.rotation), np.array(se3.translation))

    def to_pinocchio(self) -> pinocchio.SE3:
        """To a ``pinocchio.SE3``."""
        import pinocchio

        return pinocchio.SE3(np.array(self.rotation), np.array(self.translation))

    def as_matrix(self) -> FloatArray:
        """The homogeneous ``(4, 4)`` matrix."""
        mat = np.eye(4)
        mat[:3, :3] = self.rotation
        mat[:3, 3] = self.translation
        return mat

    def compose(self, other: Pose3) -> Pose3:
        """``self * other``."""
        return Pose3._unchecked(
            self.rotation @ other.rotation, self.rotation @ other.translation + self.translation
        )

    def __matmul__(self, other: Pose3) -> Pose3:
        return self.compose(other)

    def inverse(self) -> Pose3:
        """The inverse transform."""
        rot_t = self.rotation.T
        # np.array keeps the transposed (Fortran) layout, as the checked constructor did: BLAS
        # rounds products of differently laid-out operands differently
        return Pose3._unchecked(np.array(rot_t), -rot_t @ self.translation)

    def apply(self, points: ArrayLike) -> FloatArray:
        """Map ``(N, 3)`` points (or one ``(3,)`` point) from this frame to the parent frame."""
        pts = np.asarray(points, dtype=np.float64)
        if pts.shape == (3,):
            return np.asarray(self.rotation @ pts + self.translation, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise AnchorValueError(f"Pose3.apply expects (N, 3) points, got {pts.shape}")
        return np.asarray(pts @ self.rotation.T + self.translation, dtype=np.float64)

    def yaw(self) -> float:
        """Heading of the frame's x axis projected on the floor [rad]."""
        return math.atan2(float(self.rotation[1, 0]), float(self.rotation[0, 0]))

    def to_pose2(self) -> Pose2:
        """Project onto the floor: (x, y, yaw)."""
        return Pose2(float(self.translation[0]), float(self.translation[1]), self.yaw())

    def isclose(self, other: Pose3, atol: float = 1e-9) -> bool:
        """Whether both rotation and translation agree to ``atol``."""
        return bool(
            np.allclose(self.rotation, other.rotation, atol=atol)
            and np.allclose(self.translation, other.translation, atol=atol)
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Pose3):
            return NotImplemented
        return bool(
            np.array_equal(self.rotation, other.rotation)
            and np.array_equal(self.translation, other.translation)
        )

    def __hash__(self) -> int:
        return hash((self.rotation.tobytes(), self.translation.tobytes()))

    def __repr__(self) -> str:
        t = ", ".join(f"{v:.4f}" for v in self.translation)
        return f"Pose3(t=[{t}], yaw={self.yaw():.4f})"


@dataclass(frozen=True, slots=True, eq=False)
class Box2:
    """An axis-aligned planar box [m]: ``lo = (xmin, ymin)``, ``hi = (xmax, ymax)``."""

    lo: FloatArray
    """Lower corner ``(2,)`` [m]."""
    hi: FloatArray
    """Upper corner ``(2,)`` [m]."""

    def __post_init__(self) -> None:
        lo = np.array(self.lo, dtype=np.float64).reshape(-1)
        hi = np.array(self.hi, dtype=np.float64).reshape(-1)
        if lo.shape != (2,) or hi.shape != (2,):
            raise AnchorValueError(f"Box2 corners must be (2,), got {lo.shape} and {hi.shape}")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))) or np.any(hi < lo):
            raise AnchorValueError(f"Box2 needs finite corners with lo <= hi, got {lo} and {hi}")
        lo.flags.writeable = False
        hi.flags.writeable = False
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @classmethod
    def from_points(cls, points: ArrayLike) -> Box2:
        """Tightest box around the xy projection of ``(N, 2)`` or ``(N, 3)`` points (N >= 1)."""
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[0] == 0 or pts.shape[1] < 2:
            raise AnchorValueError(
                f"Box2.from_points needs a non-empty (N, 2|3) array, got {pts.shape}"
            )
        return cls(pts[:, :2].min(axis=0), pts[:, :2].max(axis=0))

    @property
    def area(self) -> float:
        """Area [m^2]."""
        ext = self.hi - self.lo
        return float(ext[0] * ext[1])

    @property
    def center(self) -> FloatArray:
        """Centre ``(2,)`` [m]."""
        return np.asarray(0.5 * (self.lo + self.hi), dtype=np.float64)

    def intersection_area(self, other: Box2) -> float:
        """Area of the overlap with ``other`` [m^2] (0 when disjoint)."""
        ext = np.clip(np.minimum(self.hi, other.hi) - np.maximum(self.lo, other.lo), 0.0, None)
        return float(ext[0] * ext[1])

    def contains(self, points_xy: ArrayLike) -> NDArray[np.bool_]:
        """Which of ``(N, 2|3)`` points lie inside (boundary included), ``(N,)`` booleans."""
        pts = np.asarray(points_xy, dtype=np.float64)
        return points_in_box(pts[:, :2], self.lo, self.hi)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Box2):
            return NotImplemented
        return bool(np.array_equal(self.lo, other.lo) and np.array_equal(self.hi, other.hi))

    def __hash__(self) -> int:
        return hash((self.lo.tobytes(), self.hi.tobytes()))


@dataclass(frozen=True, slots=True, eq=False)
class AABB:
    """An axis-aligned 3-D box [m]: ``lo = (xmin, ymin, zmin)``, ``hi = (xmax, ymax, zmax)``."""

    lo: FloatArray
    """Lower corner ``(3,)`` [m]."""
    hi: FloatArray
    """Upper corner ``(3,)`` [m]."""

    def __post_init__(self) -> None:
        lo = np.array(self.lo, dtype=np.float64).reshape(-1)
        hi = np.array(self.hi, dtype=np.float64).reshape(-1)
        if lo.shape != (3,) or hi.shape != (3,):
            raise AnchorValueError(f"AABB corners must be (3,), got {lo.shape} and {hi.shape}")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))) or np.any(hi < lo):
            raise AnchorValueError(f"AABB needs finite corners with lo <= hi, got {lo} and {hi}")
        lo.flags.writeable = False
        hi.flags.writeable = False
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @classmethod
    def from_points(cls, points: ArrayLike) -> AABB:
        """Tightest box around non-empty ``(N, 3)`` points."""
        pts = as_points(points, "points")
        if pts.shape[0] == 0:
            raise AnchorValueError("AABB.from_points needs at least one point, got an empty cloud")
        return cls(pts.min(axis=0), pts.max(axis=0))

    @property
    def center(self) -> FloatArray:
        """Centre ``(3,)`` [m]."""
        return np.asarray(0.5 * (self.lo + self.hi), dtype=np.float64)

    @property
    def extent(self) -> FloatArray:
        """Side lengths ``(3,)`` [m]."""
        return np.asarray(self.hi - self.lo, dtype=np.float64)

    @property
    def volume(self) -> float:
        """Volume [m^3]."""
        return float(np.prod(self.extent))

    def xy(self) -> Box2:
        """The planar projection."""
        return Box2(self.lo[:2], self.hi[:2])

    def intersection(self, other: AABB) -> AABB | None:
        """The overlapping box, or ``None`` when the boxes are disjoint."""
        lo = np.maximum(self.lo, other.lo)
        hi = np.minimum(self.hi, other.hi)
        if np.any(hi < lo):
            return None
        return AABB(lo, hi)

    def contains(self, points: ArrayLike) -> NDArray[np.bool_]:
        """Which of ``(N, 3)`` points lie inside (boundary included)."""
        pts = np.asarray(points, dtype=np.float64)
        return points_in_box(pts, self.lo, self.hi)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, AABB):
            return NotImplemented
        return bool(np.array_equal(self.lo, other.lo) and np.array_equal(self.hi, other.hi))

    def __hash__(self) -> int:
        return hash((self.lo.tobytes(), self.hi.tobytes()))


def as_points(points: ArrayLike, name: str = "points", *, allow_empty: bool = True) -> FloatArray:
    """Validate a point cloud: an ``(N, 3)`` float64 array with finite entries.

    Args:
        points: Anything convertible to an ``(N, 3)`` array [m].
        name: What to call the cloud in error messages.
        allow_empty: Whether ``N == 0`` is acceptable.

    Returns:
        A C-contiguous float64 ``(N, 3)`` array (a copy only when conversion needs one).

    Raises:
        AnchorValueError: Wrong shape, non-finite values or, with ``allow_empty=False``, no points.
    """
    try:
        pts = np.ascontiguousarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise AnchorValueError(f"{name} must be an (N, 3) numeric array: {exc}") from exc
    if pts.ndim == 1 and pts.size == 0:
        pts = pts.reshape(0, 3)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise AnchorValueError(f"{name} must have shape (N, 3), got {pts.shape}")
    if not allow_empty and pts.shape[0] == 0:
        raise AnchorValueError(f"{name} is empty; at least one point is required")
    if not np.all(np.isfinite(pts)):
        bad = int(np.count_nonzero(~np.all(np.isfinite(pts), axis=1)))
        raise AnchorValueError(
            f"{name} has {bad} non-finite point(s) of {pts.shape[0]}; "
            "drop them first with anchor.geometry.drop_nonfinite"
        )
    return pts


def drop_nonfinite(points: ArrayLike) -> tuple[FloatArray, int]:
    """Remove points with a NaN or infinite coordinate.

    Args:
        points: ``(N, 3)`` array [m].

    Returns:
        The finite points ``(M, 3)`` and the number dropped, ``N - M``.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim == 1 and pts.size == 0:
        pts = pts.reshape(0, 3)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise AnchorValueError(f"points must have shape (N, 3), got {pts.shape}")
    keep = np.all(np.isfinite(pts), axis=1)
    return np.ascontiguousarray(pts[keep]), int(pts.shape[0] - np.count_nonzero(keep))


def crop_box(points: ArrayLike, box: AABB) -> FloatArray:
    """Keep the points inside ``box`` (boundary included)."""
    pts = as_points(points)
    return np.ascontiguousarray(pts[box.contains(pts)])


def crop_radius(
    points: ArrayLike, center: ArrayLike, radius: float, *, planar: bool = False
) -> FloatArray:
    """Keep the points within ``radius`` [m] of ``center``.

    Args:
        points: ``(N, 3)`` cloud [m].
        center: ``(3,)`` (or ``(2,)`` with ``planar=True``) centre [m].
        radius: Radius [m], non-negative.
        planar: Measure distance in the xy plane only.
    """
    pts = as_points(points)
    radius = _finite_scalar("radius", radius)
    if radius < 0.0:
        raise AnchorValueError(f"radius must be >= 0, got {radius}")
    c = np.asarray(center, dtype=np.float64).reshape(-1)
    if planar:
        d2 = np.sum((pts[:, :2] - c[:2]) ** 2, axis=1)
    else:
        if c.shape != (3,):
            raise AnchorValueError(f"center must be (3,) for a 3-D crop, got {c.shape}")
        d2 = np.sum((pts - c) ** 2, axis=1)
    return np.ascontiguousarray(pts[d2 <= radius * radius])


_DENSE_RANK_FACTOR = 96
"""voxel_downsample ranks keys with a table when the key range is at most this many times N."""


def _dense_rank(keys: NDArray[np.int64], size: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """``np.unique(keys, return_inverse=True, return_counts=True)[1:]`` for keys in [0, size).

    The inverse is each key's rank among the distinct keys in increasing order, read from a
    table of the occupied keys instead of sorting (faster while ``size`` is a small multiple of
    the number of keys); the counts are the bincount of the ranks. The same integers.
    """
    occupied = np.zeros(size, dtype=bool)
    occupied[keys] = True
    distinct = np.flatnonzero(occupied)
    rank = np.empty(size, dtype=np.intp)
    rank[distinct] = np.arange(distinct.shape[0])
    inverse = rank[keys]
    return inverse, np.bincount(inverse, minlength=distinct.shape[0])


def voxel_downsample(
    points: ArrayLike, voxel_size: float, *, open3d_grid: bool = False
) -> FloatArray:
    """Replace the points in each cubic voxel by their centroid.

    Voxels are aligned to the cloud's minimum corner and the output holds one centroid per
    occupied voxel, in no guaranteed order. With ``open3d_grid=True`` the grid is shifted by half
    a voxel (origin at the minimum corner minus ``voxel_size / 2``), as Open3D's
    ``voxel_down_sample`` does; the output then equals Open3D's up to order and rounding.

    Args:
        points: ``(N, 3)`` finite cloud [m].
        voxel_size: Edge length [m], > 0.
        open3d_grid: Use Open3D's half-voxel-shifted grid.

    Returns:
        ``(M, 3)`` centroids, M <= N.
    """
    pts = as_points(points)
    voxel_size = _finite_scalar("voxel_size", voxel_size)
    if voxel_size <= 0.0:
        raise AnchorValueError(f"voxel_size must be > 0, got {voxel_size}")
    n = pts.shape[0]
    if n == 0:
        return pts.copy()
    origin = column_min(pts) - (0.5 * voxel_size if open3d_grid else 0.0)
    idx = np.floor((pts - origin) / voxel_size).astype(np.int64)
    dims = column_max(idx) + 1
    if float(dims[0]) * float(dims[1]) * float(dims[2]) < 2**62:
        keys = (idx[:, 0] * dims[1] + idx[:, 1]) * dims[2] + idx[:, 2]
        size = int(dims[0]) * int(dims[1]) * int(dims[2])
        if size <= _DENSE_RANK_FACTOR * n:
            inverse, counts = _dense_rank(keys, size)
        else:
            _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    else:
        _, inverse, counts = np.unique(idx, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    m = counts.shape[0]
    out = np.empty((m, 3))
    for axis in range(3):
        out[:, axis] = np.bincount(inverse, weights=pts[:, axis], minlength=m)
    out /= counts[:, None]
    return out
