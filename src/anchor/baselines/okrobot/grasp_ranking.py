"""OK-Robot's grasp choice among the proposals of a grasp detector.

Reproduces ``ok-robot-manipulation/src/anygrasp_manipulation/object_handler.py::ObjectHandler.pickup``:
a proposal is kept when its centre projects into the target's segmentation mask; a kept proposal
whose detector score is at least 0.095 (the score guard) is rescored ``score - 0.1 * angle**4``,
``angle`` being the angle between its approach axis and the camera's horizontal viewing direction
(vertical grasps are penalised, "not robust to calibration errors"); the rest keep their score;
the best first. On the last try (``crop_flag``) the mask filter and the penalty are skipped. The
code is written from those rules, not copied.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from anchor.geometry import FloatArray, Pose3, as_points
from anchor.types import CameraSpec, GraspCandidates

__all__ = ["GraspRanking", "okrobot_grasp_ranking", "target_mask"]


def _disk(radius_cells: int) -> NDArray[np.bool_]:
    r = radius_cells
    dy, dx = np.mgrid[-r : r + 1, -r : r + 1]
    return np.asarray(dx * dx + dy * dy <= r * r)


@dataclass(frozen=True, slots=True, eq=False)
class GraspRanking:
    """OK-Robot's ranking of grasp proposals."""

    order: NDArray[np.intp]
    """Indices into the proposals, best first; only proposals inside the mask."""
    scores: FloatArray
    """Rescored values ``(K,)`` (``-inf`` for proposals outside the mask)."""
    in_mask: NDArray[np.bool_]
    """``(K,)``: whether the proposal's centre projects into the target mask."""
    angles_rad: FloatArray
    """``(K,)``: angle between each approach axis and the horizontal reference [rad]."""

    @property
    def best(self) -> int | None:
        """Index of the best proposal, or ``None`` when none is inside the mask."""
        return int(self.order[0]) if self.order.size else None


def target_mask(
    points_world: FloatArray,
    camera_pose: Pose3,
    camera: CameraSpec,
    *,
    image_size: tuple[int, int] = (160, 120),
    dilation_px: int = 2,
) -> tuple[NDArray[np.bool_], float, float]:
    """Rasterise a segmented cloud into a pinhole image mask of the wrist camera.

    Args:
        points_world: The target's segmented points ``(N, 3)`` [m].
        camera_pose: T_world_camera (optical axis +z, x right, y down).
        camera: Fields of view give the focal lengths.
        image_size: (width, height) [px] of the mask.
        dilation_px: Dilation radius [px] closing the gaps between projected points.

    Returns:
        ``(mask (H, W), fx, fy)``.
    """
    width, height = image_size
    fx = (width / 2.0) / math.tan(camera.hfov_rad / 2.0)
    fy = (height / 2.0) / math.tan(camera.vfov_rad / 2.0)
    mask = np.zeros((height, width), dtype=bool)
    uv, ok = _project(points_world, camera_pose, fx, fy, width, height)
    mask[uv[ok, 1], uv[ok, 0]] = True
    if dilation_px > 0 and mask.any():
        mask = ndimage.binary_dilation(mask, structure=_disk(dilation_px))
    return mask, fx, fy


def _project(
    points_world: FloatArray, camera_pose: Pose3, fx: float, fy: float, width: int, height: int
) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
    pts_cam = camera_pose.inverse().apply(points_world) if len(points_world) else points_world
    z = pts_cam[:, 2] if len(pts_cam) else np.zeros(0)
    safe_z = np.where(z > 1e-6, z, 1.0)
    u = np.floor(fx * pts_cam[:, 0] / safe_z + width / 2.0) if len(pts_cam) else np.zeros(0)
    v = np.floor(fy * pts_cam[:, 1] / safe_z + height / 2.0) if len(pts_cam) else np.zeros(0)
    ok = (z > 1e-6) & (u >= 0) & (u < width) & (v >= 0) & (v < height)
    uv = np.stack([np.where(ok, u, 0), np.where(ok, v, 0)], axis=1).astype(np.intp)
    return uv, ok


def okrobot_grasp_ranking(
    candidates: GraspCandidates,
    target_points_world: ArrayLike,
    camera_pose: Pose3,
    camera: CameraSpec,
    *,
    angle_weight: float = 0.1,
    rescore_min_score: float = 0.095,
    crop: bool = False,
    image_size: tuple[int, int] = (160, 120),
    dilation_px: int = 2,
) -> GraspRanking:
    """OK-Robot's grasp choice: in-mask proposals rescored ``score - 0.1 * angle**4``.

    Proposals whose centre does not project into the target mask are dropped; those of the others
    scoring at least ``rescore_min_score`` (the score guard) are rescored
    ``score - angle_weight * angle**4``, the rest keep their score; sorted best first. The
    horizontal reference is the floor-parallel direction from the camera to the grasp centre (a
    front grasp has angle 0; a top-down grasp pi/2). With ``crop`` (OK-Robot's last try) every
    proposal is kept at its own score.

    Args:
        candidates: The proposals (world frame; rotation column 0 is the approach axis).
        target_points_world: The target's segmented points ``(N, 3)`` [m]; they define the mask.
        camera_pose: T_world_camera when the points were captured.
        camera: The camera's fields of view.
        angle_weight: Weight of the angle**4 penalty (OK-Robot: 0.1).
        rescore_min_score: Only proposals scoring at least this are rescored (OK-Robot: 0.095).
        crop: Skip the mask filter and the penalty (OK-Robot's ``crop_flag``).
        image_size: (width, height) [px] of the rasterised mask.
        dilation_px: Mask dilation [px].

    Returns:
        The ranking; empty ``order`` when no proposal's centre falls in the mask.
    """
    pts = as_points(target_points_world, "target_points_world")
    k = len(candidates)
    if k == 0 or len(pts) == 0:
        empty = np.zeros(k)
        return GraspRanking(
            np.zeros(0, dtype=np.intp), np.full(k, -np.inf), np.zeros(k, bool), empty
        )
    mask, fx, fy = target_mask(
        pts, camera_pose, camera, image_size=image_size, dilation_px=dilation_px
    )
    uv, ok = _project(candidates.translations, camera_pose, fx, fy, image_size[0], image_size[1])
    in_mask = ok & mask[uv[:, 1], uv[:, 0]]
    ref = candidates.translations[:, :2] - camera_pose.translation[:2]
    norm = np.linalg.norm(ref, axis=1, keepdims=True)
    ref3 = np.zeros((k, 3))
    ref3[:, :2] = np.where(norm > 1e-9, ref / np.maximum(norm, 1e-9), [1.0, 0.0])
    approach = candidates.approach_axes
    approach = approach / np.linalg.norm(approach, axis=1, keepdims=True)
    angles = np.arccos(np.clip(np.einsum("kd,kd->k", approach, ref3), -1.0, 1.0))
    scores = np.asarray(candidates.scores, dtype=np.float64)
    if crop:
        in_mask = np.ones(k, dtype=bool)
        rescored = scores.copy()
    else:
        guarded = np.where(scores >= rescore_min_score, scores - angle_weight * angles**4, scores)
        rescored = np.where(in_mask, guarded, -np.inf)
    inside = np.flatnonzero(in_mask)
    order = inside[np.argsort(-rescored[inside], kind="stable")]
    return GraspRanking(order.astype(np.intp), rescored, in_mask, angles)
