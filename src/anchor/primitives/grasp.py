"""``grasp``: two-frame temporally consistent 6-DoF grasping (§III-D.3, Eq. 11).

Candidates are proposed on the target's segmented cloud in two consecutive frames (a second
frame in which the segmenter drops the target is followed by up to ``confirm_frames - 1`` more
before the segmentation counts as lost: ``UNSTABLE_SEGMENTATION``). Each current
candidate g^(t) is matched to its nearest previous candidate g^(t-1) by the pose distance
``|dt| / tol_t + dtheta / tol_r`` (dtheta the rotation angle between them, with the parallel
gripper's 180-degree symmetry about the approach axis); pairs beyond either tolerance are dropped.
The survivors are ranked by (Eq. 11)

    Score(g^(t), g^(t-1)) = F(g^(t)) * R(g^(t), g^(t-1)),

* F, a thresholded tilt penalty relative to the gravity-aligned approaches: with tilt the angle
  between the approach axis and gravity (top-down), F_down = 1 for tilt <= tilt_free and
  F_down = exp(-((tilt - tilt_free) / tilt_scale)^2) beyond (small deviations free, large ones
  sharply penalised); F_level is the same penalty on the angle to the horizontal plane (a level
  approach closing across the object's side walls), and F = max(F_down, side_grasp_weight *
  F_level), so top-down is preferred and oblique (e.g. 45-degree) approaches rank last; the roll
  is penalised alike, a closing axis more than ``roll_free_rad`` out of the horizontal plane
  (F, "roll-pitch-yaw relative to the gravity-aligned approach");
* R = C * s^(t), temporal consistency C = exp(-(dt/tol_t)^2 - (dtheta/tol_r)^2) times the
  proposer's raw confidence.

The best candidate whose grasp and pre-grasp poses pass the IK check, across whose closing axis
the target's points span (1st-99th percentile) less than the open stroke (minus ``fit_margin_m``; a tilted pinch of an
upright bottle spans part of its height), and whose hand keeps clear is executed (open, pre-grasp, grasp, close, lift, stow). The hand is modelled by boxes in the TCP
frame - the two fingers at the open stroke and the gripper housing behind them
(:func:`hand_boxes`) - swept along the final pre-grasp -> grasp motion: no more than
``max_obstacle_points`` obstacle points may fall in them and no corner may dip below the target's
support surface (:func:`hand_clear`). A grasp whose closing axis tilts towards the table, for
example, would drive the lower finger into it. Closing on nothing (width / current below the loaded-grasp thresholds)
is an ``EMPTY_GRASP``; losing the load while lifting a ``SLIP``; success requires ``holding`` to be
re-anchored (loaded gripper and the object in the wrist ROI). A grasp that closed on nothing is
remembered for the object (the TCP's offset from its anchor centroid and the approach axis,
:attr:`WorldModel.empty_grasps`); later attempts rank the candidates that repeat it
(:func:`repeats_empty_grasp`) behind every other one, so a retry tries another grasp first.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from anchor.geometry import FloatArray, Pose3, points_in_box
from anchor.predicates.state import ROBOT
from anchor.primitives.context import (
    Deadline,
    Primitive,
    PrimitiveConfig,
    PrimitiveResult,
    WorldModel,
    arm_path_clear_of,
    box_in_frame,
    move_arm_through,
    seat_on_pads_indexed,
)
from anchor.primitives.look import point_camera_at
from anchor.primitives.verify import VerifyConfig, disambiguate, rivals, scene_change
from anchor.recovery.failures import Failure, FailureKind
from anchor.types import GraspCandidates, GripperReading, MotionResult, MotionStatus
from anchor.world.anchors import ObjectAnchor

__all__ = [
    "Grasp",
    "GraspChoice",
    "GraspScores",
    "choose_executable",
    "execute_grasp",
    "failed_grasp_gap",
    "grasp_lever",
    "gripper_loaded",
    "gripper_path_clear",
    "hand_boxes",
    "hand_clear",
    "repeats_empty_grasp",
    "score_grasps",
    "span_across",
    "support_height",
    "tilt_penalty",
]

_FLIP = np.diag([1.0, -1.0, -1.0])
"""180 degrees about the approach axis: the same parallel-jaw grasp."""
_DOWN = np.array([0.0, 0.0, -1.0])


def tilt_penalty(
    approach_world: FloatArray,
    free_rad: float,
    scale_rad: float,
    side_weight: float = 0.0,
    closing_world: FloatArray | None = None,
    roll_free_rad: float = math.pi / 2,
) -> FloatArray:
    """F of Eq. (11) for approach axes ``(K, 3)``.

    1 within ``free_rad`` of straight down; with ``side_weight`` > 0, also ``side_weight`` within
    ``free_rad`` of the horizontal plane (F = max of the two penalties, module doc). With
    ``closing_world`` ``(K, 3)``, the roll is penalised too: a closing axis more than
    ``roll_free_rad`` out of the horizontal plane multiplies F by
    ``exp(-((elevation - roll_free) / scale)^2)`` (a tilted pinch of an upright object spans part
    of its height, and its lower finger heads for the support).
    """
    a = np.asarray(approach_world, dtype=np.float64).reshape(-1, 3)
    a = a / np.maximum(np.linalg.norm(a, axis=1, keepdims=True), 1e-12)
    tilt = np.arccos(np.clip(a @ _DOWN, -1.0, 1.0))
    excess = np.maximum(tilt - free_rad, 0.0)
    f = np.exp(-((excess / scale_rad) ** 2))
    if side_weight > 0.0:
        level = np.abs(np.arcsin(np.clip(a[:, 2], -1.0, 1.0)))
        f_level = np.exp(-((np.maximum(level - free_rad, 0.0) / scale_rad) ** 2))
        f = np.maximum(f, side_weight * f_level)
    if closing_world is not None:
        u = np.asarray(closing_world, dtype=np.float64).reshape(-1, 3)
        u = u / np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-12)
        roll = np.abs(np.arcsin(np.clip(u[:, 2], -1.0, 1.0)))
        f = f * np.exp(-((np.maximum(roll - roll_free_rad, 0.0) / scale_rad) ** 2))
    return np.asarray(f, dtype=np.float64)


def _rotation_angles(R_a: FloatArray, R_b: FloatArray) -> FloatArray:
    """Angles ``(K, M)`` between rotations ``(K, 3, 3)`` and ``(M, 3, 3)``, gripper-symmetric."""
    trace = np.einsum("kij,mij->km", R_a, R_b)
    trace_flip = np.einsum("kij,mij->km", R_a, R_b @ _FLIP)
    best = np.maximum(trace, trace_flip)
    return np.asarray(np.arccos(np.clip((best - 1.0) / 2.0, -1.0, 1.0)), dtype=np.float64)


@dataclass(frozen=True, slots=True, eq=False)
class GraspScores:
    """Eq. (11) for the current frame's candidates."""

    score: FloatArray
    """Score = F * R ``(K,)``; 0 for candidates without a consistent match."""
    tilt_factor: FloatArray
    """F ``(K,)``."""
    consistency: FloatArray
    """C ``(K,)`` (0 when unmatched)."""
    match: FloatArray
    """Index ``(K,)`` of the matched previous candidate, -1 when none (float array of ints)."""
    translation_m: FloatArray
    """Translation to the match ``(K,)`` [m] (inf when none)."""
    rotation_rad: FloatArray
    """Rotation angle to the match ``(K,)`` [rad] (inf when none)."""

    def order(self, min_score: float = 0.0) -> list[int]:
        """Candidate indices with score > ``min_score``, best first (ties by index)."""
        idx = np.flatnonzero(self.score > min_score)
        return [int(i) for i in idx[np.argsort(-self.score[idx], kind="stable")]]


def score_grasps(
    current: GraspCandidates, previous: GraspCandidates, config: PrimitiveConfig
) -> GraspScores:
    """Match ``current`` to ``previous`` candidates and score them by Eq. (11)."""
    k = len(current)
    if k == 0:
        z = np.zeros(0)
        return GraspScores(z, z, z, z, z, z)
    f = tilt_penalty(
        current.approach_axes,
        config.tilt_free_rad,
        config.tilt_scale_rad,
        config.side_grasp_weight,
        current.rotations[:, :, 1],
        config.roll_free_rad,
    )
    if len(previous) == 0:
        inf = np.full(k, np.inf)
        return GraspScores(np.zeros(k), f, np.zeros(k), np.full(k, -1.0), inf, inf)
    dt = np.linalg.norm(current.translations[:, None, :] - previous.translations[None], axis=2)
    dr = _rotation_angles(current.rotations, previous.rotations)
    tol_t, tol_r = config.match_translation_m, config.match_rotation_rad
    j = np.argmin(dt / tol_t + dr / tol_r, axis=1)
    rows = np.arange(k)
    t_m, r_m = dt[rows, j], dr[rows, j]
    ok = (t_m <= tol_t) & (r_m <= tol_r)
    c = np.where(ok, np.exp(-((t_m / tol_t) ** 2) - (r_m / tol_r) ** 2), 0.0)
    score = f * c * current.scores
    return GraspScores(
        score,
        f,
        c,
        np.where(ok, j, -1).astype(np.float64),
        np.where(ok, t_m, np.inf),
        np.where(ok, r_m, np.inf),
    )


def gripper_path_clear(
    T_world_grasp: Pose3,
    obstacles_world: FloatArray,
    radius_m: float,
    length_m: float,
    max_points: int,
) -> bool:
    """Whether the gripper body behind the TCP (a capsule along -approach) is free of obstacles.

    The capsule runs from 2 cm to ``2 cm + length_m`` behind the TCP along the approach axis
    (column 0 of the rotation), with radius ``radius_m``; at most ``max_points`` obstacle points
    may fall inside (sensor noise).
    """
    if obstacles_world.shape[0] == 0:
        return True
    a = T_world_grasp.rotation[:, 0]
    start = T_world_grasp.translation - 0.02 * a
    rel = obstacles_world - start
    along = rel @ (-a)
    # only points in the capsule's bounding box (grown by 1 um beyond the radius, far more than
    # any rounding) can lie within the radius of the segment: the distances of those alone, each
    # computed as for the whole cloud, give the same count
    end = start - length_m * a
    grow = max(radius_m, 0.0) + 1e-6
    lo, hi = np.minimum(start, end) - grow, np.maximum(start, end) + grow
    idx = np.flatnonzero(points_in_box(obstacles_world, lo, hi))
    if idx.shape[0] <= max_points:
        return True
    s = np.clip(along[idx], 0.0, length_m)
    nearest = start - np.outer(s, a)
    d = np.linalg.norm(obstacles_world[idx] - nearest, axis=1)
    return int(np.count_nonzero(d <= radius_m)) <= max_points


def hand_boxes(opening_m: float, config: PrimitiveConfig, sweep_m: float = 0.0) -> FloatArray:
    """The hand's boxes ``(3, 2, 3)`` (lo, hi corners) in the TCP frame [m].

    TCP frame: +x the approach, +y the closing axis, +z the binormal. Two fingers at
    ``opening_m`` (inner faces at +-opening/2) reaching ``finger_tip_m`` past the TCP, and the
    gripper housing ``palm_offset_m`` behind it. ``sweep_m`` stretches every box back along -x:
    the volume swept by a straight approach from ``sweep_m`` behind the pose (the pre-grasp).
    """
    c = config
    tip = c.finger_tip_m
    half_w = 0.5 * opening_m
    half_h = 0.5 * c.finger_height_m
    px, py, pz = c.palm_size_m
    boxes = np.array(
        [
            [
                [tip - c.finger_length_m, half_w, -half_h],
                [tip, half_w + c.finger_thickness_m, half_h],
            ],
            [
                [tip - c.finger_length_m, -half_w - c.finger_thickness_m, -half_h],
                [tip, -half_w, half_h],
            ],
            [[-c.palm_offset_m - px, -0.5 * py, -0.5 * pz], [-c.palm_offset_m, 0.5 * py, 0.5 * pz]],
        ]
    )
    boxes[:, 0, 0] -= sweep_m
    return boxes


def support_height(target_points_world: FloatArray, obstacles_world: FloatArray) -> float:
    """Height [m] of the surface a target rests on, world frame.

    The median height of the obstacle points around the target's footprint (within its
    horizontal radius + 8 cm) that lie between 5 cm below and 2 cm above its lowest point - the
    table top seen around the object; the target's lowest point when there are fewer than 3.
    """
    pts = np.asarray(target_points_world, dtype=np.float64).reshape(-1, 3)
    low = float(pts[:, 2].min())
    obs = np.asarray(obstacles_world, dtype=np.float64).reshape(-1, 3)
    if obs.shape[0] == 0:
        return low
    centre = pts[:, :2].mean(axis=0)
    radius = float(np.max(np.linalg.norm(pts[:, :2] - centre, axis=1))) + 0.08
    near = np.linalg.norm(obs[:, :2] - centre, axis=1) <= radius
    band = near & (obs[:, 2] >= low - 0.05) & (obs[:, 2] <= low + 0.02)
    if int(np.count_nonzero(band)) < 3:
        return low
    return float(np.median(obs[band, 2]))


def hand_clear(
    T_world_grasp: Pose3,
    opening_m: float,
    obstacles_world: FloatArray,
    support_z: float,
    config: PrimitiveConfig,
) -> bool:
    """Whether the hand's final approach to ``T_world_grasp`` keeps clear of the scene.

    The hand boxes (:func:`hand_boxes`, swept over ``pregrasp_offset_m``) grown by
    ``hand_clearance_m`` may hold at most ``max_obstacle_points`` obstacle points, and all their
    corners must stay ``support_clearance_m`` above ``support_z`` [m] (world frame).
    """
    boxes = hand_boxes(opening_m, config, config.pregrasp_offset_m)
    lo, hi = boxes[:, 0], boxes[:, 1]
    bits = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)
    corners = (lo[:, None, :] + bits[None] * (hi - lo)[:, None, :]).reshape(-1, 3)
    corners_world = T_world_grasp.apply(corners)
    if float(corners_world[:, 2].min()) < support_z + config.support_clearance_m:
        return False
    obs = np.asarray(obstacles_world, dtype=np.float64).reshape(-1, 3)
    if obs.shape[0] == 0:
        return True
    local = (obs - T_world_grasp.translation) @ T_world_grasp.rotation
    g = config.hand_clearance_m
    lo_g, hi_g = lo - g, hi + g
    # a point inside a grown box is inside their union's bounding box: test that per column
    # over all points, then the boxes on the few points left (the same comparisons, so the same
    # count as testing every point against every box)
    pts = local[points_in_box(local, lo_g.min(axis=0), hi_g.max(axis=0))]
    if pts.shape[0] <= config.max_obstacle_points:
        return True
    inside = np.any(
        np.all((pts[:, None, :] >= lo_g[None]) & (pts[:, None, :] <= hi_g[None]), axis=2),
        axis=1,
    )
    return int(np.count_nonzero(inside)) <= config.max_obstacle_points


def span_across(points_world: FloatArray, closing_world: FloatArray) -> float:
    """Extent [m] of an object's points across a closing axis, for the fingers to clear.

    The larger of the points' own span along the axis and the span of an upright prism around
    them: ``|u_xy| * w + |u_z| * h``, with ``w`` the horizontal span along the axis's horizontal
    part and ``h`` the vertical span (spans are 1st-99th percentiles). A partial view of an upright
    can or bottle hides part of what a tilted pinch must span; the prism bound does not.
    """
    pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
    u = np.asarray(closing_world, dtype=np.float64)
    u = u / max(float(np.linalg.norm(u)), 1e-12)

    along = percentile_span(pts @ u)
    horizontal = float(np.hypot(u[0], u[1]))
    w = percentile_span(pts[:, :2] @ (u[:2] / horizontal)) if horizontal > 1e-9 else 0.0
    return max(along, horizontal * w + abs(float(u[2])) * percentile_span(pts[:, 2]))


def percentile_span(values: FloatArray) -> float:
    """``hi - lo`` of ``lo, hi = np.percentile(values, [1.0, 99.0])`` for 1-D ``values``.

    numpy's own steps for its default (linear) method, without its per-call set-up: the same
    virtual indices, the same partition (a copy partitioned at the same sorted indices), the same
    interpolation formula and the same NaN rule, so the same bits.
    """
    n = values.shape[0]
    if n == 0:  # numpy's error
        lo, hi = np.percentile(values, [1.0, 99.0])
        return float(hi - lo)
    picks: list[tuple[float, int, int]] = []
    for q in (0.01, 0.99):  # np.true_divide([1.0, 99.0], 100)
        virtual = (n - 1) * q
        if virtual >= n - 1:
            prev = nxt = -1
        else:
            prev = math.floor(virtual)
            nxt = prev + 1
        picks.append((virtual, prev, nxt))
    arr = np.array(values, dtype=np.float64)
    arr.partition(sorted({0, -1, *(i for _, a, b in picks for i in (a, b))}))
    if math.isnan(arr[-1]):
        return math.nan
    ends: list[float] = []
    for virtual, prev, nxt in picks:
        a, b = float(arr[prev]), float(arr[nxt])
        t = virtual - prev
        diff = b - a
        ends.append(b - diff * (1 - t) if t >= 0.5 else a + diff * t)
    return ends[1] - ends[0]


def grasp_lever(
    candidates: GraspCandidates, points_world: FloatArray, config: PrimitiveConfig
) -> FloatArray:
    """Distance ``(K,)`` [m] from the target's centroid to each candidate's closing line.

    The closing line runs through the middle of the pads (``finger_length_m / 2 -
    finger_tip_m`` behind the TCP) along the closing axis: the axis the object can pivot about
    in a two-finger grip, resisted only by the pads' twisting friction. Gravity acts on the
    object's centre of mass at this lever arm (the visible points' centroid stands in for it):
    a top grasp of an upright bottle holds it 7 cm from its centre, and tilting the hand while
    stowing twists it out of the grip.
    """
    k = len(candidates)
    pts = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
    if k == 0 or pts.shape[0] == 0:
        return np.zeros(k)
    c = pts.mean(axis=0)
    R = np.asarray(candidates.rotations, dtype=np.float64)
    a, u = R[:, :, 0], R[:, :, 1]
    mid_pad = 0.5 * config.finger_length_m - config.finger_tip_m
    d = c[None] - (np.asarray(candidates.translations, dtype=np.float64) - mid_pad * a)
    along = np.einsum("ki,ki->k", d, u)
    return np.asarray(np.linalg.norm(d - along[:, None] * u, axis=1), dtype=np.float64)


def _failed_offset_distances(
    candidates: GraspCandidates,
    centroid_world: FloatArray,
    failed: Sequence[tuple[FloatArray, FloatArray]],
) -> FloatArray:
    """Distances ``(K, F)`` [m] from each candidate's TCP offset to each failed grasp's.

    Offsets are from ``centroid_world``, world frame (as :attr:`WorldModel.empty_grasps` keeps
    them).
    """
    offsets = candidates.translations - np.asarray(centroid_world, dtype=np.float64)[None]
    out = np.empty((len(candidates), len(failed)))
    for j, (off, _a) in enumerate(failed):
        out[:, j] = np.linalg.norm(offsets - np.asarray(off)[None], axis=1)
    return out


def failed_grasp_gap(
    candidates: GraspCandidates,
    centroid_world: FloatArray,
    failed: Sequence[tuple[FloatArray, FloatArray]],
) -> FloatArray:
    """Distance ``(K,)`` [m] from each candidate's TCP offset to the nearest failed grasp's.

    Offsets are from ``centroid_world`` (see :func:`repeats_empty_grasp`); ``inf`` without
    failed grasps.
    """
    if len(candidates) == 0 or not failed:
        return np.full(len(candidates), np.inf)
    return np.asarray(_failed_offset_distances(candidates, centroid_world, failed).min(axis=1))


def repeats_empty_grasp(
    candidates: GraspCandidates,
    centroid_world: FloatArray,
    failed: Sequence[tuple[FloatArray, FloatArray]],
    config: PrimitiveConfig,
) -> NDArray[np.bool_]:
    """Which candidates ``(K,)`` repeat a grasp that closed on nothing.

    ``failed`` holds ``(offset, approach)`` of such grasps: the TCP's offset from the target's
    anchor centroid and its approach axis, world frame. A candidate repeats one when its offset
    from ``centroid_world`` is within ``match_translation_m`` of it and its approach within
    ``match_rotation_rad`` (the two-frame match's tolerances: the same grasp). The roll about the
    approach is not compared: fingers that closed to nothing at that depth along that approach
    had nothing between them, and turning them about the approach axis does not change that for
    an object centred on it.
    """
    k = len(candidates)
    out = np.zeros(k, dtype=bool)
    if k == 0 or not failed:
        return out
    dist = _failed_offset_distances(candidates, centroid_world, failed)
    approach = candidates.rotations[:, :, 0]
    for j, (_off, a) in enumerate(failed):
        close = dist[:, j] <= config.match_translation_m
        cos = np.clip(approach @ np.asarray(a, dtype=np.float64), -1.0, 1.0)
        out |= close & (np.arccos(cos) <= config.match_rotation_rad)
    return out


def _offset(T: Pose3, along_approach_m: float) -> Pose3:
    """``T`` moved by ``along_approach_m`` along its own approach (+x) axis."""
    return Pose3(T.rotation, T.translation + along_approach_m * T.rotation[:, 0])


def gripper_loaded(world: WorldModel, reading: GripperReading) -> bool:
    """Whether a gripper reading shows a held object (current and width above the thresholds)."""
    return world.evaluator.thresholds.loaded(reading)


@dataclass(frozen=True, slots=True)
class GraspChoice:
    """The first executable candidate of a ranking, and why the ones before it were skipped."""

    index: int | None
    """Candidate index, ``None`` when none is executable."""
    T_grasp: Pose3 | None
    """Grasp TCP pose, arm-base frame (the proposed frame or its pi roll) [m]."""
    T_pre: Pose3 | None
    """Pre-grasp pose ``pregrasp_offset_m`` back along the approach, arm-base frame [m]."""
    blocked: int = 0
    """Candidates whose gripper body, hand or arm would hit obstacle points."""
    hand_blocked: int = 0
    """Of those, the ones stopped by the finger / housing boxes (:func:`hand_clear`)."""
    too_wide: int = 0
    """Candidates across whose closing axis the object spans more than the open stroke."""
    support_z: float = float("nan")
    """Height of the target's support surface used by the hand check [m]."""
    load_blocked: int = 0
    """Executable candidates skipped because lifting and stowing the object in the hand would
    swing it into the robot's body (taken only when no candidate avoids that)."""

    def counts(self) -> dict[str, object]:
        """The skip counts and the support height, for a primitive's trace."""
        return {
            "blocked_by_load": self.load_blocked,
            "blocked_by_obstacles": self.blocked,
            "blocked_by_hand": self.hand_blocked,
            "too_wide": self.too_wide,
            "support_z": self.support_z,
        }


def choose_executable(
    world: WorldModel,
    target: ObjectAnchor,
    candidates: GraspCandidates,
    order: Sequence[int],
    ik_check: Callable[[Pose3], bool],
    config: PrimitiveConfig,
    *,
    arm_clear: Callable[[Pose3, FloatArray], bool] | None = None,
    T_world_armbase: Pose3 | None = None,
) -> GraspChoice:
    """The first candidate in ``order`` the hand can execute on ``target``.

    A candidate is executable when the gripper body behind the TCP keeps clear
    (:func:`gripper_path_clear`), the object fits the open stroke across the closing axis
    (:func:`span_across`), the fingers and housing keep clear on the final approach
    (:func:`hand_clear`), the grasp and pre-grasp poses pass ``ik_check`` (as proposed or rolled
    by pi about the approach axis: a parallel jaw is symmetric, and the X5's joint6 spans only
    +-1.57 rad), and, with ``arm_clear``, the arm reaching both keeps clear. These are the
    checks a grasp detector such as AnyGrasp makes against the scene cloud plus the arm's own
    kinematics; the ranking (``order``) is the caller's policy. ``T_world_armbase`` asks the
    question for another arm-base pose than the current one (a base pose not yet driven to).
    """
    if T_world_armbase is None:
        T_world_armbase = world.arm_base()
    T_armbase_world = T_world_armbase.inverse()
    cloud = world.obstacles_near(T_world_armbase.translation, 1.2)
    if world.observation is not None and world.observation.cloud_world.shape[0] > 0:
        cloud = np.concatenate([cloud, world.observation.cloud_world])
    lo = target.aabb.lo - 0.01
    hi = target.aabb.hi + 0.01
    obstacles = cloud[~np.all((cloud >= lo) & (cloud <= hi), axis=1)]
    obstacles_armbase = T_armbase_world.apply(obstacles) if obstacles.shape[0] else obstacles
    support_z = support_height(target.points_world, obstacles)
    opening = float(world.model.gripper_max_width_m)
    blocked = hand_blocked = too_wide = load_blocked = 0
    fallback: GraspChoice | None = None

    def hand_verdict(k: int) -> str:
        pose = candidates.pose(k)
        if not gripper_path_clear(
            pose,
            obstacles,
            config.gripper_clearance_m,
            config.gripper_length_m,
            config.max_obstacle_points,
        ):
            return "blocked"
        span = span_across(target.points_world, candidates.rotations[k][:, 1])
        if span + config.fit_margin_m > opening:
            return "too_wide"
        if not hand_clear(pose, opening, obstacles, support_z, config):
            return "hand_blocked"
        return ""

    def arm_poses(k: int) -> list[tuple[Pose3, Pose3]]:
        out = []
        for R in (candidates.rotations[k], candidates.rotations[k] @ _FLIP):
            T_grasp = T_armbase_world @ Pose3(R, candidates.translations[k])
            out.append((T_grasp, _offset(T_grasp, -config.pregrasp_offset_m)))
        return out

    # Candidates go in ranked chunks (8, 16, 32, 64): the hand's checks for a chunk first, so a
    # batching IK check (one with ``expect``) can solve the survivors' poses together.
    expect = getattr(ik_check, "expect", None)
    ranked = list(order)
    chunk, done = 8, 0
    while done < len(ranked):
        part = ranked[done : done + chunk]
        done += len(part)
        chunk = min(2 * chunk, 64)
        verdicts = {k: hand_verdict(k) for k in part}
        poses = {k: arm_poses(k) for k in part if not verdicts[k]}
        if expect is not None:
            expect([T for k in part if k in poses for pair in poses[k] for T in pair])
        for k in part:
            verdict = verdicts[k]
            if verdict == "too_wide":
                too_wide += 1
                continue
            if verdict:
                blocked += 1
                hand_blocked += verdict == "hand_blocked"
                continue
            feasible = None
            for T_grasp, T_pre in poses[k]:
                if ik_check(T_grasp) and ik_check(T_pre):
                    feasible = (T_grasp, T_pre)
                    break
            if feasible is None:
                continue
            T_grasp, T_pre = feasible
            if arm_clear is not None and not (
                arm_clear(T_grasp, obstacles_armbase) and arm_clear(T_pre, obstacles_armbase)
            ):
                blocked += 1
                continue
            # the motions there, from the stowed arm: clear all along, not only at the goal
            path_clear = world.arm_path_clear
            if path_clear is not None and not path_clear([None, T_pre, T_grasp], obstacles_armbase):
                blocked += 1
                continue
            choice = GraspChoice(
                int(k), T_grasp, T_pre, blocked, hand_blocked, too_wide, support_z, load_blocked
            )
            # lifting and stowing with the object in the hand must not swing it into the body
            if path_clear is not None:
                T_lift = Pose3(
                    T_grasp.rotation, T_grasp.translation + np.array([0.0, 0.0, config.lift_m])
                )
                load = box_in_frame(target.aabb.lo, target.aabb.hi, T_world_armbase @ T_grasp)
                if not path_clear([T_grasp, T_lift, None], np.zeros((0, 3)), load):
                    load_blocked += 1
                    fallback = fallback if fallback is not None else choice
                    continue
            return dataclasses.replace(choice, load_blocked=load_blocked)
    if fallback is not None:
        return dataclasses.replace(fallback, load_blocked=load_blocked)
    return GraspChoice(None, None, None, blocked, hand_blocked, too_wide, support_z, load_blocked)


def execute_grasp(
    world: WorldModel,
    name: str,
    T_grasp: Pose3,
    T_pre: Pose3,
    ik_check: Callable[[Pose3], bool],
    config: PrimitiveConfig,
    deadline: Deadline,
    action: str,
    info: dict[str, object],
) -> PrimitiveResult | None:
    """Open, approach (from above the pre-grasp when the arm can), close, lift and stow.

    Returns ``None`` when the gripper is still loaded after stowing (the caller decides what
    confirms the grasp), else the failure: a motion failure, ``EMPTY_GRASP`` (closed on nothing:
    the hand opens, backs off and stows) or ``SLIP`` (the load lost while lifting). Once closed
    on something, ``name``'s anchor is carried with the hand (:meth:`WorldModel.attach`).
    """
    robot = world.robot
    robot.open_gripper()
    T_above = Pose3(T_pre.rotation, T_pre.translation + np.array([0.0, 0.0, config.lift_m]))
    approach = [T_pre, T_grasp]
    if ik_check(T_above) and arm_path_clear_of(world, name, [None, T_above, T_pre, T_grasp]):
        approach.insert(0, T_above)
    arm_failure = move_arm_through(
        world,
        approach,
        deadline,
        action,
        timeout_s=config.arm_timeout_s,
        info=info,
        home_on_failure=True,
    )
    if arm_failure is not None:
        return arm_failure
    reading = robot.close_gripper()
    if not gripper_loaded(world, reading):
        robot.open_gripper()
        robot.move_to(T_pre, timeout_s=config.arm_timeout_s)
        robot.home(timeout_s=config.arm_timeout_s)
        return PrimitiveResult.failed(
            Failure(
                FailureKind.EMPTY_GRASP,
                action,
                {"width_m": reading.width_m, "current_a": reading.current_a},
                f"gripper closed on nothing (width {reading.width_m * 1000:.1f} mm, "
                f"current {reading.current_a:.2f} A)",
                world.t_last,
            ),
            **info,
        )
    # the closed hand now carries the object: its anchor follows the wrist from this frame on
    world.perceive()
    world.attach(name)
    load = world.attach_box(name, world.arm_base() @ T_grasp)
    lift = Pose3(T_grasp.rotation, T_grasp.translation + np.array([0.0, 0.0, config.lift_m]))
    if arm_path_clear_of(world, name, [T_grasp, lift, None], load):
        result = robot.move_to(lift, timeout_s=config.arm_timeout_s)
    else:  # stow straight back along the approach's configurations
        result = MotionResult(MotionStatus.ABORTED, "lift path not clear of the cloud")
    if not result.ok:
        # the straight lift is only a clearance move: stowing lifts the item too, and the load
        # check below decides whether it is still held (failing here would leave an item in the
        # hand that the plan believes is on the table)
        info["lift"] = f"{result.status.value}: {result.message}"
    robot.home(timeout_s=config.arm_timeout_s)
    reading = robot.gripper()
    if not gripper_loaded(world, reading):
        world.detach()
        return PrimitiveResult.failed(
            Failure(
                FailureKind.SLIP,
                action,
                {"width_m": reading.width_m, "current_a": reading.current_a},
                "gripper current dropped while lifting: the object slipped",
                world.t_last,
            ),
            **info,
        )
    return None


class Grasp(Primitive):
    """Two-frame consistent grasp selection (Eq. 11), IK check, execution, ``holding`` check.

    Args:
        config: Primitive settings.
        ik_check: ``f(T_armbase_ee) -> bool``, whether a TCP pose is kinematically feasible.
        arm_clear: ``f(T_armbase_ee, obstacles_armbase (N, 3)) -> bool``, whether the arm reaching
            the pose keeps clear of the obstacle points (``None``: not checked).
    """

    name = "grasp"
    arity = 1

    def __init__(
        self,
        config: PrimitiveConfig | None = None,
        ik_check: Callable[[Pose3], bool] | None = None,
        *,
        arm_clear: Callable[[Pose3, FloatArray], bool] | None = None,
    ) -> None:
        super().__init__(config)
        self.ik_check = ik_check if ik_check is not None else (lambda T: True)
        self.arm_clear = arm_clear
        self.verify = VerifyConfig()
        """Thresholds of the scene-change and look-alike checks."""
        self._ambiguous: set[str] = set()
        """Objects whose last grasp stopped at AMBIGUOUS_TARGET (disambiguated on the retry)."""

    def execute(
        self, world: WorldModel, args: tuple[str, ...], deadline: Deadline, action: str
    ) -> PrimitiveResult:
        """Select, check and execute a grasp of ``args[0]``; success only with ``holding``."""
        (name,) = args
        cfg = self.config
        if world.held == name:
            world.release()
        world.perceive()
        anchor = world.anchor_of(name)
        look = ""
        if anchor is not None and not world.seen_now(anchor):
            # the aligned chassis may leave the target outside the stowed wrist camera's view:
            # aim the camera at its anchor before concluding that it is not there
            look = point_camera_at(world, anchor.centroid, self.ik_check)
            world.perceive()
            anchor = world.anchor_of(name)
        t = world.t_last
        if anchor is None or not world.seen_now(anchor):
            change = scene_change(world, name, self.verify, container=False)
            if change is not None:  # looked at x̂ and the region's belief collapsed: gone
                return PrimitiveResult.failed(
                    Failure(
                        FailureKind.SCENE_CHANGED,
                        action,
                        {"object": name, **change.to_dict()},
                        f"{name!r} is gone from {change.region or 'its anchor'} (belief "
                        f"{change.belief:.2f})",
                        t,
                        escalate=True,
                    )
                )
            return PrimitiveResult.failed(
                Failure(
                    FailureKind.TARGET_NOT_DETECTED,
                    action,
                    {"anchor": None if anchor is None else anchor.id, "look": look},
                    f"{name!r} not detected at its expected anchor",
                    t,
                )
            )
        expected = world.expected.get(name)
        if expected is not None:
            moved = float(np.linalg.norm(anchor.centroid - expected))
            if moved > cfg.displaced_m:
                return PrimitiveResult.failed(
                    Failure(
                        FailureKind.TARGET_DISPLACED,
                        action,
                        {"moved_m": moved, "threshold_m": cfg.displaced_m},
                        f"{name!r} moved {moved:.2f} m from its expected anchor",
                        t,
                        escalate=True,
                    ),
                    target_xyz=anchor.centroid.tolist(),
                )
        if name in self._ambiguous:  # L1 after AMBIGUOUS_TARGET: a closer look, more frames
            self._ambiguous.discard(name)
            winner, hits = disambiguate(world, name, anchor, self.verify, deadline, self.ik_check)
            if winner is None:
                return PrimitiveResult.failed(
                    Failure(
                        FailureKind.AMBIGUOUS_TARGET,
                        action,
                        {"object": name, "hits": hits, "frames": self.verify.frames},
                        f"{name!r} is still ambiguous after {self.verify.frames} frames: {hits}",
                        world.t_last,
                        escalate=True,
                    )
                )
            anchor = winner
        else:
            close = rivals(world, name, anchor, self.verify)
            if close:
                self._ambiguous.add(name)
                return PrimitiveResult.failed(
                    Failure(
                        FailureKind.AMBIGUOUS_TARGET,
                        action,
                        {
                            "target": anchor.id,
                            "confidence": anchor.confidence,
                            "rivals": {a.id: a.confidence for a in close},
                        },
                        f"{len(close) + 1} tracks answer {world.phrase(name)!r} with close "
                        "confidence",
                        t,
                    )
                )
        # Eq. (11) ranks the candidates as proposed; they are seated on the pads afterwards
        first = world.propose(anchor.points_world, seat=False)
        # the second frame: one in which the segmenter drops the target (a single-frame miss)
        # is followed by up to confirm_frames - 1 more before the segmentation counts as lost
        for _ in range(max(1, cfg.confirm_frames)):
            deadline.check()
            world.perceive()
            anchor2 = world.anchor_of(name)
            if anchor2 is not None and world.seen_now(anchor2):
                break
        if anchor2 is None or not world.seen_now(anchor2):
            return PrimitiveResult.failed(
                Failure(
                    FailureKind.UNSTABLE_SEGMENTATION,
                    action,
                    {},
                    f"{name!r} lost between the two grasp frames",
                    world.t_last,
                )
            )
        proposed = world.propose(anchor2.points_world, seat=False)
        scores = score_grasps(proposed, first, cfg)
        # each ranked candidate seated first, then as proposed (seat_on_pads_indexed)
        second, origin = seat_on_pads_indexed(proposed, cfg)
        rows: list[list[int]] = [[] for _ in range(len(proposed))]
        for j, k in enumerate(origin):
            rows[int(k)].append(j)
        order = [j for k in scores.order(cfg.min_score) for j in rows[k]]
        info: dict[str, object] = {
            "target_xyz": anchor2.centroid.tolist(),
            "candidates": [len(first), len(proposed)],
            "consistent": int(np.count_nonzero(scores.consistency > 0)),
        }
        if not order:
            return PrimitiveResult.failed(
                Failure(
                    FailureKind.NO_GRASP_CANDIDATE,
                    action,
                    info,
                    f"no temporally consistent grasp on {name!r}",
                    world.t_last,
                ),
                **info,
            )
        # a grasp holding the object far from its centre (by one end) goes behind the others:
        # the grip can twist it out while the hand turns (not forbidden: it may be the only one)
        if math.isfinite(cfg.max_grasp_lever_m):
            long = grasp_lever(second, anchor2.points_world, cfg) > cfg.max_grasp_lever_m
            info["long_lever"] = int(np.count_nonzero(long[order]))
            order = [k for k in order if not long[k]] + [k for k in order if long[k]]
        # a grasp that closed on nothing here before goes behind every other candidate: a
        # retry tries something else first (not forbidden: a miss can be bad luck)
        failed = world.empty_grasps.get(name, [])
        if failed:
            repeat = repeats_empty_grasp(second, anchor2.centroid, failed, cfg)
            info["repeats_empty_grasp"] = int(np.count_nonzero(repeat[order]))
            # among the repeats, the one farthest from every failed pose first: a seated grasp
            # that hit the scene is followed by its proposed pose, not by itself again
            gap = failed_grasp_gap(second, anchor2.centroid, failed)
            again = sorted((k for k in order if repeat[k]), key=lambda k: -gap[k])
            order = [k for k in order if not repeat[k]] + again
        choice = choose_executable(
            world, anchor2, second, order, self.ik_check, cfg, arm_clear=self.arm_clear
        )
        info.update(choice.counts())
        if choice.index is None or choice.T_grasp is None or choice.T_pre is None:
            return PrimitiveResult.failed(
                Failure(
                    FailureKind.IK_INFEASIBLE,
                    action,
                    {
                        "tried": len(order),
                        "blocked_by_obstacles": choice.blocked,
                        "too_wide": choice.too_wide,
                    },
                    f"none of {len(order)} ranked grasps on {name!r} is collision-free and "
                    "passes the IK check",
                    world.t_last,
                ),
                **info,
            )
        k = choice.index
        world_grasp = world.arm_base() @ choice.T_grasp
        info.update(
            grasp_position=world_grasp.translation.tolist(),
            grasp_rotation=world_grasp.rotation.tolist(),
            grasp_score=float(scores.score[origin[k]]),
            grasp_tilt_factor=float(scores.tilt_factor[origin[k]]),
            grasp_seated=bool(k + 1 < len(origin) and origin[k + 1] == origin[k]),
        )
        outcome = execute_grasp(
            world, name, choice.T_grasp, choice.T_pre, self.ik_check, cfg, deadline, action, info
        )
        if outcome is not None:
            # a grasp that closed on nothing, or whose approach touched the scene, is ranked
            # after the others next time: the retry tries another approach
            if outcome.failure is not None and outcome.failure.kind in (
                FailureKind.EMPTY_GRASP,
                FailureKind.COLLISION,
            ):
                world.empty_grasps.setdefault(name, []).append(
                    (world_grasp.translation - anchor2.centroid, world_grasp.rotation[:, 0].copy())
                )
            return outcome
        world.held = name
        state = world.refresh(1)
        if state.holds("holding", ROBOT, name):
            return PrimitiveResult.success(f"holding {name} confirmed", **info)
        evidence = state.why("holding", ROBOT, name)
        note = evidence.note if evidence is not None else "no evidence"
        return PrimitiveResult.failed(
            Failure(
                FailureKind.SLIP,
                action,
                {"note": note},
                f"holding {name} not re-anchored: {note}",
                world.t_last,
            ),
            **info,
        )
