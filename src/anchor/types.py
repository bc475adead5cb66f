"""Value types exchanged across the robot interfaces (:mod:`anchor.interfaces`).

Frames: ``world`` is the map frame (z up); ``base`` is the chassis frame at floor level (x forward);
``arm_base`` is the arm's mounting frame; ``ee`` is the tool centre point (TCP) whose +x axis is the
approach direction. Units: metres, radians, amperes, seconds.
"""

from __future__ import annotations

import enum
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anchor.errors import AnchorValueError
from anchor.geometry import FloatArray, Pose2, Pose3, as_points

__all__ = [
    "GRASPNET_ROW",
    "CameraSpec",
    "Detection",
    "FootprintBox",
    "GraspCandidates",
    "GripperReading",
    "MotionResult",
    "MotionStatus",
    "Observation",
    "RobotModel",
]


GRASPNET_ROW = 17
"""Columns of one graspnetAPI grasp row: score, width, height, depth, R (9), t (3), object id."""


class MotionStatus(enum.Enum):
    """How a base or arm motion ended."""

    SUCCEEDED = "succeeded"
    """The goal was reached within tolerance."""
    UNREACHABLE = "unreachable"
    """No inverse-kinematics solution or no path: nothing moved, or the motion stopped short."""
    COLLISION = "collision"
    """The motion was stopped by contact or a predicted collision."""
    TIMEOUT = "timeout"
    """The goal was not reached within the timeout."""
    ABORTED = "aborted"
    """Stopped by ``stop()`` or by the robot's safety layer."""
    ERROR = "error"
    """The controller or its transport reported an error (see ``message``)."""


@dataclass(frozen=True, slots=True)
class MotionResult:
    """Outcome of ``BaseController.navigate_to`` or ``ArmController.move_to``."""

    status: MotionStatus
    """How the motion ended."""
    message: str = ""
    """Human-readable detail, e.g. the SDK's error text."""
    duration_s: float = 0.0
    """Time the motion took [s] (simulated time in the simulator)."""
    distance_m: float = 0.0
    """Distance travelled by the base or the TCP [m]."""

    @property
    def ok(self) -> bool:
        """Whether the motion succeeded."""
        return self.status is MotionStatus.SUCCEEDED


@dataclass(frozen=True, slots=True)
class GripperReading:
    """The parallel gripper's state."""

    width_m: float
    """Finger opening [m]; about 0 when closed on nothing."""
    current_a: float
    """Gripper motor current [A]; high when squeezing an object."""
    closed: bool
    """Whether the last command was a close."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.width_m) and math.isfinite(self.current_a)):
            raise AnchorValueError(
                f"GripperReading needs finite width and current, got {self.width_m}, {self.current_a}"
            )


@dataclass(frozen=True, slots=True, eq=False)
class Detection:
    """One open-vocabulary detection, segmented and back-projected to the world frame."""

    label: str
    """The query phrase this detection answers (e.g. ``"red mug"``)."""
    confidence: float
    """Detector confidence in [0, 1]."""
    points_world: FloatArray
    """Segmented points ``(N, 3)`` in the world frame [m]."""
    mask_id: int = -1
    """Segmentation mask id in the source frame (-1 when unknown)."""

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "points_world", as_points(self.points_world, f"detection {self.label!r}")
        )
        if not 0.0 <= self.confidence <= 1.0:
            raise AnchorValueError(
                f"Detection {self.label!r}: confidence must be in [0, 1], got {self.confidence}"
            )


@dataclass(frozen=True, slots=True, eq=False)
class Observation:
    """One perception cycle: what the robot's sensors saw at ``timestamp``."""

    timestamp: float
    """Time of the observation [s]."""
    camera_pose: Pose3
    """T_world_camera of the wrist camera (optical axis +z) when the frame was taken."""
    detections: tuple[Detection, ...] = ()
    """Detections answering the queries."""
    cloud_world: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    """The full depth cloud ``(N, 3)`` in the world frame [m] (obstacles for base alignment)."""
    wrist_roi_points: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    """Depth points ``(M, 3)`` inside the gripper's region of interest, world frame [m]."""
    scan_world: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    """Range-sensor hits ``(K, 3)`` (lidar) in the world frame [m], for the occupancy grid."""
    scan_origin_world: FloatArray = field(default_factory=lambda: np.zeros(3))
    """The range sensor's origin ``(3,)`` in the world frame [m]."""
    ground_scan_world: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    """Hits ``(J, 3)`` of a second, downward-looking range sensor (the Go2's head lidar) in the
    world frame [m]: the floor and low obstacles around the base, which a body lidar's rays pass
    over; empty without one."""
    ground_scan_origin_world: FloatArray = field(default_factory=lambda: np.zeros(3))
    """That sensor's origin ``(3,)`` in the world frame [m]."""
    base_pose: Pose2 | None = None
    """The base pose estimate the world-frame data above were computed with (``None``: not
    reported). Consumers that plan arm motions from these points use it for the arm base, so the
    points and the arm share one frame: the camera sees the target relative to the arm through
    the joints alone, and two separate readings of a noisy pose estimate would add their noise
    to the grasp."""

    def __post_init__(self) -> None:
        if self.base_pose is not None and not isinstance(self.base_pose, Pose2):
            raise AnchorValueError(
                f"Observation.base_pose must be a Pose2 or None, got {type(self.base_pose)}"
            )
        for name in ("cloud_world", "wrist_roi_points", "scan_world", "ground_scan_world"):
            object.__setattr__(self, name, as_points(getattr(self, name), f"Observation.{name}"))
        origin = np.asarray(self.scan_origin_world, dtype=np.float64).reshape(-1)
        if origin.shape != (3,) or not np.all(np.isfinite(origin)):
            raise AnchorValueError(
                f"Observation.scan_origin_world must be finite (3,), got {origin}"
            )
        object.__setattr__(self, "scan_origin_world", origin)
        ground = np.asarray(self.ground_scan_origin_world, dtype=np.float64).reshape(-1)
        if ground.shape != (3,) or not np.all(np.isfinite(ground)):
            raise AnchorValueError(
                f"Observation.ground_scan_origin_world must be finite (3,), got {ground}"
            )
        object.__setattr__(self, "ground_scan_origin_world", ground)
        object.__setattr__(self, "detections", tuple(self.detections))


@dataclass(frozen=True, slots=True, eq=False)
class GraspCandidates:
    """Grasp proposals in the AnyGrasp / graspnetAPI layout, world frame.

    Row ``k`` is one grasp. ``rotations[k]`` columns are (approach, closing, binormal): column 0 is
    the approach axis pointing from the gripper towards the object (the TCP's +x), column 1 the
    finger-closing axis. ``translations[k]`` is the grasp centre between the fingertips.
    """

    scores: FloatArray
    """Proposer confidence ``(K,)`` in [0, 1]."""
    widths: FloatArray
    """Required opening ``(K,)`` [m]."""
    heights: FloatArray
    """Finger height ``(K,)`` [m]."""
    depths: FloatArray
    """Insertion depth along the approach axis ``(K,)`` [m]."""
    rotations: FloatArray
    """Grasp orientations ``(K, 3, 3)`` in the world frame."""
    translations: FloatArray
    """Grasp centres ``(K, 3)`` in the world frame [m]."""

    def __post_init__(self) -> None:
        arrays = {
            name: np.ascontiguousarray(getattr(self, name), dtype=np.float64)
            for name in ("scores", "widths", "heights", "depths", "rotations", "translations")
        }
        k = arrays["scores"].reshape(-1).shape[0]
        for name in ("scores", "widths", "heights", "depths"):
            arrays[name] = arrays[name].reshape(-1)
            if arrays[name].shape != (k,):
                raise AnchorValueError(
                    f"GraspCandidates.{name} must be ({k},), got {arrays[name].shape}"
                )
        arrays["rotations"] = arrays["rotations"].reshape(k, 3, 3)
        arrays["translations"] = arrays["translations"].reshape(k, 3)
        for name, arr in arrays.items():
            if not np.all(np.isfinite(arr)):
                raise AnchorValueError(f"GraspCandidates.{name} has non-finite values")
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    def __len__(self) -> int:
        return int(self.scores.shape[0])

    @classmethod
    def empty(cls) -> GraspCandidates:
        """No candidates."""
        z = np.zeros(0)
        return cls(z, z, z, z, np.zeros((0, 3, 3)), np.zeros((0, 3)))

    @classmethod
    def from_graspnet(cls, grasp_array: ArrayLike) -> GraspCandidates:
        """From graspnetAPI's ``GraspGroup.grasp_group_array`` (AnyGrasp's output too).

        Args:
            grasp_array: ``(K, 17)`` rows ``[score, width, height, depth, R (9, row-major),
                t (3), object_id]`` [m]; the object ids are dropped.

        Raises:
            AnchorValueError: Wrong shape, non-finite values, or rows whose 9 rotation entries
                are not a rotation matrix.
        """
        arr = np.asarray(grasp_array, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != GRASPNET_ROW:
            raise AnchorValueError(
                f"a graspnet grasp array is (K, {GRASPNET_ROW}), got shape {arr.shape}"
            )
        R = arr[:, 4:13].reshape(-1, 3, 3)
        err = np.abs(R @ R.transpose(0, 2, 1) - np.eye(3)).max(axis=(1, 2)) if len(arr) else []
        bad = np.flatnonzero((np.asarray(err) > 1e-4) | (np.linalg.det(R) <= 0.0))
        if bad.size:
            raise AnchorValueError(
                f"graspnet rows {bad[:5].tolist()} have a rotation that is not orthonormal "
                "(columns 4:13 hold R row-major)"
            )
        return cls(arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3], R, arr[:, 13:16])

    def to_graspnet(self, object_id: int = -1) -> FloatArray:
        """The ``(K, 17)`` graspnetAPI array (``GraspGroup(array)`` takes it); ids ``object_id``."""
        out = np.empty((len(self), GRASPNET_ROW))
        out[:, 0] = self.scores
        out[:, 1] = self.widths
        out[:, 2] = self.heights
        out[:, 3] = self.depths
        out[:, 4:13] = self.rotations.reshape(-1, 9)
        out[:, 13:16] = self.translations
        out[:, 16] = object_id
        return out

    def pose(self, k: int) -> Pose3:
        """T_world_grasp of candidate ``k``."""
        return Pose3(self.rotations[k], self.translations[k])

    @property
    def approach_axes(self) -> FloatArray:
        """Unit approach directions ``(K, 3)``, world frame."""
        return np.ascontiguousarray(self.rotations[:, :, 0])

    def subset(self, index: Sequence[int] | FloatArray) -> GraspCandidates:
        """Candidates at ``index`` (indices or a boolean mask)."""
        idx = np.asarray(index)
        return GraspCandidates(
            self.scores[idx],
            self.widths[idx],
            self.heights[idx],
            self.depths[idx],
            self.rotations[idx],
            self.translations[idx],
        )


@dataclass(frozen=True, slots=True)
class CameraSpec:
    """Intrinsic limits of a depth camera."""

    hfov_rad: float
    """Horizontal field of view [rad]."""
    vfov_rad: float
    """Vertical field of view [rad]."""
    min_range_m: float
    """Closest valid depth [m]."""
    max_range_m: float
    """Farthest depth used [m]."""


@dataclass(frozen=True, slots=True)
class FootprintBox:
    """The chassis' floor-plane footprint as a rectangle in the base frame [m].

    A quadruped's body is long and narrow (the reference robot's is 0.72 x 0.33 m), so the
    circle bounding it (:attr:`RobotModel.footprint_radius_m`) claims up to twice the width it
    needs: beside a floor basket or between two pieces of furniture, poses the body fits into
    are rejected. With a box, the base-pose refiner's hard footprint checks (no obstacle point
    inside the footprint, the footprint on known-free floor) test the rectangle at each pose's
    heading; J_chassis (Eq. 10) keeps its disc.
    """

    x_min: float
    """Rearmost extent along the base's x axis [m] (< ``x_max``)."""
    x_max: float
    """Foremost extent [m]."""
    y_min: float
    """Rightmost extent along the base's y axis [m] (< ``y_max``)."""
    y_max: float
    """Leftmost extent [m]."""

    def __post_init__(self) -> None:
        values = (self.x_min, self.x_max, self.y_min, self.y_max)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            raise AnchorValueError(f"FootprintBox extents must be finite numbers, got {values}")
        if not (self.x_min < self.x_max and self.y_min < self.y_max):
            raise AnchorValueError(
                f"FootprintBox needs x_min < x_max and y_min < y_max, got {values}; give the "
                "extents in the base frame, rear and right first"
            )
        if not (self.x_min <= 0.0 <= self.x_max and self.y_min <= 0.0 <= self.y_max):
            raise AnchorValueError(
                f"FootprintBox {values} must contain the base origin (0, 0): the footprint is "
                "the chassis' own outline about its origin"
            )

    @property
    def circumradius_m(self) -> float:
        """Distance from the base origin to the farthest corner [m]."""
        return math.hypot(max(-self.x_min, self.x_max), max(-self.y_min, self.y_max))

    @property
    def inradius_m(self) -> float:
        """Distance from the base origin to the nearest edge [m]."""
        return min(-self.x_min, self.x_max, -self.y_min, self.y_max)

    def grown(self, margin_m: float) -> FootprintBox:
        """This rectangle with ``margin_m`` [m] (>= 0) added on every side."""
        if not (math.isfinite(margin_m) and margin_m >= 0.0):
            raise AnchorValueError(f"margin_m must be finite and >= 0 [m], got {margin_m!r}")
        m = float(margin_m)
        return FootprintBox(self.x_min - m, self.x_max + m, self.y_min - m, self.y_max + m)

    def contains(self, points_local: FloatArray) -> NDArray[np.bool_]:
        """``(N,)``: which base-frame points ``(N, 2)`` lie strictly inside the rectangle."""
        p = np.asarray(points_local, dtype=np.float64)
        return self.contains_uv(p[..., 0], p[..., 1])

    def contains_uv(self, u: FloatArray, v: FloatArray) -> NDArray[np.bool_]:
        """:meth:`contains` for base-frame coordinates given as separate arrays ``u``, ``v``."""
        return np.asarray(
            (u > self.x_min) & (u < self.x_max) & (v > self.y_min) & (v < self.y_max),
            dtype=np.bool_,
        )

    def covering_discs(self, count: int | None = None) -> tuple[FloatArray, float]:
        """Equal discs along the long axis whose union covers the rectangle.

        Args:
            count: Number of discs (default: twice long side / short side, rounded up, so the
                radius exceeds half the short side by at most 12 %).

        Returns:
            Their centres ``(K, 2)`` in the base frame [m] and their common radius [m].
        """
        length, width = self.x_max - self.x_min, self.y_max - self.y_min
        along_x = length >= width
        long_side, short_side = (length, width) if along_x else (width, length)
        k = max(1, math.ceil(2.0 * long_side / short_side - 1e-9)) if count is None else int(count)
        if k < 1:
            raise AnchorValueError(f"covering_discs needs count >= 1, got {count}")
        seg = long_side / k
        s = (np.arange(k) + 0.5) * seg
        cx, cy = 0.5 * (self.x_min + self.x_max), 0.5 * (self.y_min + self.y_max)
        if along_x:
            centres = np.column_stack([self.x_min + s, np.full(k, cy)])
        else:
            centres = np.column_stack([np.full(k, cx), self.y_min + s])
        return centres, math.hypot(0.5 * seg, 0.5 * short_side)

    def discs_at(self, poses: FloatArray) -> tuple[FloatArray, float]:
        """The default :meth:`covering_discs` placed at each world pose ``(P, 3)``.

        Returns:
            World-frame centres ``(P, K, 2)`` [m] and their radius [m].
        """
        local, radius = _covering_discs(self)
        X = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        c, s = np.cos(X[:, 2, None]), np.sin(X[:, 2, None])
        cx = X[:, 0, None] + c * local[None, :, 0] - s * local[None, :, 1]
        cy = X[:, 1, None] + s * local[None, :, 0] + c * local[None, :, 1]
        return np.stack([cx, cy], axis=2), radius


@functools.lru_cache(maxsize=64)
def _covering_discs(box: FootprintBox) -> tuple[FloatArray, float]:
    """:meth:`FootprintBox.covering_discs` with the default count, read-only, once per box."""
    local, radius = box.covering_discs()
    local.setflags(write=False)
    return local, radius


@dataclass(frozen=True, slots=True)
class RobotModel:
    """Static description of a mobile manipulator, everything the algorithms need to know."""

    name: str
    """Robot identifier, e.g. ``"go2_arx"``."""
    urdf_path: Path
    """URDF of the arm (and body collision shapes)."""
    arm_base_frame: str
    """URDF frame of the arm base."""
    ee_frame: str
    """URDF frame of the TCP (+x = approach)."""
    T_base_armbase: Pose3
    """Mount: the arm base in the floor-level chassis frame [m]."""
    footprint_radius_m: float
    """Radius of the circle about the base origin that bounds the chassis [m]."""
    camera: CameraSpec
    """The wrist depth camera."""
    gripper_max_width_m: float
    """Full gripper stroke [m]."""
    shell_path: Path | None = None
    """Fitted reachability shell JSON (``anchor.shell/1``), or ``None``."""
    footprint_box: FootprintBox | None = None
    """The chassis' rectangular footprint, for the base-pose refiner's hard checks; ``None``
    uses the disc ``footprint_radius_m``."""

    def arm_base_in_world(self, base_pose: Pose2) -> Pose3:
        """T_world_armbase for the chassis at ``base_pose``."""
        return base_pose.to_pose3() @ self.T_base_armbase
