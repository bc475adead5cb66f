"""Physical anchors A_t (paper Table I): the robot, the objects, one immutable snapshot per cycle."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from anchor.errors import AnchorValueError
from anchor.geometry import AABB, Box2, FloatArray, Pose2, Pose3, as_points, column_max, column_min
from anchor.types import GripperReading

__all__ = ["Anchors", "ObjectAnchor", "RobotAnchor"]


@dataclass(frozen=True, slots=True, eq=False)
class RobotAnchor:
    """The robot's own evidence at time ``timestamp``."""

    base_pose: Pose2
    """Chassis pose T_world_base."""
    arm_base_pose: Pose3
    """T_world_armbase: the arm's mount frame in the world."""
    gripper: GripperReading
    """Gripper width [m], motor current [A], closed flag."""
    camera_pose: Pose3
    """T_world_camera of the wrist camera."""
    wrist_roi_points: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    """Depth points ``(M, 3)`` inside the gripper's region of interest, world frame [m]."""
    timestamp: float = 0.0
    """Time [s]."""

    def __post_init__(self) -> None:
        object.__setattr__(
            self,
            "wrist_roi_points",
            as_points(self.wrist_roi_points, "RobotAnchor.wrist_roi_points"),
        )


@dataclass(frozen=True, slots=True, eq=False)
class ObjectAnchor:
    """A tracked object: identity, label and the geometric evidence behind it."""

    id: str
    """Stable track id (e.g. ``"orange#0"``)."""
    label: str
    """Open-vocabulary label (the query phrase it answers)."""
    confidence: float
    """Detector confidence of the latest association, in [0, 1]."""
    points_world: FloatArray
    """Latest segmented points ``(N, 3)``, world frame [m]; N >= 1."""
    last_seen: float
    """Time of the latest detection [s]."""
    stability: float = 1.0
    """Fraction of the recent frames in which the track was detected with enough points, [0, 1]."""
    stable: bool = True
    """Whether the track meets the stability rule (seen in k of the last m frames, >= n points)."""
    displaced: bool = False
    """Whether the latest association moved the centroid by more than the displacement threshold."""
    aabb: AABB = field(init=False)
    """Axis-aligned box of ``points_world``."""
    centroid: FloatArray = field(init=False)
    """Mean of ``points_world`` ``(3,)`` [m]."""

    def __post_init__(self) -> None:
        pts = as_points(self.points_world, f"object anchor {self.id!r}", allow_empty=False)
        pts.flags.writeable = False
        object.__setattr__(self, "points_world", pts)
        object.__setattr__(self, "aabb", AABB(column_min(pts), column_max(pts)))
        centroid = pts.mean(axis=0)
        centroid.flags.writeable = False
        object.__setattr__(self, "centroid", centroid)
        if not 0.0 <= self.confidence <= 1.0:
            raise AnchorValueError(
                f"object anchor {self.id!r}: confidence {self.confidence} not in [0, 1]"
            )

    def _updated(
        self,
        confidence: float,
        last_seen: float,
        stability: float,
        stable: bool,
        displaced: bool,
    ) -> ObjectAnchor:
        """This anchor with new bookkeeping and the same points.

        The anchor the constructor gives for them: the validated points, box and centroid
        (immutable) are shared instead of computed again.
        """
        if not 0.0 <= confidence <= 1.0:
            raise AnchorValueError(
                f"object anchor {self.id!r}: confidence {confidence} not in [0, 1]"
            )
        cls = type(self)
        anchor = cls.__new__(cls)
        for name, value in (
            ("id", self.id),
            ("label", self.label),
            ("confidence", confidence),
            ("points_world", self.points_world),
            ("last_seen", last_seen),
            ("stability", stability),
            ("stable", stable),
            ("displaced", displaced),
            ("aabb", self.aabb),
            ("centroid", self.centroid),
        ):
            object.__setattr__(anchor, name, value)
        return anchor

    @property
    def box_xy(self) -> Box2:
        """The xy-projected bounding box B^xy used by ``in`` (Eq. 2)."""
        return self.aabb.xy()


@dataclass(frozen=True, slots=True, eq=False)
class Anchors(Mapping[str, ObjectAnchor]):
    """A_t: an immutable snapshot of the robot anchor and the object anchors, keyed by id."""

    t: float
    """Snapshot time [s]."""
    robot: RobotAnchor
    """The robot anchor."""
    objects: Mapping[str, ObjectAnchor] = field(default_factory=dict)
    """Object anchors by id."""

    def __post_init__(self) -> None:
        objects = dict(self.objects)
        for key, obj in objects.items():
            if key != obj.id:
                raise AnchorValueError(
                    f"Anchors: key {key!r} does not match the anchor id {obj.id!r}"
                )
        object.__setattr__(self, "objects", MappingProxyType(objects))

    def __getitem__(self, key: str) -> ObjectAnchor:
        try:
            return self.objects[key]
        except KeyError:
            raise AnchorValueError(
                f"no object anchor {key!r} at t={self.t}; known: {sorted(self.objects)}"
            ) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self.objects)

    def __len__(self) -> int:
        return len(self.objects)

    def with_label(self, label: str, *, stable_only: bool = False) -> list[ObjectAnchor]:
        """Anchors answering ``label``, most confident first (ties by id)."""
        found = [
            a for a in self.objects.values() if a.label == label and (a.stable or not stable_only)
        ]
        return sorted(found, key=lambda a: (-a.confidence, a.id))

    def best(self, label: str, *, stable_only: bool = False) -> ObjectAnchor | None:
        """The most confident anchor for ``label``, or ``None`` when there is none."""
        found = self.with_label(label, stable_only=stable_only)
        return found[0] if found else None
