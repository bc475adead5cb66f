"""Multi-frame object tracking: detections -> object anchors with stable ids.

Each frame, detections are associated with the existing tracks of the same label in two stages:

1. Gated assignment (Hungarian, :func:`scipy.optimize.linear_sum_assignment`) on centroid
   distance; a pair is admissible when the centroids are within ``match_distance_m`` or the
   3-D boxes overlap with IoU >= ``min_iou``.
2. Re-identification: a track that should have been seen this frame (in view) but was not, and a
   leftover detection of the same label within ``reidentify_distance_m``, are the same object that
   jumped; the track keeps its id and is flagged ``displaced``.

Leftover detections start new tracks (ids ``"<label>#<n>"``, never reused).

Visibility: ``update`` takes an optional ``in_view`` predicate over world points (e.g.
:func:`frustum_visibility` of the camera). A track whose centroid is out of view was not looked at:
its stability window and miss counter are left untouched, so an object behind the robot keeps its
stability. A track in view but not detected records a miss; after ``max_missed_in_view``
consecutive in-view misses it expires. Without ``in_view`` every track counts as in view.
Tracks also expire when not seen for ``max_age_s``.

Stability: a track is stable when, in the last ``stability_m`` in-view frames, it was detected
with at least ``min_points`` points in at least ``stability_k`` of them.

Displacement: a track is flagged ``displaced`` for ``displaced_hold_s`` seconds after an
association moved its centroid by more than ``displacement_m``; slow motion (small steps per frame)
is followed without a flag.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from anchor.errors import AnchorValueError
from anchor.geometry import FloatArray, Pose3, as_points
from anchor.types import CameraSpec, Detection
from anchor.world.anchors import Anchors, ObjectAnchor, RobotAnchor

__all__ = ["ObjectTracker", "TrackerConfig", "build_anchors", "frustum_visibility"]

VisibilityFn = Callable[[FloatArray], NDArray[np.bool_]]
"""Maps world points ``(N, 3)`` to ``(N,)`` booleans: whether each is in view this frame."""


@dataclass(frozen=True, slots=True)
class TrackerConfig:
    """Association, stability and expiry settings of :class:`ObjectTracker`."""

    match_distance_m: float = 0.25
    """Centroid distance [m] under which a detection may continue a track."""
    min_iou: float = 0.05
    """3-D box IoU at or above which a detection may continue a track, in [0, 1]."""
    reidentify_distance_m: float = 3.0
    """Largest jump [m] of a missed in-view track that is re-identified (and flagged)."""
    displacement_m: float = 0.10
    """Centroid change [m] between two associations that flags the track as displaced."""
    displaced_hold_s: float = 2.0
    """How long [s] the displaced flag stays set after the jump."""
    stability_k: int = 3
    """Detections (with >= ``min_points``) needed in the window for a stable track."""
    stability_m: int = 5
    """Window length: the last m in-view frames."""
    min_points: int = 30
    """Minimum segmented points for a detection to count towards stability."""
    max_missed_in_view: int = 5
    """Consecutive in-view misses after which a track expires."""
    max_age_s: float = math.inf
    """Time [s] since the last detection after which a track expires regardless of view."""

    def __post_init__(self) -> None:
        for name in ("match_distance_m", "reidentify_distance_m", "displacement_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise AnchorValueError(f"TrackerConfig.{name} must be finite and >= 0, got {v}")
        if not 0.0 <= self.min_iou <= 1.0:
            raise AnchorValueError(f"TrackerConfig.min_iou must be in [0, 1], got {self.min_iou}")
        if not (self.displaced_hold_s >= 0.0 and self.max_age_s > 0.0):
            raise AnchorValueError(
                "TrackerConfig needs displaced_hold_s >= 0 and max_age_s > 0, got "
                f"{self.displaced_hold_s} and {self.max_age_s}"
            )
        if not 1 <= self.stability_k <= self.stability_m:
            raise AnchorValueError(
                f"TrackerConfig needs 1 <= stability_k <= stability_m, got k={self.stability_k}, "
                f"m={self.stability_m}"
            )
        if self.min_points < 1 or self.max_missed_in_view < 1:
            raise AnchorValueError(
                "TrackerConfig needs min_points >= 1 and max_missed_in_view >= 1, got "
                f"{self.min_points} and {self.max_missed_in_view}"
            )


@dataclass(slots=True)
class _Track:
    id: str
    label: str
    confidence: float
    points: FloatArray
    centroid: FloatArray
    lo: FloatArray
    hi: FloatArray
    last_seen: float
    window: deque[bool]
    missed_in_view: int = 0
    last_jump_t: float = -math.inf
    anchor: ObjectAnchor | None = None
    """The anchor last built from this track (its points' geometry is reused while they last)."""


@dataclass(frozen=True, slots=True)
class _Assoc:
    track: int
    det: int
    jumped: bool


def frustum_visibility(camera_pose_world: Pose3, camera: CameraSpec) -> VisibilityFn:
    """An ``in_view`` predicate for a pinhole camera's frustum.

    Args:
        camera_pose_world: T_world_camera (optical axis +z, x right, y down).
        camera: Field of view [rad] and depth range [m].

    Returns:
        A function mapping world points ``(N, 3)`` to ``(N,)`` in-view booleans.
    """
    T_cam_world = camera_pose_world.inverse()
    tan_h = math.tan(0.5 * camera.hfov_rad)
    tan_v = math.tan(0.5 * camera.vfov_rad)

    def in_view(points_world: FloatArray) -> NDArray[np.bool_]:
        p = T_cam_world.apply(as_points(points_world, "points_world"))
        z = p[:, 2]
        return np.asarray(
            (z >= camera.min_range_m)
            & (z <= camera.max_range_m)
            & (np.abs(p[:, 0]) <= tan_h * z)
            & (np.abs(p[:, 1]) <= tan_v * z)
        )

    return in_view


def _iou3(lo_a: FloatArray, hi_a: FloatArray, lo_b: FloatArray, hi_b: FloatArray) -> FloatArray:
    """IoU ``(T, D)`` of boxes ``(T, 3)`` against ``(D, 3)``."""
    inter = np.clip(
        np.minimum(hi_a[:, None, :], hi_b[None, :, :]) - np.maximum(lo_a[:, None, :], lo_b[None]),
        0.0,
        None,
    ).prod(axis=2)
    vol_a = np.prod(hi_a - lo_a, axis=1)
    vol_b = np.prod(hi_b - lo_b, axis=1)
    union = vol_a[:, None] + vol_b[None, :] - inter
    with np.errstate(divide="ignore", invalid="ignore"):
        iou = np.where(union > 0.0, inter / union, 0.0)
    return np.asarray(iou, dtype=np.float64)


class ObjectTracker:
    """Associates detections across frames into :class:`ObjectAnchor` tracks.

    Args:
        config: Association, stability and expiry settings.
    """

    def __init__(self, config: TrackerConfig | None = None) -> None:
        self.config = config if config is not None else TrackerConfig()
        self._tracks: dict[str, _Track] = {}
        self._counters: dict[str, int] = {}
        self._t = -math.inf

    @property
    def t(self) -> float:
        """Time [s] of the latest update (``-inf`` before the first)."""
        return self._t

    def reset(self) -> None:
        """Forget every track (ids restart at 0)."""
        self._tracks.clear()
        self._counters.clear()
        self._t = -math.inf

    def remove(self, track_id: str) -> None:
        """Drop one track (e.g. an object confirmed gone); unknown ids are an error."""
        if track_id not in self._tracks:
            raise AnchorValueError(f"no track {track_id!r}; known: {sorted(self._tracks)}")
        del self._tracks[track_id]

    def carry(self, track_id: str, T_new_old: Pose3, t: float) -> None:
        """Move one track rigidly by ``T_new_old`` (world frame), e.g. an object held in the hand.

        A grasped object moves with the gripper, where the detector often cannot segment it
        (the fingers occlude it): its points follow the hand's motion so the ``holding`` rule
        can look for it in the wrist ROI. The track counts as seen at ``t`` [s] (it does not
        expire or collect misses) but its stability window is unchanged.

        Raises:
            AnchorValueError: Unknown ``track_id`` or non-finite ``t``.
        """
        tr = self._tracks.get(track_id)
        if tr is None:
            raise AnchorValueError(f"no track {track_id!r}; known: {sorted(self._tracks)}")
        if not math.isfinite(float(t)):
            raise AnchorValueError(f"carry time must be finite, got {t}")
        tr.points = T_new_old.apply(tr.points)
        tr.centroid = tr.points.mean(axis=0)
        tr.lo, tr.hi = tr.points.min(axis=0), tr.points.max(axis=0)
        tr.last_seen = max(tr.last_seen, float(t))
        tr.missed_in_view = 0

    def _new_id(self, label: str) -> str:
        n = self._counters.get(label, 0)
        self._counters[label] = n + 1
        return f"{label}#{n}"

    def _associate(
        self, tracks: list[_Track], dets: list[Detection], missed_ok: NDArray[np.bool_]
    ) -> list[_Assoc]:
        cfg = self.config
        if not tracks or not dets:
            return []
        t_c = np.stack([tr.centroid for tr in tracks])
        t_lo = np.stack([tr.lo for tr in tracks])
        t_hi = np.stack([tr.hi for tr in tracks])
        d_pts = [d.points_world for d in dets]
        d_c = np.stack([p.mean(axis=0) for p in d_pts])
        d_lo = np.stack([p.min(axis=0) for p in d_pts])
        d_hi = np.stack([p.max(axis=0) for p in d_pts])
        dist = np.linalg.norm(t_c[:, None, :] - d_c[None, :, :], axis=2)
        iou = _iou3(t_lo, t_hi, d_lo, d_hi)
        gate = (dist <= cfg.match_distance_m) | (iou >= cfg.min_iou)
        big = 1e9
        rows, cols = linear_sum_assignment(np.where(gate, dist, big))
        out = [_Assoc(int(r), int(c), False) for r, c in zip(rows, cols, strict=True) if gate[r, c]]
        used_t = {a.track for a in out}
        used_d = {a.det for a in out}
        free_t = [i for i in range(len(tracks)) if i not in used_t and missed_ok[i]]
        free_d = [j for j in range(len(dets)) if j not in used_d]
        if free_t and free_d:
            sub = dist[np.ix_(free_t, free_d)]
            gate2 = sub <= cfg.reidentify_distance_m
            r2, c2 = linear_sum_assignment(np.where(gate2, sub, big))
            out += [
                _Assoc(free_t[int(r)], free_d[int(c)], True)
                for r, c in zip(r2, c2, strict=True)
                if gate2[r, c]
            ]
        return out

    def update(
        self,
        detections: Sequence[Detection],
        t: float,
        *,
        in_view: VisibilityFn | None = None,
    ) -> Mapping[str, ObjectAnchor]:
        """Integrate one frame of detections taken at time ``t``.

        Args:
            detections: This frame's detections (world-frame points); detections without points
                are ignored.
            t: Frame time [s], not earlier than the previous update.
            in_view: Which world points the sensor could see this frame; ``None`` = all.

        Returns:
            The current object anchors by id (as :meth:`anchors`).

        Raises:
            AnchorValueError: ``t`` is not finite or goes back in time, a detection is not a
                :class:`Detection`, or ``in_view`` returns a bad mask. The tracker is unchanged.
        """
        t = float(t)
        if not math.isfinite(t) or t < self._t:
            raise AnchorValueError(
                f"tracker update time must be finite and >= the previous {self._t}, got {t}"
            )
        for d in detections:
            if not isinstance(d, Detection):
                raise AnchorValueError(
                    f"detections must be anchor.types.Detection, got {type(d).__name__}"
                )
        cfg = self.config
        dets = [d for d in detections if d.points_world.shape[0] > 0]
        ids = list(self._tracks)
        tracks = [self._tracks[i] for i in ids]
        if in_view is not None and tracks:
            mask = np.asarray(in_view(np.stack([tr.centroid for tr in tracks])), dtype=bool)
            if mask.shape != (len(tracks),):
                raise AnchorValueError(
                    f"in_view must return ({len(tracks)},) booleans, got shape {mask.shape}"
                )
        else:
            mask = np.ones(len(tracks), dtype=bool)

        by_label: dict[str, list[int]] = {}
        for j, d in enumerate(dets):
            by_label.setdefault(d.label, []).append(j)
        matched: dict[int, tuple[int, bool]] = {}
        unmatched_dets: list[int] = []
        for label, det_idx in by_label.items():
            t_idx = [i for i, tr in enumerate(tracks) if tr.label == label]
            assoc = self._associate(
                [tracks[i] for i in t_idx], [dets[j] for j in det_idx], mask[t_idx]
            )
            used = set()
            for a in assoc:
                matched[t_idx[a.track]] = (det_idx[a.det], a.jumped)
                used.add(a.det)
            unmatched_dets += [det_idx[k] for k in range(len(det_idx)) if k not in used]

        # --- commit (nothing above mutates state)
        for i, tr in enumerate(tracks):
            if i in matched:
                j, jumped = matched[i]
                d = dets[j]
                pts = d.points_world
                centroid = pts.mean(axis=0)
                moved = float(np.linalg.norm(centroid - tr.centroid))
                if jumped or moved > cfg.displacement_m:
                    tr.last_jump_t = t
                tr.points, tr.centroid = pts, centroid
                tr.lo, tr.hi = pts.min(axis=0), pts.max(axis=0)
                tr.confidence = d.confidence
                tr.last_seen = t
                tr.missed_in_view = 0
                tr.window.append(pts.shape[0] >= cfg.min_points)
            elif mask[i]:
                tr.missed_in_view += 1
                tr.window.append(False)
        for i, tr in enumerate(tracks):
            if tr.missed_in_view >= cfg.max_missed_in_view or t - tr.last_seen > cfg.max_age_s:
                del self._tracks[ids[i]]
        for j in unmatched_dets:
            d = dets[j]
            pts = d.points_world
            new = _Track(
                id=self._new_id(d.label),
                label=d.label,
                confidence=d.confidence,
                points=pts,
                centroid=pts.mean(axis=0),
                lo=pts.min(axis=0),
                hi=pts.max(axis=0),
                last_seen=t,
                window=deque([pts.shape[0] >= cfg.min_points], maxlen=cfg.stability_m),
            )
            self._tracks[new.id] = new
        self._t = t
        return self.anchors()

    def anchors(self) -> Mapping[str, ObjectAnchor]:
        """The current tracks as object anchors, by id (read-only mapping)."""
        cfg = self.config
        out: dict[str, ObjectAnchor] = {}
        for tid, tr in self._tracks.items():
            hits = sum(tr.window)
            stability = hits / cfg.stability_m
            stable = hits >= cfg.stability_k
            displaced = self._t - tr.last_jump_t <= cfg.displaced_hold_s
            last = tr.anchor
            # a track's points array is replaced, never written, when it changes: while it is the
            # same array the previous anchor's validated points, box and centroid still hold
            if last is not None and last.points_world is tr.points and last.label == tr.label:
                out[tid] = last._updated(tr.confidence, tr.last_seen, stability, stable, displaced)
            else:
                out[tid] = ObjectAnchor(
                    id=tid,
                    label=tr.label,
                    confidence=tr.confidence,
                    points_world=tr.points,
                    last_seen=tr.last_seen,
                    stability=stability,
                    stable=stable,
                    displaced=displaced,
                )
            tr.anchor = out[tid]
        return MappingProxyType(out)

    def snapshot(self, robot: RobotAnchor, t: float | None = None) -> Anchors:
        """``A_t``: the robot anchor plus the current object anchors."""
        return build_anchors(robot, self, t)


def build_anchors(robot: RobotAnchor, tracker: ObjectTracker, t: float | None = None) -> Anchors:
    """Build the snapshot ``A_t`` from a robot anchor and a tracker.

    Args:
        robot: The robot anchor of this cycle.
        tracker: The object tracker (its current tracks become the object anchors).
        t: Snapshot time [s]; defaults to the robot anchor's timestamp.
    """
    return Anchors(robot.timestamp if t is None else float(t), robot, tracker.anchors())
