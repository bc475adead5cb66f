"""What the four primitives share: the agent's world model, the primitive driver and its result.

:class:`WorldModel` turns guarded adapter calls into A_t and S_t: every :meth:`WorldModel.perceive`
observes once, integrates the detections into the :class:`~anchor.world.ObjectTracker` (with the
camera frustum as the visibility test), the range scan into the :class:`~anchor.world.OccupancyGrid`,
the viewed floor area into the :class:`~anchor.world.SceneGraph` beliefs, and builds the snapshot
A_t; :meth:`WorldModel.evaluate` grounds the task's objects on anchors and runs
:class:`~anchor.predicates.PredicateEvaluator` (S_t = G(A_t), Eq. 1). It also keeps x̂_o, the
expected arrival anchor ``obj_find`` returns for each object.

:class:`Primitive` is the driver every action primitive shares: it validates the action's
arguments, sets the primitive's deadline, runs the hook :meth:`Primitive.execute`, and turns a
timeout or a misbehaving adapter into a typed :class:`~anchor.recovery.Failure` result, so a
primitive never raises into the loop.
"""

from __future__ import annotations

import abc
import enum
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, ClassVar, Protocol

import numpy as np
from numpy.typing import NDArray

from anchor.errors import AnchorError, AnchorTimeoutError, AnchorValueError
from anchor.geometry import FloatArray, Pose2, Pose3, voxel_downsample
from anchor.planning.spec import TaskSpec
from anchor.predicates.evaluator import PredicateEvaluator
from anchor.predicates.grounding import Grounding
from anchor.predicates.state import ROBOT, SymbolicState
from anchor.primitives.guard import GuardedRobot
from anchor.recovery.failures import Failure, FailureKind
from anchor.types import FootprintBox, GraspCandidates, MotionResult, MotionStatus, Observation
from anchor.world.anchors import Anchors, ObjectAnchor, RobotAnchor
from anchor.world.occupancy import OccupancyGrid
from anchor.world.scene_graph import SceneGraph
from anchor.world.tracking import ObjectTracker, TrackerConfig, frustum_visibility

__all__ = [
    "ArmPathCheck",
    "Deadline",
    "IKCheck",
    "Primitive",
    "PrimitiveConfig",
    "PrimitiveResult",
    "PrimitiveStatus",
    "WorldModel",
    "arm_path_clear_of",
    "box_in_frame",
    "motion_failure",
    "move_arm_through",
    "seat_on_pads",
    "seat_on_pads_indexed",
]


def seat_on_pads(candidates: GraspCandidates, config: PrimitiveConfig) -> GraspCandidates:
    """``candidates`` with each TCP moved forward along its approach to seat the grasp point.

    A proposer's grasp point is the object's estimated centre between the fingers. The TCP goes
    past it by the distance from the TCP back to the middle of the pads (``finger_length_m / 2 -
    finger_tip_m``), less where the object's half-depth along the approach (the candidate's
    ``depth``) would then come within ``seat_palm_gap_m`` of the housing (``palm_offset_m``) or
    the finger tips would pass the object's far side (a shelf's back or a wall behind it);
    never backwards. Each seated candidate is followed by the proposed one (same score), for
    the checks to fall back on. Unchanged when ``config.seat_on_pads`` is off or there are no
    candidates. :func:`seat_on_pads_indexed` also returns which candidate each row came from.
    """
    return seat_on_pads_indexed(candidates, config)[0]


def seat_on_pads_indexed(
    candidates: GraspCandidates, config: PrimitiveConfig
) -> tuple[GraspCandidates, NDArray[np.int64]]:
    """:func:`seat_on_pads` and, per returned row, the index of the candidate it came from.

    Ranking by temporal consistency (Eq. 11) belongs before seating: the seat's advance depends
    on the per-frame ``depth`` estimate, so seated poses move more between two frames than the
    proposed ones, and scoring them would rank the proposed pose of a pair first.
    """
    n = len(candidates)
    if not config.seat_on_pads or n == 0:
        return candidates, np.arange(n, dtype=np.int64)
    mid_pad = 0.5 * config.finger_length_m - config.finger_tip_m
    depth = np.asarray(candidates.depths, dtype=np.float64)
    palm_room = config.palm_offset_m - config.seat_palm_gap_m - depth
    tips_room = depth - config.finger_tip_m
    advance = np.clip(np.minimum(mid_pad, np.minimum(palm_room, tips_room)), 0.0, None)
    approach = np.asarray(candidates.rotations, dtype=np.float64)[:, :, 0]
    raw = np.asarray(candidates.translations, dtype=np.float64)
    moved = raw + advance[:, None] * approach
    # each seated grasp is followed by the proposed one, at the same score: where the seated
    # pose fails a check (the hand too close to the support, out of the arm's reach) the
    # proposed pose is tried next
    seated = advance > 1e-6
    index = np.repeat(np.arange(n, dtype=np.int64), np.where(seated, 2, 1))
    second = np.zeros(index.size, dtype=bool)
    second[1:] = index[1:] == index[:-1]
    translations = np.where(second[:, None], raw[index], moved[index])
    out = GraspCandidates(
        scores=np.asarray(candidates.scores)[index],
        widths=np.asarray(candidates.widths)[index],
        heights=np.asarray(candidates.heights)[index],
        depths=np.asarray(candidates.depths)[index],
        rotations=np.asarray(candidates.rotations)[index],
        translations=translations,
    )
    return out, index


IKCheck = Any
"""``Callable[[Pose3], bool]``: whether a TCP pose in the arm-base frame has an IK solution."""


class ArmPathCheck(Protocol):
    """Whether the arm moving through TCP poses keeps clear (:meth:`WorldModel.arm_path_clear`)."""

    def __call__(
        self,
        poses: Sequence[Pose3 | None],
        obstacles_armbase: FloatArray,
        load: FloatArray | None = None,
    ) -> bool:
        """``poses`` in the arm-base frame (``None``: stowed), ``load`` a ``(2, 3)`` TCP-frame box."""
        ...


def box_in_frame(lo: FloatArray, hi: FloatArray, T_world_frame: Pose3) -> FloatArray:
    """The box ``(2, 3)`` (lo, hi) in ``T_world_frame``'s frame bounding the world box lo..hi."""
    lo = np.asarray(lo, dtype=np.float64).reshape(3)
    hi = np.asarray(hi, dtype=np.float64).reshape(3)
    corners = np.array([[(lo, hi)[(k >> i) & 1][i] for i in range(3)] for k in range(8)])
    local = T_world_frame.inverse().apply(corners)
    return np.stack([local.min(axis=0), local.max(axis=0)])


@dataclass(frozen=True, slots=True)
class PrimitiveConfig:
    """Settings of the four primitives (units in each field)."""

    look_headings: int = 4
    """obj_find: minimum headings of a look-around at each viewpoint (evenly spaced over 360 deg;
    more are used when the camera's FOV needs them, see ``look_overlap``)."""
    look_overlap: float = 0.1
    """obj_find: fraction of the horizontal FOV by which neighbouring look-around views overlap,
    in [0, 1)."""
    confirm_frames: int = 3
    """Frames observed in place to stabilise a detected target (segmentation stability)."""
    recall_look_m: float = 1.2
    """obj_find: a target remembered within this distance of the arm base is looked at with the
    wrist camera before any exploration [m]."""
    frontier_min_size: int = 3
    """obj_find: smallest frontier considered [cells]."""
    visited_radius_m: float = 0.6
    """obj_find: frontier goals this close to a visited viewpoint are skipped [m]."""
    max_viewpoints: int = 40
    """obj_find: viewpoints visited before the search gives up (exploration budget)."""
    nav_timeout_s: float = 60.0
    """Timeout passed to ``navigate_to`` [s]."""
    path_clearance_m: float = 0.05
    """Paths keep this much beyond the footprint radius from occupied cells when they can [m]
    (path following deviates by a few centimetres; the footprint radius alone leaves none)."""
    replan_ahead_m: float = 1.0
    """A path whose footprint leaves known-free space farther ahead than this is driven in legs,
    observing and re-planning in between [m] (see ``drive_along_grid_path``)."""
    max_path_segments: int = 8
    """Most legs of one drive (the last one goes to the goal whatever the map says)."""
    arm_timeout_s: float = 10.0
    """Timeout passed to ``move_to`` / ``home`` [s]."""
    observe_footprint_attempts: int = 2
    """align: times the base drives to observe an unknown footprint before giving up."""
    observe_footprint_m: float = 1.2
    """align: such a viewpoint stops this far from the pose to observe [m]."""
    final_approach_m: tuple[float, ...] = (0.3, 0.45, 0.6, 0.8, 1.0, 1.2)
    """align, with a footprint box: lengths [m] of the straight last leg into a refined pose
    whose bounding disc is not free (the base turns where its disc is free, then walks in along
    its heading), shortest first."""
    final_reverse_max_m: float = 0.5
    """align: the last leg may also be walked backwards when no longer than this [m] (a base
    controller faces its travel direction on longer legs)."""
    standoff_m: float = 0.55
    """Base-alignment ablation: distance from the target of the naive endpoint [m]."""
    displaced_m: float = 0.3
    """A target re-anchored farther than this from x̂_o has been displaced [m]."""
    match_translation_m: float = 0.03
    """grasp: translation tolerance of a two-frame match [m]."""
    match_rotation_rad: float = math.radians(20.0)
    """grasp: rotation tolerance of a two-frame match [rad]."""
    tilt_free_rad: float = math.radians(25.0)
    """grasp, Eq. (11) F: approach tilt from gravity tolerated without penalty [rad]."""
    tilt_scale_rad: float = math.radians(8.0)
    """grasp, Eq. (11) F: beyond the free band F = exp(-((tilt - free)/scale)^2) [rad]."""
    min_score: float = 0.0
    """grasp: candidates scoring at or below this are discarded (0 keeps every consistent pair:
    F then only orders them, so a scene offering only side grasps still gets its best one)."""
    roll_free_rad: float = math.radians(10.0)
    """grasp, Eq. (11) F: elevation of the closing axis out of the horizontal plane tolerated
    without penalty [rad] (beyond it F falls with ``tilt_scale_rad``)."""
    side_grasp_weight: float = 0.5
    """grasp, Eq. (11) F: weight of a level approach (horizontal within ``tilt_free_rad``, closing
    across the object's side walls) relative to a top-down one, in [0, 1]; F = max(F_down,
    weight * F_level). The two gravity-aligned approaches are both kept (a chassis-mounted arm
    often cannot reach over a low table's object top-down); 0 gives the top-down-only penalty."""
    finger_length_m: float = 0.0714
    """grasp: finger pad length along the approach [m] (ARX X5 finger box)."""
    finger_tip_m: float = 0.013
    """grasp: how far the finger tips reach past the TCP along the approach [m] (X5: tips 0.158 m,
    TCP 0.145 m from link6)."""
    finger_thickness_m: float = 0.012
    """grasp: finger thickness along the closing axis [m]."""
    finger_height_m: float = 0.03
    """grasp: finger height along the binormal [m]."""
    palm_size_m: tuple[float, float, float] = (0.084, 0.174, 0.06)
    """grasp: gripper housing box behind the fingers (approach, closing, binormal) [m] (X5 link6
    2025 dual-rail gripper)."""
    palm_offset_m: float = 0.061
    """grasp: distance from the TCP back to the housing's front face [m]."""
    seat_on_pads: bool = True
    """grasp: move each proposed grasp along its approach so the grasp point (the object's
    estimated centre) sits mid-pad instead of at the TCP (:func:`seat_on_pads`). The X5's TCP is
    13 mm short of the finger tips: a TCP on the centre holds a round object by its near cap at
    the pad tips, whose contact normals push it out of the fingers."""
    max_grasp_lever_m: float = 0.036
    """grasp: candidates whose closing line (through the middle of the pads) passes farther than
    this from the target's centroid are tried after the others (:func:`grasp_lever`): half the
    pad length, so the object's centre lies within the pads' reach of the line. ``inf`` turns
    the ranking off."""
    seat_palm_gap_m: float = 0.01
    """grasp: a seated object keeps this gap to the housing's front face [m] (its half-depth
    along the approach is the candidate's ``depth``)."""
    fit_margin_m: float = 0.004
    """grasp: the target's extent along the closing axis plus this must fit the open stroke [m]."""
    hand_clearance_m: float = 0.002
    """grasp: the hand boxes are grown by this much when counting obstacle points in them [m]."""
    support_clearance_m: float = 0.003
    """grasp: every hand-box corner must stay this far above the target's support surface [m]."""
    gripper_clearance_m: float = 0.04
    """grasp: radius of the capsule swept by the gripper body behind the TCP [m]."""
    gripper_length_m: float = 0.18
    """grasp: length of that capsule along -approach, from 2 cm behind the TCP [m]."""
    max_obstacle_points: int = 3
    """grasp: obstacle points (the cloud minus the target) tolerated inside the capsule."""
    pregrasp_offset_m: float = 0.08
    """grasp/place: back-off along the approach axis before the final motion [m]."""
    lift_m: float = 0.10
    """grasp: lift after closing [m]."""
    drop_pitches_rad: tuple[float, ...] = tuple(
        math.radians(d) for d in (90.0, 70.0, 45.0, 20.0, 0.0)
    )
    """place: hand pitches tried for the drop pose, first IK-feasible wins [rad] (pi/2 = top-down,
    0 = level)."""
    view_lift_m: float = 0.3
    """place: height above the drop pose from which the release is re-anchored [m] (when the arm
    reaches it; else from the pre-drop pose; the wrist camera's minimum range is 0.28 m)."""
    drop_clearance_m: float = 0.05
    """place: safety clearance of the held object above the container's surface [m]."""
    lidar_max_range_m: float = 8.0
    """Occupancy update: rays are cut at this range [m]."""
    lidar_clear_rise_m: float = 0.05
    """Range-scan rays ending more than this above the sensor clear no cells [m] (they pass
    over obstacles just below the sensor's height)."""
    obstacle_z_band_m: tuple[float, float] = (0.05, 2.0)
    """Occupancy update: scan and depth points in this height band are obstacles [m]."""
    cloud_voxel_m: float = 0.05
    """Depth cloud voxel size for the occupancy update [m] (0 disables the depth update)."""
    approach_view_m: float = 0.9
    """obj_find: distance of the close viewpoint from a detected but unstable target [m]."""
    backoff_m: float = 0.25
    """obj_find: back-off distance after the base was stopped by contact [m]."""
    operable_poses: int = 24
    """align: when no grasp proposed on the target is executable from where the aligned base
    stands, this many of the refiner's feasible grid poses are tried, cheapest first, for one
    from which a grasp is (0: no grasp check; see ``Align.operable_goal``)."""
    align_approach: str = "robot"
    """align: d_ee of Eq. (8): ``"robot"`` (the horizontal direction from the robot to the
    target) or ``"grasp"`` (the approach axis of the best-scored grasp proposed on the target,
    falling back to ``"robot"`` when none is proposed)."""
    operable_candidates: int = 16
    """align: the best grasp candidates (by proposer score) checked per pose."""
    second_look_belief: float = 0.1
    """obj_find: when every frontier is explored, each region whose target-existence belief is
    still at least this gets a second look (a viewpoint ``approach_view_m`` from its centre,
    facing it, ``confirm_frames`` frames there, then a look-around) before the target is confirmed
    missing, >= 0 (above 1: no second look). One pass can miss a target that was occluded,
    or not detected, in the few frames that covered its region."""

    def __post_init__(self) -> None:
        if not (
            isinstance(self.side_grasp_weight, int | float) and 0.0 <= self.side_grasp_weight <= 1.0
        ):
            raise AnchorValueError(
                f"PrimitiveConfig.side_grasp_weight must be in [0, 1], got {self.side_grasp_weight!r}"
            )
        if len(self.palm_size_m) != 3 or not all(
            isinstance(v, int | float) and math.isfinite(v) and v > 0 for v in self.palm_size_m
        ):
            raise AnchorValueError(
                f"PrimitiveConfig.palm_size_m must be three sizes > 0 [m], got {self.palm_size_m!r}"
            )
        if not self.drop_pitches_rad or not all(
            isinstance(v, int | float) and 0.0 <= v <= math.pi / 2 + 1e-9
            for v in self.drop_pitches_rad
        ):
            raise AnchorValueError(
                "PrimitiveConfig.drop_pitches_rad must be pitches in [0, pi/2] rad, got "
                f"{self.drop_pitches_rad!r}"
            )
        for name in (
            "finger_tip_m",
            "palm_offset_m",
            "seat_palm_gap_m",
            "hand_clearance_m",
            "support_clearance_m",
            "fit_margin_m",
            "view_lift_m",
            "recall_look_m",
            "path_clearance_m",
            "replan_ahead_m",
            "observe_footprint_m",
            "final_reverse_max_m",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise AnchorValueError(f"PrimitiveConfig.{name} must be >= 0, got {value!r}")
        if not all(
            isinstance(v, int | float) and math.isfinite(v) and v > 0 for v in self.final_approach_m
        ):
            raise AnchorValueError(
                f"PrimitiveConfig.final_approach_m must hold lengths > 0 [m], got "
                f"{self.final_approach_m!r}"
            )
        if not (isinstance(self.max_grasp_lever_m, int | float) and self.max_grasp_lever_m > 0):
            raise AnchorValueError(
                "PrimitiveConfig.max_grasp_lever_m must be > 0 [m] (inf: off), got "
                f"{self.max_grasp_lever_m!r}"
            )
        if not (
            isinstance(self.second_look_belief, int | float)
            and math.isfinite(self.second_look_belief)
            and self.second_look_belief >= 0.0
        ):
            raise AnchorValueError(
                f"PrimitiveConfig.second_look_belief must be >= 0, got {self.second_look_belief!r}"
            )
        if not (isinstance(self.look_overlap, int | float) and 0.0 <= self.look_overlap < 1.0):
            raise AnchorValueError(
                f"PrimitiveConfig.look_overlap must be in [0, 1), got {self.look_overlap!r}"
            )
        for name in (
            "look_headings",
            "confirm_frames",
            "frontier_min_size",
            "max_viewpoints",
            "max_path_segments",
        ):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise AnchorValueError(f"PrimitiveConfig.{name} must be an int >= 1, got {value!r}")
        if self.align_approach not in ("robot", "grasp"):
            raise AnchorValueError(
                "PrimitiveConfig.align_approach must be 'robot' or 'grasp', got "
                f"{self.align_approach!r}"
            )
        for name, least in (("operable_poses", 0), ("operable_candidates", 1)):
            value = getattr(self, name)
            if not isinstance(value, int) or value < least:
                raise AnchorValueError(
                    f"PrimitiveConfig.{name} must be an int >= {least}, got {value!r}"
                )
        if (
            not isinstance(self.observe_footprint_attempts, int)
            or self.observe_footprint_attempts < 0
        ):
            raise AnchorValueError(
                "PrimitiveConfig.observe_footprint_attempts must be an int >= 0, got "
                f"{self.observe_footprint_attempts!r}"
            )
        for name in (
            "visited_radius_m",
            "nav_timeout_s",
            "arm_timeout_s",
            "standoff_m",
            "displaced_m",
            "match_translation_m",
            "match_rotation_rad",
            "tilt_scale_rad",
            "lidar_max_range_m",
            "lidar_clear_rise_m",
            "approach_view_m",
            "backoff_m",
            "finger_length_m",
            "finger_thickness_m",
            "roll_free_rad",
            "finger_height_m",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise AnchorValueError(f"PrimitiveConfig.{name} must be > 0, got {value!r}")


class Deadline:
    """A wall-clock deadline for one primitive (host monotonic clock)."""

    def __init__(self, seconds: float, what: str) -> None:
        self.end = time.monotonic() + float(seconds)
        self.seconds = float(seconds)
        self.what = what

    def remaining(self) -> float:
        """Seconds left (negative when expired)."""
        return self.end - time.monotonic()

    def check(self) -> None:
        """Raise :class:`~anchor.errors.AnchorTimeoutError` once expired."""
        if self.remaining() <= 0.0:
            raise AnchorTimeoutError(f"{self.what} exceeded its {self.seconds:g} s budget")


def motion_failure(result: MotionResult, action: str, *, arm: bool, t: float) -> Failure:
    """The typed failure for a motion that did not succeed."""
    kinds = {
        MotionStatus.UNREACHABLE: FailureKind.IK_INFEASIBLE if arm else FailureKind.MOTION_FAILED,
        MotionStatus.COLLISION: FailureKind.COLLISION,
        MotionStatus.TIMEOUT: FailureKind.TIMEOUT,
    }
    return Failure(
        kinds.get(result.status, FailureKind.MOTION_FAILED),
        action,
        {"status": result.status.value, "arm": arm, "duration_s": result.duration_s},
        f"{'arm' if arm else 'base'} motion ended {result.status.value}: {result.message}",
        t,
    )


class _VoxelMap:
    """One point per occupied voxel: the first point of the latest frame that fell in it.

    Points are kept in the order their voxels were first seen (within a frame: lexicographic
    voxel order). Voxel keys ``floor(p / edge)`` are packed into one int64 (21 bits per axis),
    so coordinates must lie within ``edge * 2**20`` of the origin (31 km for 3 cm voxels);
    points beyond that are ignored.
    """

    _BITS = 21
    _OFFSET = 1 << 20

    def __init__(self, edge_m: float) -> None:
        self.edge_m = float(edge_m)
        self._codes_sorted = np.zeros(0, dtype=np.int64)
        self._slot_of_sorted = np.zeros(0, dtype=np.int64)
        self._points = np.zeros((256, 3))
        self._n = 0

    def __len__(self) -> int:
        return self._n

    def points(self) -> FloatArray:
        """The stored points ``(M, 3)`` in first-seen order [m] (a copy)."""
        return self._points[: self._n].copy()

    def insert(self, pts: FloatArray) -> None:
        """Store one point per voxel of ``pts`` ``(N, 3)``, replacing earlier frames' points."""
        keys: NDArray[np.int64] = np.floor(pts / self.edge_m).astype(np.int64) + self._OFFSET
        in_range = (keys >= 0) & (keys < (1 << self._BITS))
        ok = in_range[:, 0] & in_range[:, 1] & in_range[:, 2]
        if not np.all(ok):
            keys, pts = keys[ok], pts[ok]
        codes = (keys[:, 0] << (2 * self._BITS)) | (keys[:, 1] << self._BITS) | keys[:, 2]
        unique: tuple[NDArray[np.int64], NDArray[np.int64]] = np.unique(codes, return_index=True)
        codes, first = unique
        if codes.shape[0] == 0:
            return
        new_pts = np.take(pts, first, axis=0)  # pts[first] (take: cheaper row gather)
        m = self._codes_sorted.shape[0]
        pos: NDArray[np.int64] = np.searchsorted(self._codes_sorted, codes)
        known: NDArray[np.bool_] = pos < m
        known[known] = self._codes_sorted[pos[known]] == codes[known]
        self._points[self._slot_of_sorted[pos[known]]] = np.compress(known, new_pts, axis=0)
        fresh = ~known
        k = int(fresh.sum())
        if k == 0:
            return
        if self._n + k > self._points.shape[0]:
            grown = np.zeros((max(2 * self._points.shape[0], self._n + k), 3))
            grown[: self._n] = self._points[: self._n]
            self._points = grown
        slots = np.arange(self._n, self._n + k, dtype=np.int64)
        self._points[slots] = np.compress(fresh, new_pts, axis=0)
        self._codes_sorted = np.insert(self._codes_sorted, pos[fresh], codes[fresh])
        self._slot_of_sorted = np.insert(self._slot_of_sorted, pos[fresh], slots)
        self._n += k


class WorldModel:
    """The agent's physically anchored world model (A_t and S_t), fed only by guarded adapters.

    Args:
        robot: The guarded robot.
        spec: The task (objects and phrases).
        evaluator: The predicate evaluator G.
        tracker_config: Tracker settings (stability rule from the thresholds).
        scene_graph: Rooms and regions with priors (``None``: an empty graph, i.e. no regional
            belief; frontiers are then ranked by travel cost alone).
        grid: Occupancy grid (``None``: 5 cm cells about the start pose, growing).
        config: Primitive settings (occupancy update parameters).
    """

    def __init__(
        self,
        robot: GuardedRobot,
        spec: TaskSpec,
        evaluator: PredicateEvaluator,
        *,
        tracker_config: TrackerConfig | None = None,
        scene_graph: SceneGraph | None = None,
        grid: OccupancyGrid | None = None,
        config: PrimitiveConfig | None = None,
    ) -> None:
        self.robot = robot
        self.spec = spec
        self.evaluator = evaluator
        self.config = PrimitiveConfig() if config is None else config
        self.tracker = ObjectTracker(tracker_config)
        self.scene_graph = SceneGraph() if scene_graph is None else scene_graph
        self.grid = grid
        self.expected: dict[str, FloatArray] = {}
        """x̂_o: expected arrival anchor (world xyz [m]) per PDDL object name."""
        self.slot: tuple[Pose2, FootprintBox] | None = None
        """A pose ``align`` walked straight into because its bounding disc is not free, and the
        footprint box checked there; the next drive from there walks straight out first."""
        self.arm_path_clear: ArmPathCheck | None = None
        """``f(poses, obstacles_armbase (N, 3), load=None) -> bool``: whether the arm moving
        through the TCP poses in order (arm-base frame; ``None`` = the stowed configuration) keeps
        clear of the obstacle points all along, and a carried ``load`` (its box in the TCP frame)
        clear of the robot's body (``None``: not checked; the agent sets it from its arm model)."""
        self.held_box_tcp: FloatArray | None = None
        """The carried object's box ``(2, 3)`` (lo, hi) in the TCP frame [m], set when the hand
        closes on it (:meth:`attach_box`), cleared on release."""
        self.dropped: tuple[str, FloatArray] | None = None
        """The item that last slipped from the hand and where it was then (world xyz [m]: its
        carried anchor's centroid): ``obj_find`` looks at the floor around there first."""
        self.grounded: dict[str, str] = {}
        """PDDL object name -> the anchor id it is grounded on."""
        self.empty_grasps: dict[str, list[tuple[FloatArray, FloatArray]]] = {}
        """PDDL object name -> grasps that closed on nothing or whose motion touched the scene:
        ``(offset, approach)``, the TCP's
        offset from the target's anchor centroid and its approach axis (world frame); the grasp
        primitive tries other candidates before these (kept across re-finding the object)."""
        self._held: str | None = None
        self._carry: tuple[str, Pose3] | None = None
        self.observation: Observation | None = None
        self.anchors: Anchors | None = None
        self.state: SymbolicState | None = None
        self.t_first = math.nan
        """Timestamp of the first observation [s] (nan before it)."""
        self._t_last = -math.inf
        self.observations = 0
        self.map_voxel_m = 0.03
        """Voxel edge of the accumulated 3-D obstacle map [m]."""
        self._voxels = _VoxelMap(self.map_voxel_m)
        self.coverage_cell_m = 0.5
        """Edge of the camera-coverage cells [m]."""
        self.covered: set[tuple[int, int]] = set()
        """Coverage cells the camera has looked at (within ``coverage_range_m`` and the FOV)."""
        self.coverage_range_m = min(2.0, float(self.model.camera.max_range_m))
        """Range [m] within which a look counts as having covered the floor."""

    @property
    def t_last(self) -> float:
        """Timestamp of the latest observation [s] (0 before the first)."""
        return self._t_last if math.isfinite(self._t_last) else 0.0

    @property
    def model(self) -> Any:
        """The robot model."""
        return self.robot.model

    @property
    def held(self) -> str | None:
        """PDDL name of the item the last successful grasp picked (cleared by place/forget).

        Clearing it also stops carrying the item's anchor with the hand (:meth:`attach`).
        """
        return self._held

    @held.setter
    def held(self, name: str | None) -> None:
        if name is None:
            self._carry = None
        self._held = name

    def attach(self, name: str) -> bool:
        """Carry ``name``'s anchor with the hand from now on (the gripper has closed on it).

        The anchor's points then follow the wrist camera's motion between frames (the camera is
        rigid with the gripper), so a held object the detector cannot segment in the hand still
        sits where the wrist ROI should see it; the ``holding`` rule checks that it does. Call
        right after closing, with the latest observation taken with the gripper closed.
        Returns whether there was an anchor to attach.
        """
        anchor = self.anchor_of(name)
        if anchor is None or self.observation is None:
            self._carry = None
            return False
        self._carry = (anchor.id, self.observation.camera_pose)
        return True

    def detach(self) -> None:
        """Stop carrying a held anchor with the hand (the grasp failed or the item was released)."""
        self._carry = None
        self.held_box_tcp = None

    def attach_box(self, name: str, T_world_tcp: Pose3) -> FloatArray | None:
        """Record ``name``'s anchor box in the TCP frame (the hand closed on it at ``T_world_tcp``).

        The eight corners of the anchor's world box, in the TCP frame, bound the load the arm
        then carries (:attr:`held_box_tcp`); ``None`` without an anchor.
        """
        self.held_box_tcp = None
        anchor = self.anchor_of(name)
        if anchor is None:
            return None
        self.held_box_tcp = box_in_frame(anchor.aabb.lo, anchor.aabb.hi, T_world_tcp)
        return self.held_box_tcp

    def release(self) -> None:
        """The hand no longer holds anything (released, slipped): no held item, no carried anchor.

        The item's anchor stays where it was last carried to instead of following the hand.
        """
        self.held = None
        self.detach()

    def _visibility(self, camera_pose: Pose3) -> Callable[[FloatArray], NDArray[np.bool_]]:
        """Which world points the wrist camera could see: its frustum minus the held item's shadow.

        A carried item sits right in front of the wrist camera; tracks behind it (within its
        angular radius, farther than it) are occluded, not missed, so they do not expire while
        the robot carries something to them.
        """
        frustum = frustum_visibility(camera_pose, self.model.camera)
        held = None
        if self._carry is not None:
            held = self.tracker.anchors().get(self._carry[0])
        if held is None:
            return frustum
        cam = camera_pose.translation
        to_held = held.centroid - cam
        dist = float(np.linalg.norm(to_held))
        radius = 0.5 * float(np.max(held.aabb.extent))
        if dist <= 1e-6:
            return frustum
        cos_shadow = math.cos(math.atan2(radius, dist))
        axis = to_held / dist

        def visible(points_world: FloatArray) -> NDArray[np.bool_]:
            pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
            rel = pts - cam
            rng = np.linalg.norm(rel, axis=1)
            cosang = (rel @ axis) / np.maximum(rng, 1e-12)
            shadow = (cosang >= cos_shadow) & (rng > dist + radius)
            return np.asarray(frustum(pts) & ~shadow, dtype=bool)

        return visible

    def _carry_held(self, camera_pose: Pose3, t: float) -> None:
        if self._carry is None:
            return
        tid, previous = self._carry
        if tid not in self.tracker.anchors():
            self._carry = None
            return
        self.tracker.carry(tid, camera_pose @ previous.inverse(), t)
        self._carry = (tid, camera_pose)

    def propose(self, points_world: FloatArray, *, seat: bool = True) -> GraspCandidates:
        """Grasp candidates on ``points_world`` from the robot's proposer, seated on the pads.

        See :func:`seat_on_pads`; every primitive that proposes grasps goes through here
        (``seat=False``: as proposed, for a caller that seats them after ranking).
        """
        proposed = self.robot.propose(points_world)
        return seat_on_pads(proposed, self.config) if seat else proposed

    def phrase(self, name: str) -> str:
        """The detector phrase of PDDL object ``name``."""
        return self.spec.phrase_of(name)

    def perceive(self) -> Anchors:
        """Observe once and integrate it: tracker, occupancy grid, scene-graph belief, A_t."""
        obs = self.robot.observe(self.spec.queries)
        # the pose the observation's points were computed with: the arm base derived from it
        # sees the target through the joints alone (another reading adds its noise twice)
        pose = obs.base_pose if obs.base_pose is not None else self.robot.pose()
        gripper = self.robot.gripper()
        t = float(obs.timestamp)
        if not math.isfinite(t):
            raise AnchorValueError(f"perception returned a non-finite timestamp {t}")
        t = max(t, self.tracker.t if math.isfinite(self.tracker.t) else t, self._t_last)
        if math.isnan(self.t_first):
            self.t_first = t
        self._t_last = t
        self.observations += 1
        self._carry_held(obs.camera_pose, t)
        self.tracker.update(obs.detections, t, in_view=self._visibility(obs.camera_pose))
        self._update_grid(obs, pose)
        self._update_voxels(obs)
        self._update_beliefs(obs, pose)
        self._update_coverage(obs, pose)
        robot = RobotAnchor(
            base_pose=pose,
            arm_base_pose=self.model.arm_base_in_world(pose),
            gripper=gripper,
            camera_pose=obs.camera_pose,
            wrist_roi_points=obs.wrist_roi_points,
            timestamp=t,
        )
        self.observation = obs
        self.anchors = self.tracker.snapshot(robot, t)
        return self.anchors

    def _update_grid(self, obs: Observation, pose: Pose2) -> None:
        cfg = self.config
        if self.grid is None:
            self.grid = OccupancyGrid(0.05, (pose.x - 5.0, pose.y - 5.0), (200, 200))
        # the body lidar, then a downward-looking one (the floor and low obstacles it sees
        # around the base, which the body lidar's rays pass over)
        for scan, origin_world in (
            (obs.scan_world, obs.scan_origin_world),
            (obs.ground_scan_world, obs.ground_scan_origin_world),
        ):
            if scan.shape[0] == 0:
                continue
            # a ray that climbs above the sensor passes over what stands just below its height
            # (a table top a few centimetres above a body-mounted lidar): it marks what it hits
            # but clears nothing; level and descending rays clear the cells they cross
            origin = np.asarray(origin_world, dtype=np.float64).reshape(-1)
            climbing = (
                scan[:, 2] > origin[2] + cfg.lidar_clear_rise_m
                if origin.shape[0] == 3
                else np.zeros(scan.shape[0], dtype=bool)
            )
            for rays, clear in ((scan[~climbing], True), (scan[climbing], False)):
                if rays.shape[0] > 0:
                    self.grid.update(
                        origin,
                        rays,
                        max_range_m=cfg.lidar_max_range_m,
                        obstacle_z_range_m=cfg.obstacle_z_band_m,
                        clear_along_rays=clear,
                    )
        if cfg.cloud_voxel_m > 0 and obs.cloud_world.shape[0] > 0:
            cloud = voxel_downsample(obs.cloud_world, cfg.cloud_voxel_m)
            held = self.anchor_of(self.held) if self.held is not None else None
            if held is not None:
                keep = ~held.aabb.contains(cloud)
                cloud = np.compress(keep, cloud, axis=0)
            if cloud.shape[0] > 0:
                # the wrist camera looks down over table tops: its rays mark obstacles and
                # the floor they end on, but clearing along them would erase the tables below
                self.grid.update(
                    obs.camera_pose.translation,
                    cloud,
                    max_range_m=float(self.model.camera.max_range_m),
                    obstacle_z_range_m=cfg.obstacle_z_band_m,
                    clear_along_rays=False,
                )
        box = self.model.footprint_box
        if box is None:
            self.grid.mark_free_disc(pose.xy, self.model.footprint_radius_m)
        else:
            # the body is free; the rest of its bounding disc only where nothing was seen
            self.grid.mark_free_disc(pose.xy, self.model.footprint_radius_m, keep_obstacles=True)
            self.grid.mark_free_box(pose, box)

    def _update_voxels(self, obs: Observation) -> None:
        """Accumulate the depth cloud into the voxel map (tracked objects are left out)."""
        if obs.cloud_world.shape[0] == 0:
            return
        pts = obs.cloud_world
        for det in obs.detections:
            if det.points_world.shape[0]:
                lo = det.points_world.min(axis=0) - 0.01
                hi = det.points_world.max(axis=0) + 0.01
                pts = np.compress(~np.all((pts >= lo) & (pts <= hi), axis=1), pts, axis=0)
        self._voxels.insert(pts)

    def obstacles_near(self, center_world: FloatArray, radius_m: float) -> FloatArray:
        """Accumulated obstacle points ``(N, 3)`` within ``radius_m`` of ``center_world`` [m].

        The voxel map of every depth cloud seen so far (one point per 3 cm voxel), without the
        points of detected objects, so it also holds surfaces no longer in view.
        """
        if not len(self._voxels):
            return np.zeros((0, 3))
        pts = self._voxels.points()
        keep = np.linalg.norm(pts - np.asarray(center_world, float), axis=1) <= radius_m
        return np.asarray(pts[keep], dtype=np.float64)

    def _camera_yaw(self, obs: Observation) -> float:
        axis = obs.camera_pose.rotation[:, 2]
        return math.atan2(float(axis[1]), float(axis[0]))

    def _update_coverage(self, obs: Observation, pose: Pose2) -> None:
        c = self.coverage_cell_m
        r = self.coverage_range_m
        k = math.ceil(r / c)
        i0, j0 = math.floor(pose.x / c), math.floor(pose.y / c)
        ii, jj = np.meshgrid(np.arange(i0 - k, i0 + k + 1), np.arange(j0 - k, j0 + k + 1))
        centres = np.stack([(ii.ravel() + 0.5) * c, (jj.ravel() + 0.5) * c], axis=1)
        d = centres - pose.xy
        dist = np.linalg.norm(d, axis=1)
        bearing = np.arctan2(d[:, 1], d[:, 0]) - self._camera_yaw(obs)
        bearing = np.mod(bearing + np.pi, 2 * np.pi) - np.pi
        seen = (dist <= r) & ((np.abs(bearing) <= self.model.camera.hfov_rad / 2) | (dist <= c))
        for i, j in zip(ii.ravel()[seen], jj.ravel()[seen], strict=True):
            self.covered.add((int(i), int(j)))

    def _update_beliefs(self, obs: Observation, pose: Pose2) -> None:
        if not self.scene_graph.regions:
            return
        cam = self.model.camera
        yaw = self._camera_yaw(obs)
        reach = self.coverage_range_m
        half = cam.hfov_rad / 2
        polygon = np.array(
            [
                pose.xy,
                pose.xy + reach * np.array([math.cos(yaw - half), math.sin(yaw - half)]),
                pose.xy + reach * np.array([math.cos(yaw), math.sin(yaw)]),
                pose.xy + reach * np.array([math.cos(yaw + half), math.sin(yaw + half)]),
            ]
        )
        for obj in self.spec.objects:
            seen = [
                d.points_world.mean(axis=0)[:2] for d in obs.detections if d.label == obj.phrase
            ]
            self.scene_graph.observe(
                obj.phrase,
                viewed_polygon_xy=polygon,
                detections_xy=np.array(seen) if seen else None,
            )

    def seen_now(self, anchor: ObjectAnchor) -> bool:
        """Whether ``anchor`` was detected in the latest observation (not only remembered).

        Decided from the frame itself, not timestamps (which may not advance between frames):
        a detection with the anchor's label whose centroid is within 2 cm of the anchor's.
        """
        obs = self.observation
        if obs is None:
            return False
        for det in obs.detections:
            if det.label != anchor.label or det.points_world.shape[0] == 0:
                continue
            if float(np.linalg.norm(det.points_world.mean(axis=0) - anchor.centroid)) <= 0.02:
                return True
        return False

    def anchor_of(self, name: str, *, stable_only: bool = False) -> ObjectAnchor | None:
        """The anchor grounding PDDL object ``name`` in the latest A_t, if any.

        The held object is the anchor carried with the hand (:meth:`attach`), else the anchor of
        its label nearest the wrist-ROI points. Otherwise the
        current grounding is kept while it is seen in the latest frame or no other anchor of the
        label is; else the freshest, stablest anchor of the label closest to x̂_o takes over.
        """
        if self.anchors is None:
            return None
        label = self.phrase(name)
        candidates = self.anchors.with_label(label)
        # "both apples": an anchor grounding one task object cannot ground another of the phrase
        taken = {
            tid
            for other, tid in self.grounded.items()
            if other != name and self.phrase(other) == label
        }
        if taken:
            candidates = [a for a in candidates if a.id not in taken]
        if stable_only:
            candidates = [a for a in candidates if a.stable]
        if not candidates:
            return None
        if name == self.held and self._carry is not None:
            carried = next((a for a in candidates if a.id == self._carry[0]), None)
            if carried is not None:
                return carried
        roi = self.anchors.robot.wrist_roi_points
        if name == self.held and roi.shape[0] > 0:
            centre = roi.mean(axis=0)
            fresh = [a for a in candidates if self.seen_now(a)] or candidates
            return min(fresh, key=lambda a: float(np.linalg.norm(a.centroid - centre)))
        tid = self.grounded.get(name)
        current = next((a for a in candidates if a.id == tid), None)
        fresh_ids = {a.id for a in candidates if self.seen_now(a)}
        if current is not None and (current.id in fresh_ids or not fresh_ids):
            return current
        expected = self.expected.get(name)

        def key(a: ObjectAnchor) -> tuple[bool, bool, float, str]:
            gap = 0.0 if expected is None else float(np.linalg.norm(a.centroid - expected))
            return (
                a.id not in fresh_ids,
                not a.stable,
                gap if expected is not None else -a.confidence,
                a.id,
            )

        return min(candidates, key=key)

    def groundings(self) -> list[Grounding]:
        """Ground every task object on its anchor (or ``None`` while it has none)."""
        out = []
        for obj in self.spec.objects:
            anchor = self.anchor_of(obj.name)
            if anchor is not None:
                self.grounded[obj.name] = anchor.id
                if obj.kind == "container" and anchor.stable and obj.name not in self.expected:
                    # x̂ of a container anchored without obj_find: what SCENE_CHANGED compares to
                    self.expected[obj.name] = np.asarray(anchor.centroid, dtype=np.float64).copy()
            out.append(Grounding(obj.name, obj.kind, None if anchor is None else anchor.id))
        return out

    def evaluate(self) -> SymbolicState:
        """S_t = G(A_t) on the latest snapshot (perceive first)."""
        if self.anchors is None:
            self.perceive()
        assert self.anchors is not None
        self.state = self.evaluator.evaluate(self.anchors, self.groundings())
        return self.state

    def refresh(self, frames: int = 1) -> SymbolicState:
        """Perceive ``frames`` times and evaluate."""
        for _ in range(max(1, frames)):
            self.perceive()
        return self.evaluate()

    def holds(self, predicate: str, *args: str) -> bool:
        """Whether the atom holds in the latest S_t."""
        return self.state is not None and self.state.holds(predicate, *args)

    def forget(self, name: str) -> None:
        """Drop what is known about ``name``: every track of its phrase, its grounding and x̂_o.

        Used by L2 recovery: the object must be re-found and re-anchored from fresh frames.
        """
        if self.held == name:
            self.held = None
        self.grounded.pop(name, None)
        label = self.phrase(name)
        for tid, anchor in list(self.tracker.anchors().items()):
            if anchor.label == label:
                self.tracker.remove(tid)
        self.expected.pop(name, None)

    def target_xyz(self, name: str) -> FloatArray | None:
        """The latest anchor centroid of ``name``, else x̂_o, else ``None``."""
        anchor = self.anchor_of(name)
        if anchor is not None:
            return np.asarray(anchor.centroid, dtype=np.float64)
        return self.expected.get(name)

    def arm_base(self) -> Pose3:
        """T_world_armbase at the latest base pose."""
        assert self.anchors is not None
        return self.anchors.robot.arm_base_pose

    def check_robot_arg(self, args: Sequence[str]) -> tuple[str, ...]:
        """Strip a leading ``robot`` argument (both action spellings are accepted)."""
        return tuple(a for a in args if a != ROBOT)


class PrimitiveStatus(enum.Enum):
    """How a primitive run ended."""

    SUCCEEDED = "succeeded"
    """The action's effect was confirmed by re-anchoring."""
    FAILED = "failed"
    """A failure was detected; see ``PrimitiveResult.failure``."""


@dataclass(frozen=True, slots=True)
class PrimitiveResult:
    """What one primitive run produced."""

    status: PrimitiveStatus
    """Succeeded or failed."""
    failure: Failure | None = None
    """The detected failure (``None`` on success)."""
    message: str = ""
    """Human-readable detail."""
    geometry: Mapping[str, Any] = field(default_factory=dict)
    """World-frame geometry for traces (goal and refined poses, grasp pose, drop position...)."""
    duration_s: float = 0.0
    """Host wall time of the run [s]."""

    def __post_init__(self) -> None:
        if not isinstance(self.status, PrimitiveStatus):
            raise AnchorValueError(f"PrimitiveResult.status {self.status!r} is not valid")
        if (self.status is PrimitiveStatus.FAILED) != (self.failure is not None):
            raise AnchorValueError("a FAILED result needs a failure, a SUCCEEDED one none")
        object.__setattr__(self, "geometry", MappingProxyType(dict(self.geometry)))

    @property
    def ok(self) -> bool:
        """Whether the primitive succeeded."""
        return self.status is PrimitiveStatus.SUCCEEDED

    @classmethod
    def success(cls, message: str = "", **geometry: Any) -> PrimitiveResult:
        """A success."""
        return cls(PrimitiveStatus.SUCCEEDED, None, message, geometry)

    @classmethod
    def failed(cls, failure: Failure, **geometry: Any) -> PrimitiveResult:
        """A failure."""
        return cls(PrimitiveStatus.FAILED, failure, failure.message, geometry)


def move_arm_through(
    world: WorldModel,
    poses: Sequence[Pose3],
    deadline: Deadline,
    action: str,
    *,
    timeout_s: float,
    info: Mapping[str, Any],
    home_on_failure: bool,
) -> PrimitiveResult | None:
    """Move the TCP through ``poses`` (T_armbase_ee) in order, checking ``deadline`` before each.

    Returns:
        ``None`` when every motion succeeded, else the failed result (carrying ``info``) of the
        first motion that did not; with ``home_on_failure`` the arm is stowed first.
    """
    robot = world.robot
    for T in poses:
        deadline.check()
        result = robot.move_to(T, timeout_s=timeout_s)
        if not result.ok:
            if home_on_failure:
                robot.home(timeout_s=timeout_s)
            return PrimitiveResult.failed(
                motion_failure(result, action, arm=True, t=world.t_last), **info
            )
    return None


def arm_path_clear_of(
    world: WorldModel, name: str, poses: list[Pose3 | None], load: FloatArray | None = None
) -> bool:
    """``world.arm_path_clear`` against the cloud around the arm, ``name``'s points left out.

    ``load`` is a carried object's TCP-frame box (:attr:`WorldModel.held_box_tcp`). ``True``
    when the world model has no such check.
    """
    check = world.arm_path_clear
    if check is None:
        return True
    T_world_armbase = world.arm_base()
    cloud = world.obstacles_near(T_world_armbase.translation, 1.2)
    target = world.anchor_of(name)
    if target is not None and cloud.shape[0]:
        lo, hi = target.aabb.lo - 0.01, target.aabb.hi + 0.01
        cloud = cloud[~np.all((cloud >= lo) & (cloud <= hi), axis=1)]
    local = T_world_armbase.inverse().apply(cloud) if cloud.shape[0] else cloud
    return bool(check(poses, local, load))


class Primitive(abc.ABC):
    """The driver shared by the action primitives; subclasses implement :meth:`execute`.

    Args:
        config: Primitive settings.
    """

    name: ClassVar[str] = ""
    """The PDDL action this primitive implements."""
    arity: ClassVar[int] = 1
    """Number of PDDL object arguments (the robot is implicit)."""
    monitors_holding: ClassVar[bool] = False
    """Whether the driver checks that an item held at the start is still held at the end (a
    mid-motion slip while searching or aligning with the item in hand is then a ``SLIP``)."""

    def __init__(self, config: PrimitiveConfig | None = None) -> None:
        self.config = PrimitiveConfig() if config is None else config

    def run(self, world: WorldModel, args: Sequence[str], timeout_s: float) -> PrimitiveResult:
        """Run the primitive once with a wall-clock budget; never raises for adapter trouble.

        Raises:
            AnchorValueError: Wrong number of arguments or unknown object names (misuse).
        """
        objs = world.check_robot_arg(args)
        if len(objs) != self.arity:
            raise AnchorValueError(
                f"{self.name} takes {self.arity} object argument(s), got {list(args)}"
            )
        for name in objs:
            world.spec.object(name)
        action = "(" + " ".join((self.name, *objs)) + ")"
        start = time.monotonic()
        deadline = Deadline(timeout_s, action)
        held = world.held if self.monitors_holding else None
        try:
            result = self.execute(world, objs, deadline, action)
            if held is not None:
                result = self._check_still_held(world, held, action, result)
        except AnchorTimeoutError as exc:
            result = PrimitiveResult.failed(
                Failure(
                    FailureKind.TIMEOUT, action, {"timeout_s": timeout_s}, str(exc), world.t_last
                )
            )
        except AnchorError as exc:
            result = PrimitiveResult.failed(
                Failure(
                    FailureKind.ADAPTER_ERROR,
                    action,
                    {"error": type(exc).__name__},
                    str(exc),
                    world.t_last,
                )
            )
        return PrimitiveResult(
            result.status,
            result.failure,
            result.message,
            result.geometry,
            time.monotonic() - start,
        )

    @staticmethod
    def _check_still_held(
        world: WorldModel, item: str, action: str, result: PrimitiveResult
    ) -> PrimitiveResult:
        reading = world.robot.gripper()
        if world.evaluator.thresholds.loaded(reading):
            return result
        carried = world.anchor_of(item)
        if carried is not None:
            world.dropped = (item, np.asarray(carried.centroid, dtype=np.float64).copy())
        world.release()
        failure = Failure(
            FailureKind.SLIP,
            action,
            {"object": item, "width_m": reading.width_m, "current_a": reading.current_a},
            f"{item!r} slipped from the gripper during {action} (current "
            f"{reading.current_a:.2f} A, width {reading.width_m * 1000:.1f} mm)",
            world.t_last,
            escalate=True,
        )
        return PrimitiveResult.failed(failure, **dict(result.geometry))

    @abc.abstractmethod
    def execute(
        self, world: WorldModel, args: tuple[str, ...], deadline: Deadline, action: str
    ) -> PrimitiveResult:
        """The primitive's behaviour (the hook).

        Args:
            world: The world model (adapters behind it are guarded).
            args: The PDDL object arguments (robot stripped).
            deadline: Check it between long steps (``deadline.check()``).
            action: The action string for failures, e.g. ``"(grasp orange)"``.
        """
