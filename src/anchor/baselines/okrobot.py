"""The adapted OK-Robot* baseline (paper §IV-B) and OK-Robot's three geometric rules.

The facts (cell size, inflation, the score terms, the grasp rescoring, the place offset) are those
of OK-Robot's public navigation and manipulation code; the code here is written from that
description, not copied.

* :func:`okrobot_endpoint` — the navigation endpoint (OK-Robot's ``get_end_xy`` rule) on a plain
  occupancy array of :data:`FREE` / :data:`OCCUPIED` / :data:`UNKNOWN` cells.
* :func:`okrobot_grasp_ranking` — proposals whose centre projects into the target mask, rescored
  ``score - 0.1 * angle**4``.
* :func:`okrobot_place_point` — the median of the receptacle's distinct 1 cm floor cells at the top
  height of its near part plus 0.1 m.
* :class:`OKRobotBaseline` — the open-loop pipeline built on them and on the agent's perception,
  world model and exploration (one grasp attempt, no base refinement, no recovery).
"""

from __future__ import annotations

import dataclasses
import enum
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from anchor.errors import AnchorValueError
from anchor.geometry import AABB, FloatArray, Pose2, Pose3, as_points
from anchor.interfaces import Robot
from anchor.primitives.context import (
    Deadline,
    Primitive,
    PrimitiveConfig,
    PrimitiveResult,
    WorldModel,
    move_arm_through,
)
from anchor.primitives.find import ObjFind as ObjFindPrimitive
from anchor.primitives.find import drive_along_grid_path
from anchor.primitives.grasp import choose_executable, execute_grasp, gripper_loaded
from anchor.primitives.look import (
    DEFAULT_LOOK_CANDIDATES,
    DEFAULT_LOOK_Z_RANGE_M,
    point_camera_at,
)
from anchor.primitives.look import look_pose as shared_look_pose
from anchor.primitives.place import choose_drop_pose
from anchor.recovery.failures import Failure, FailureKind
from anchor.types import CameraSpec, GraspCandidates
from anchor.world.anchors import Anchors, ObjectAnchor
from anchor.world.occupancy import OccupancyGrid
from anchor.world.scene_graph import SceneGraph

if TYPE_CHECKING:
    from anchor.agent import AgentConfig, EpisodeResult
    from anchor.predicates.thresholds import Thresholds

__all__ = [
    "FREE",
    "OCCUPIED",
    "UNKNOWN",
    "EndpointAlign",
    "EndpointResult",
    "EndpointStatus",
    "GraspRanking",
    "OKRobotBaseline",
    "OKRobotConfig",
    "OKRobotGrasp",
    "OKRobotNavigate",
    "OKRobotPlace",
    "OKRobotWorld",
    "OccupancyArray",
    "cell_centres",
    "look_pose",
    "obstacle_cells",
    "occupancy_array_from_grid",
    "okrobot_endpoint",
    "okrobot_grasp_ranking",
    "okrobot_place_point",
    "okrobot_score_grid",
    "reachable_free_cells",
    "with_obstacle_points",
]

FREE = 0
"""Cell code: observed free."""
OCCUPIED = 1
"""Cell code: observed occupied."""
UNKNOWN = -1
"""Cell code: never observed (OK-Robot treats it as occupied)."""

_NEIGHBOURS_8 = np.ones((3, 3), dtype=bool)


@dataclass(frozen=True, slots=True, eq=False)
class OccupancyArray:
    """A planar occupancy array with its placement in the world frame.

    Cell ``cells[row, col]`` covers ``x in [x0 + col*res, x0 + (col+1)*res)`` and
    ``y in [y0 + row*res, y0 + (row+1)*res)``: rows run along +y, columns along +x.
    """

    cells: NDArray[np.int8]
    """Cell codes ``(H, W)``: :data:`FREE`, :data:`OCCUPIED` or :data:`UNKNOWN`."""
    origin_xy: tuple[float, float]
    """World (x, y) of the outer corner of cell ``[0, 0]`` [m]."""
    resolution_m: float = 0.1
    """Cell edge length [m]; OK-Robot uses 0.1 m."""

    def __post_init__(self) -> None:
        cells = np.asarray(self.cells)
        if cells.ndim != 2 or cells.size == 0:
            raise AnchorValueError(
                f"OccupancyArray.cells must be a non-empty (H, W) array, got shape {cells.shape}"
            )
        bad = ~np.isin(cells, (FREE, OCCUPIED, UNKNOWN))
        if bad.any():
            raise AnchorValueError(
                f"OccupancyArray.cells may hold only FREE=0, OCCUPIED=1, UNKNOWN=-1; found "
                f"{sorted({int(v) for v in np.unique(cells[bad])})[:5]}"
            )
        if not (math.isfinite(self.resolution_m) and self.resolution_m > 0.0):
            raise AnchorValueError(
                f"OccupancyArray.resolution_m must be a positive finite length [m], got "
                f"{self.resolution_m!r}"
            )
        ox, oy = (float(v) for v in self.origin_xy)
        if not (math.isfinite(ox) and math.isfinite(oy)):
            raise AnchorValueError(f"OccupancyArray.origin_xy must be finite, got {self.origin_xy}")
        frozen = cells.astype(np.int8, copy=True)
        frozen.flags.writeable = False
        object.__setattr__(self, "cells", frozen)
        object.__setattr__(self, "origin_xy", (ox, oy))

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) in cells."""
        return (int(self.cells.shape[0]), int(self.cells.shape[1]))

    def cell_of(self, xy: ArrayLike) -> tuple[float, float]:
        """Fractional (row, col) of a world point (x, y) [m]; cell centres are integers."""
        x, y = _xy(xy, "point")
        col = (x - self.origin_xy[0]) / self.resolution_m - 0.5
        row = (y - self.origin_xy[1]) / self.resolution_m - 0.5
        return (row, col)

    def centre_of(self, row: int, col: int) -> tuple[float, float]:
        """World (x, y) [m] of the centre of cell ``(row, col)``."""
        return (
            self.origin_xy[0] + (col + 0.5) * self.resolution_m,
            self.origin_xy[1] + (row + 0.5) * self.resolution_m,
        )


def _xy(value: ArrayLike, name: str) -> tuple[float, float]:
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    if arr.shape[0] < 2 or not np.all(np.isfinite(arr[:2])):
        raise AnchorValueError(f"{name} must be a finite (x, y) [m], got {np.asarray(value)!r}")
    return float(arr[0]), float(arr[1])


def _disk(radius_cells: int) -> NDArray[np.bool_]:
    r = radius_cells
    dy, dx = np.mgrid[-r : r + 1, -r : r + 1]
    return np.asarray(dx * dx + dy * dy <= r * r)


def blocked_cells(grid: OccupancyArray, inflation_cells: int = 2) -> NDArray[np.bool_]:
    """Cells OK-Robot will not stand in.

    Occupied cells dilated by a disk of ``inflation_cells`` (Euclidean radius, in cells), plus
    every unknown cell.
    """
    if inflation_cells < 0:
        raise AnchorValueError(f"inflation_cells must be >= 0, got {inflation_cells}")
    occupied = grid.cells == OCCUPIED
    if inflation_cells > 0 and occupied.any():
        occupied = ndimage.binary_dilation(occupied, structure=_disk(inflation_cells))
    return np.asarray(occupied | (grid.cells == UNKNOWN))


def reachable_free_cells(
    blocked: NDArray[np.bool_], start_cell: tuple[int, int], escape_cells: int = 0
) -> NDArray[np.bool_]:
    """Cells 8-connected to ``start_cell`` through free cells.

    The robot's own cell, and every cell within ``escape_cells`` of it, count as passable: the
    robot is there, and a robot standing inside an obstacle's inflation band can still drive out
    of it.

    Args:
        blocked: ``(H, W)`` mask of cells that cannot be entered.
        start_cell: (row, col) of the robot; outside the array gives no reachable cell.
        escape_cells: Radius [cells] of the passable disk about the start.

    Returns:
        ``(H, W)`` mask of the reachable cells, the start cell included.
    """
    h, w = blocked.shape
    r, c = start_cell
    if not (0 <= r < h and 0 <= c < w):
        return np.zeros_like(blocked, dtype=bool)
    free = ~blocked
    rows, cols = np.ogrid[0:h, 0:w]
    free |= (rows - r) ** 2 + (cols - c) ** 2 <= escape_cells**2
    labels, _ = ndimage.label(free, structure=_NEIGHBOURS_8)
    return np.asarray(labels == labels[r, c])


class EndpointStatus(enum.Enum):
    """How the endpoint search ended."""

    FOUND = "found"
    """A reachable free cell was chosen."""
    START_OUTSIDE = "start_outside"
    """The robot is outside the map: nothing is reachable."""
    NO_CANDIDATE = "no_candidate"
    """The robot's connected free region holds no standable cell."""


@dataclass(frozen=True, slots=True)
class EndpointResult:
    """The navigation endpoint OK-Robot's rule picks, with its score terms (cell units)."""

    status: EndpointStatus
    """Outcome of the search."""
    pose: Pose2 | None
    """Chosen chassis pose in the world frame, heading at the target; ``None`` unless FOUND."""
    cell: tuple[int, int] | None
    """Chosen (row, col); ``None`` unless FOUND."""
    score: float
    """s1 + s2 + s3 of the chosen cell [cells]; ``inf`` unless FOUND."""
    s1_distance: float
    """Distance from the chosen cell to the target cell [cells]."""
    s2_closeness: float
    """8 * (4 - min(d, 4)): the penalty for standing closer than 0.4 m [cells]."""
    s3_clearance: float
    """Max over blocked cells in the neighbourhood of 8 / max(distance, 1) [cells]."""
    n_reachable: int
    """Number of candidate cells the rule scored."""

    @property
    def ok(self) -> bool:
        """Whether an endpoint was found."""
        return self.status is EndpointStatus.FOUND


def okrobot_score_grid(
    blocked: NDArray[np.bool_],
    target_cell: tuple[float, float],
    *,
    window: int = 1,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """OK-Robot's endpoint score terms for every cell (cell units).

    Args:
        blocked: ``(H, W)`` mask of blocked cells (inflated obstacles and unknown).
        target_cell: (row, col) of the target cell (may lie outside the array).
        window: Half-size of the clearance neighbourhood; 1 gives OK-Robot's 3 x 3.

    Returns:
        ``(s1, s2, s3)``, each ``(H, W)``: s1 the distance to the target cell, s2 =
        8 * (4 - min(s1, 4)), s3 = max over blocked cells within the window of 8 / max(dist, 1)
        (0 when none; cells outside the array count as blocked).
    """
    h, w = blocked.shape
    rows, cols = np.mgrid[0:h, 0:w]
    s1 = np.hypot(rows - target_cell[0], cols - target_cell[1])
    s2 = 8.0 * (4.0 - np.minimum(s1, 4.0))
    padded = np.pad(blocked, window, constant_values=True)
    s3 = np.zeros((h, w))
    for dr in range(-window, window + 1):
        for dc in range(-window, window + 1):
            if dr == 0 and dc == 0:
                continue
            shifted = padded[window + dr : window + dr + h, window + dc : window + dc + w]
            s3 = np.maximum(s3, np.where(shifted, 8.0 / max(math.hypot(dr, dc), 1.0), 0.0))
    return s1, s2, s3


def okrobot_endpoint(
    grid: OccupancyArray,
    robot_xy: ArrayLike,
    target_xy: ArrayLike,
    *,
    inflation_cells: int = 2,
    window: int = 1,
) -> EndpointResult:
    """OK-Robot's navigation endpoint for reaching ``target_xy`` (its ``get_end_xy`` rule).

    Candidates are the free cells 8-connected to the robot after inflating obstacles by
    ``inflation_cells`` and treating unknown cells as occupied (the robot may leave an inflation
    band it stands in: cells within ``inflation_cells`` of it are passable, not candidates); each is scored s1 + s2 + s3 (see
    :func:`okrobot_score_grid`) and the argmin wins (ties: the first in row-major order). The
    heading faces the target; the arm is front-mounted, so no extra quarter turn.

    Args:
        grid: The occupancy array (0.1 m cells in OK-Robot).
        robot_xy: The robot's (x, y) in the world frame [m].
        target_xy: The target's (x, y) in the world frame [m].
        inflation_cells: Obstacle inflation radius [cells].
        window: Half-size of the clearance neighbourhood [cells].

    Returns:
        The endpoint with its score terms; a status other than FOUND when no cell qualifies.
    """
    rx, ry = _xy(robot_xy, "robot_xy")
    tx, ty = _xy(target_xy, "target_xy")
    blocked = blocked_cells(grid, inflation_cells)
    r_row, r_col = grid.cell_of((rx, ry))
    start = (math.floor(r_row + 0.5), math.floor(r_col + 0.5))
    h, w = grid.shape
    if not (0 <= start[0] < h and 0 <= start[1] < w):
        return _no_endpoint(EndpointStatus.START_OUTSIDE, 0)
    reachable = reachable_free_cells(blocked, start, inflation_cells)
    candidates = reachable & ~blocked
    n = int(candidates.sum())
    if n == 0:
        return _no_endpoint(EndpointStatus.NO_CANDIDATE, 0)
    t_row, t_col = grid.cell_of((tx, ty))
    target_cell = (float(math.floor(t_row + 0.5)), float(math.floor(t_col + 0.5)))
    s1, s2, s3 = okrobot_score_grid(blocked, target_cell, window=window)
    total = np.where(candidates, s1 + s2 + s3, np.inf)
    flat = int(np.argmin(total))
    row, col = divmod(flat, w)
    cx, cy = grid.centre_of(row, col)
    heading = math.atan2(ty - cy, tx - cx) if (tx, ty) != (cx, cy) else 0.0
    return EndpointResult(
        status=EndpointStatus.FOUND,
        pose=Pose2(cx, cy, heading),
        cell=(row, col),
        score=float(total[row, col]),
        s1_distance=float(s1[row, col]),
        s2_closeness=float(s2[row, col]),
        s3_clearance=float(s3[row, col]),
        n_reachable=n,
    )


def _no_endpoint(status: EndpointStatus, n: int) -> EndpointResult:
    nan = float("nan")
    return EndpointResult(status, None, None, float("inf"), nan, nan, nan, n)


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
    image_size: tuple[int, int] = (160, 120),
    dilation_px: int = 2,
) -> GraspRanking:
    """OK-Robot's grasp choice: in-mask proposals rescored ``score - 0.1 * angle**4``.

    Proposals whose centre does not project into the target mask are dropped; the others are
    rescored ``score - angle_weight * angle**4`` and sorted best first. The horizontal reference is the floor-parallel direction from the camera to the grasp centre
    (a front grasp has angle 0; a top-down grasp pi/2).

    Args:
        candidates: The proposals (world frame; rotation column 0 is the approach axis).
        target_points_world: The target's segmented points ``(N, 3)`` [m]; they define the mask.
        camera_pose: T_world_camera when the points were captured.
        camera: The camera's fields of view.
        angle_weight: Weight of the angle**4 penalty (OK-Robot: 0.1).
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
    rescored = np.where(in_mask, candidates.scores - angle_weight * angles**4, -np.inf)
    inside = np.flatnonzero(in_mask)
    order = inside[np.argsort(-rescored[inside], kind="stable")]
    return GraspRanking(order.astype(np.intp), rescored, in_mask, angles)


def okrobot_place_point(
    receptacle_points_world: ArrayLike,
    robot_xy: ArrayLike,
    *,
    clearance_m: float = 0.1,
    cell_m: float = 0.01,
    lateral_m: float = 0.1,
) -> FloatArray:
    """OK-Robot's place point: the receptacle's floor-plane median, above its near part's top.

    As in OK-Robot's manipulation code, the median is taken over the distinct ``cell_m`` floor
    cells the points occupy (each cell once, so the dense face nearest the camera does not pull
    it towards the viewer), each coordinate separately. The height is the top of the points
    within ``lateral_m`` of the median across the line of sight from the robot and no farther
    along it than the median, plus ``clearance_m``.

    Args:
        receptacle_points_world: Segmented receptacle points ``(N, 3)`` [m], N >= 1.
        robot_xy: The robot's (x, y) [m]; the line of sight runs from it to the median.
        clearance_m: Release height above the top [m] (OK-Robot: 0.1).
        cell_m: Floor cell of the median [m] (OK-Robot: 1 cm).
        lateral_m: Half-width of the band across the line of sight [m] (OK-Robot: 0.1).

    Returns:
        The release point ``(3,)`` in the world frame [m].

    Raises:
        AnchorValueError: Empty or non-finite points, a non-finite robot position, or a
            non-positive cell.
    """
    pts = as_points(receptacle_points_world, "receptacle_points_world", allow_empty=False)
    rx, ry = _xy(robot_xy, "robot_xy")
    if not (math.isfinite(cell_m) and cell_m > 0.0):
        raise AnchorValueError(f"cell_m must be a positive length [m], got {cell_m!r}")
    cells = np.unique(np.floor(pts[:, :2] / cell_m).astype(np.int64), axis=0)
    mx, my = (np.median(cells, axis=0) + 0.5) * cell_m
    sight = np.array([mx - rx, my - ry])
    n = float(np.linalg.norm(sight))
    u = sight / n if n > 1e-9 else np.array([1.0, 0.0])
    rel = pts[:, :2] - np.array([mx, my])
    along = rel @ u
    across = rel @ np.array([-u[1], u[0]])
    near = (along <= 1e-9) & (np.abs(across) <= lateral_m + 1e-9)
    if not near.any():
        near = along <= 1e-9
    if not near.any():
        near = np.ones(len(pts), dtype=bool)
    top = float(pts[near, 2].max())
    return np.array([float(mx), float(my), top + clearance_m])


def occupancy_array_from_grid(grid: OccupancyGrid, resolution_m: float = 0.1) -> OccupancyArray:
    """Resample an :class:`~anchor.world.occupancy.OccupancyGrid` to OK-Robot's cells.

    Each output cell is sampled at ``k x k`` points (``k = ceil(resolution_m / grid.resolution_m)``)
    over the source grid: it is OCCUPIED if any sample is occupied, FREE if at least half of the
    samples are free and none is occupied, UNKNOWN otherwise (samples outside the source grid are
    unknown). The output covers the source grid's bounds, from the same origin.

    Args:
        grid: The log-odds grid.
        resolution_m: Output cell edge [m] (OK-Robot: 0.1).

    Returns:
        The occupancy array.
    """
    if not (math.isfinite(resolution_m) and resolution_m > 0.0):
        raise AnchorValueError(f"resolution_m must be a positive length [m], got {resolution_m!r}")
    src_res = grid.resolution_m
    rows_src, cols_src = grid.shape
    rows = max(1, math.ceil(rows_src * src_res / resolution_m - 1e-9))
    cols = max(1, math.ceil(cols_src * src_res / resolution_m - 1e-9))
    k = max(1, math.ceil(resolution_m / src_res - 1e-9))
    offsets = (np.arange(k) + 0.5) / k * resolution_m
    ys = grid.origin_xy[1] + (np.arange(rows)[:, None] * resolution_m + offsets[None, :])
    xs = grid.origin_xy[0] + (np.arange(cols)[:, None] * resolution_m + offsets[None, :])
    src_r = np.floor((ys - grid.origin_xy[1]) / src_res).astype(np.int64)  # (rows, k)
    src_c = np.floor((xs - grid.origin_xy[0]) / src_res).astype(np.int64)  # (cols, k)
    rr = src_r[:, None, :, None]
    cc = src_c[None, :, None, :]
    inside = (rr >= 0) & (rr < rows_src) & (cc >= 0) & (cc < cols_src)
    rr_c = np.clip(rr, 0, rows_src - 1)
    cc_c = np.clip(cc, 0, cols_src - 1)
    occ = grid.occupied_mask()[rr_c, cc_c] & inside  # (rows, cols, k, k)
    free = grid.free_mask()[rr_c, cc_c] & inside
    any_occ = occ.any(axis=(2, 3))
    mostly_free = free.sum(axis=(2, 3)) * 2 >= k * k
    cells = np.full((rows, cols), UNKNOWN, dtype=np.int8)
    cells[mostly_free] = FREE
    cells[any_occ] = OCCUPIED
    return OccupancyArray(cells, (float(grid.origin_xy[0]), float(grid.origin_xy[1])), resolution_m)


def with_obstacle_points(
    grid: OccupancyArray, points_world: ArrayLike, z_band_m: tuple[float, float]
) -> OccupancyArray:
    """``grid`` with every cell holding a point of ``points_world`` in the height band occupied.

    Args:
        grid: The occupancy array.
        points_world: ``(N, 3)`` points [m] (e.g. the depth cloud).
        z_band_m: ``(z_min, z_max)`` [m]: only points in this band are obstacles.

    Returns:
        A new array (points outside the array are ignored).
    """
    pts = as_points(points_world, "points_world")
    lo, hi = z_band_m
    pts = pts[(pts[:, 2] >= lo) & (pts[:, 2] <= hi)]
    if len(pts) == 0:
        return grid
    res = grid.resolution_m
    cols = np.floor((pts[:, 0] - grid.origin_xy[0]) / res).astype(np.int64)
    rows = np.floor((pts[:, 1] - grid.origin_xy[1]) / res).astype(np.int64)
    h, w = grid.shape
    ok = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    cells = np.array(grid.cells)
    cells[rows[ok], cols[ok]] = OCCUPIED
    return OccupancyArray(cells, grid.origin_xy, res)


# ---------------------------------------------------------------------------------------------
# The OK-Robot* pipeline (paper §IV-B): open loop, same perception and navigation stack.
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class OKRobotConfig:
    """Settings of the OK-Robot* baseline (OK-Robot's published values as defaults)."""

    cell_m: float = 0.1
    """Occupancy cell of the endpoint rule [m]."""
    inflation_cells: int = 2
    """Obstacle inflation of the endpoint rule [cells]."""
    obstacle_z_band_m: tuple[float, float] = (0.05, 1.5)
    """Depth and lidar points in this height band mark their cells occupied in the endpoint
    rule's map [m] (OK-Robot's obstacle map comes from the 3-D point cloud, so table tops are
    obstacles); see :class:`OKRobotWorld`."""
    prescan_m: float = 1.5
    """A target farther than this is first approached to the agent's viewpoint and observed,
    standing in for OK-Robot's prior scan of the home (:class:`OKRobotNavigate`) [m]."""
    look_x_m: float = 0.15
    """Look pose: TCP forward offset in the arm-base frame [m] (:func:`look_pose`)."""
    look_raise_m: float = 0.1
    """Look pose: TCP height above the target [m]."""
    look_z_range_m: tuple[float, float] = DEFAULT_LOOK_Z_RANGE_M
    """Look pose: allowed TCP heights in the arm-base frame [m] (the agent's)."""
    look_candidates: tuple[tuple[float, float], ...] = DEFAULT_LOOK_CANDIDATES
    """(look_x_m, look_raise_m) pairs tried in order, the TCP forward then towards the target's
    bearing; the first IK-feasible look pose is used (the agent's,
    :func:`anchor.primitives.look.point_camera_at`, whose raised poses let the wrist camera look
    down into a floor receptacle as OK-Robot's head camera can)."""
    angle_weight: float = 0.1
    """Weight of the angle**4 penalty in the grasp rescoring [-]."""
    place_clearance_m: float = 0.1
    """Release height above the top of the receptacle's near part [m] (:func:`okrobot_place_point`)."""
    find_timeout_s: float = 600.0
    """Budget of each ``obj_find`` [s] (same as the agent's)."""
    step_timeout_s: float = 120.0
    """Budget of each navigate / grasp / place step [s]."""
    seed: int = 0
    """Episode seed (recorded in the episode id)."""


def obstacle_cells(
    points_world: ArrayLike,
    robot_xy: ArrayLike,
    *,
    footprint_radius_m: float,
    z_band_m: tuple[float, float],
    cell_m: float,
    held_aabb: AABB | None = None,
) -> NDArray[np.int64]:
    """The distinct (row, col) cells about the world origin that one observation marks occupied.

    A point in the height band is an obstacle unless it lies on the robot: within
    ``footprint_radius_m`` of its position (the agent's grid frees that disc too) or inside the
    held item's box (the item in the hand is seen wherever it is carried).

    Args:
        points_world: ``(N, 3)`` depth and lidar points [m].
        robot_xy: The robot's (x, y) when they were observed [m].
        footprint_radius_m: Radius of the robot's footprint disc [m].
        z_band_m: ``(z_min, z_max)`` of obstacle points [m].
        cell_m: Cell edge [m].
        held_aabb: World box of the held item, if any.

    Returns:
        ``(M, 2)`` int64 (row, col) = floor((y, x) / cell_m), sorted and unique.
    """
    pts = as_points(points_world, "points_world")
    rx, ry = _xy(robot_xy, "robot_xy")
    lo, hi = z_band_m
    keep = (pts[:, 2] >= lo) & (pts[:, 2] <= hi)
    keep &= np.hypot(pts[:, 0] - rx, pts[:, 1] - ry) > footprint_radius_m
    if held_aabb is not None:
        keep &= ~held_aabb.contains(pts)
    pts = pts[keep]
    if len(pts) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    return np.unique(np.floor(pts[:, [1, 0]] / cell_m).astype(np.int64), axis=0)


def cell_centres(ij: NDArray[np.int64], cell_m: float, z_band_m: tuple[float, float]) -> FloatArray:
    """World points ``(M, 3)`` at the centres of (row, col) cells (:func:`obstacle_cells`), z mid-band."""
    rc = ij.astype(np.float64).reshape(-1, 2)
    z = 0.5 * (z_band_m[0] + z_band_m[1])
    return np.stack(
        [(rc[:, 1] + 0.5) * cell_m, (rc[:, 0] + 0.5) * cell_m, np.full(len(rc), z)], axis=1
    )


class OKRobotWorld(WorldModel):
    """The agent's world model plus OK-Robot's own obstacle map from the same sensor stream.

    OK-Robot builds its navigation map from the 3-D point cloud: a cell is an obstacle when any
    observed point in the obstacle height band falls in it (so table tops, seen from below by the
    lidar or from the side by the depth camera, are obstacles even where rays passed over or
    under them). Every observation's depth cloud and range scan are accumulated here, in
    ``cell_m`` cells, and :class:`OKRobotNavigate` overlays them on the shared grid.

    Args:
        *args: As for :class:`~anchor.primitives.context.WorldModel`.
        okrobot: Baseline settings (cell size, height band).
        **kwargs: As for :class:`~anchor.primitives.context.WorldModel`.
    """

    def __init__(self, *args: Any, okrobot: OKRobotConfig | None = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.okrobot = OKRobotConfig() if okrobot is None else okrobot
        self.obstacle_cells: set[tuple[int, int]] = set()
        """(row, col) at ``okrobot.cell_m`` about the world origin, holding obstacle points."""
        self.memory: dict[str, ObjectAnchor] = {}
        """The last anchor seen of each PDDL object, kept after its track expires."""
        self.hand_empty_views: dict[str, ObjectAnchor] = {}
        """The last anchor of each PDDL object seen while the hand was empty."""

    def anchor_of(self, name: str, *, stable_only: bool = False) -> ObjectAnchor | None:
        """The agent's grounding, else the last anchor of ``name`` OK-Robot's memory holds.

        OK-Robot looks objects up in a semantic memory built from a prior scan, which does not
        forget an object because a later frame missed it (the tracker expires a track that is
        in view but undetected: a receptacle half hidden behind the carried item, say). A
        remembered anchor is stale when the object has since moved, as OK-Robot's memory is.
        """
        anchor = super().anchor_of(name, stable_only=stable_only)
        if anchor is not None:
            self.memory[name] = anchor
            if self.held is None:
                self.hand_empty_views[name] = anchor
            return anchor
        return None if stable_only else self.memory.get(name)

    def perceive(self) -> Anchors:
        """Observe as the agent does, then add the observation's obstacle points to the map."""
        anchors = super().perceive()
        obs = self.observation
        if obs is not None:
            held = self.anchor_of(self.held) if self.held is not None else None
            ij = obstacle_cells(
                np.concatenate([obs.cloud_world, obs.scan_world], axis=0),
                self.robot.pose().xy,
                footprint_radius_m=self.model.footprint_radius_m,
                z_band_m=self.okrobot.obstacle_z_band_m,
                cell_m=self.okrobot.cell_m,
                held_aabb=None if held is None else held.aabb,
            )
            self.obstacle_cells.update(map(tuple, ij.tolist()))
        return anchors

    def obstacle_points(self) -> FloatArray:
        """Centres ``(M, 3)`` of the accumulated obstacle cells (z = mid band) [m]."""
        if not self.obstacle_cells:
            return np.zeros((0, 3))
        ij = np.array(sorted(self.obstacle_cells), dtype=np.int64)
        return cell_centres(ij, self.okrobot.cell_m, self.okrobot.obstacle_z_band_m)


class OKRobotNavigate(Primitive):
    """Drive to OK-Robot's endpoint for the object (no refinement, no operability check).

    OK-Robot computes its endpoint on a map from a prior scan of the whole home; here the map is
    built online, so a target seen from afar has unseen (hence "occupied") floor around it and
    the rule would pick a far cell. The base therefore first comes within ``prescan_m`` of the
    target (the agent's approach viewpoint, along the grid path) and observes, the way the prior
    scan would have covered that area; the endpoint rule then runs on that map.
    """

    name = "navigate"
    arity = 1

    def __init__(
        self, config: PrimitiveConfig | None = None, okrobot: OKRobotConfig | None = None
    ) -> None:
        super().__init__(config)
        self.okrobot = OKRobotConfig() if okrobot is None else okrobot

    def execute(
        self, world: WorldModel, args: tuple[str, ...], deadline: Deadline, action: str
    ) -> PrimitiveResult:
        """Compute the endpoint on the current map, drive there, facing the object."""
        (name,) = args
        world.perceive()
        target = world.target_xyz(name)
        if target is None:
            return PrimitiveResult.failed(
                Failure(
                    FailureKind.TARGET_NOT_DETECTED,
                    action,
                    {},
                    f"no anchor of {name!r} to navigate to",
                    world.t_last,
                )
            )
        if world.grid is None:
            return PrimitiveResult.failed(
                Failure(FailureKind.NO_FEASIBLE_BASE_POSE, action, {}, "no map yet", world.t_last)
            )
        pose = world.robot.pose()
        if float(np.linalg.norm(target[:2] - pose.xy)) > self.okrobot.prescan_m:
            view = ObjFindPrimitive(self.config).approach_point(world, target[:2])
            if view is not None:
                d = target[:2] - view
                heading = math.atan2(float(d[1]), float(d[0]))
                scan_info: dict[str, object] = {}
                failed = drive_along_grid_path(
                    world,
                    pose,
                    Pose2(float(view[0]), float(view[1]), heading),
                    deadline,
                    action,
                    timeout_s=self.config.nav_timeout_s,
                    info=scan_info,
                )
                if failed is not None:
                    return failed
                for _ in range(world.config.confirm_frames):
                    world.perceive()
                fresh = world.target_xyz(name)
                target = fresh if fresh is not None else target
                pose = world.robot.pose()
        cells = occupancy_array_from_grid(world.grid, self.okrobot.cell_m)
        if isinstance(world, OKRobotWorld):
            cells = with_obstacle_points(
                cells, world.obstacle_points(), self.okrobot.obstacle_z_band_m
            )
        elif world.observation is not None:
            # the agent's world model: this observation's points, minus the robot and its load
            # (as OKRobotWorld accumulates them)
            held = world.anchor_of(world.held) if world.held is not None else None
            ij = obstacle_cells(
                world.observation.cloud_world,
                pose.xy,
                footprint_radius_m=world.model.footprint_radius_m,
                z_band_m=self.okrobot.obstacle_z_band_m,
                cell_m=self.okrobot.cell_m,
                held_aabb=None if held is None else held.aabb,
            )
            centres = cell_centres(ij, self.okrobot.cell_m, self.okrobot.obstacle_z_band_m)
            cells = with_obstacle_points(cells, centres, self.okrobot.obstacle_z_band_m)
        end = okrobot_endpoint(
            cells, pose.xy, target[:2], inflation_cells=self.okrobot.inflation_cells
        )
        info: dict[str, object] = {"target_xyz": target.tolist(), "endpoint": end.status.value}
        if not end.ok or end.pose is None:
            return PrimitiveResult.failed(
                Failure(
                    FailureKind.NO_FEASIBLE_BASE_POSE,
                    action,
                    {"status": end.status.value, "reachable_cells": end.n_reachable},
                    f"OK-Robot endpoint rule found no cell ({end.status.value})",
                    world.t_last,
                ),
                **info,
            )
        goal = end.pose
        info.update(goal_pose=goal.as_array().tolist(), endpoint_score=end.score)
        drive_failure = drive_along_grid_path(
            world, pose, goal, deadline, action, timeout_s=self.config.nav_timeout_s, info=info
        )
        if drive_failure is not None:
            return drive_failure
        info["base_pose_after"] = world.robot.pose().as_array().tolist()
        return PrimitiveResult.success(f"at OK-Robot's endpoint for {name}", **info)


class EndpointAlign(Primitive):
    """``align`` without base alignment: OK-Robot's endpoint, then ``near`` must hold.

    The base-alignment ablation (paper §IV-E, "w/o Base Alignment") keeps everything of ANCHOR
    but the operability-aware refinement: the base goes to the navigation stack's ordinary
    endpoint, the one OK-Robot* uses (:class:`OKRobotNavigate`: OK-Robot's rule on the shared
    grid plus the observation's obstacle points), and the grasp is tried from there. Success
    needs only ``near`` (the agent treats ``aligned`` as ``near`` in this ablation); a failure
    is retried by the agent's recovery like any other.

    Args:
        config: Primitive settings (shared with the agent).
        okrobot: Endpoint-rule settings.
    """

    name = "align"
    arity = 1

    def __init__(
        self, config: PrimitiveConfig | None = None, okrobot: OKRobotConfig | None = None
    ) -> None:
        super().__init__(config)
        self.navigate = OKRobotNavigate(config, okrobot)

    def execute(
        self, world: WorldModel, args: tuple[str, ...], deadline: Deadline, action: str
    ) -> PrimitiveResult:
        """Drive to OK-Robot's endpoint for the object, re-anchor, confirm ``near``."""
        from anchor.predicates.state import ROBOT

        (name,) = args
        world.robot.home(timeout_s=self.config.arm_timeout_s)
        moved = self.navigate.execute(world, args, deadline, action)
        if not moved.ok:
            return moved
        info = dict(moved.geometry)
        state = world.refresh(self.config.confirm_frames)
        if state.holds("near", ROBOT, name):
            return PrimitiveResult.success(f"near {name} confirmed", **info)
        evidence = state.why("near", ROBOT, name)
        note = evidence.note if evidence is not None else ""
        kind = (
            FailureKind.TARGET_NOT_DETECTED
            if world.anchor_of(name) is None
            else FailureKind.TARGET_OUTSIDE_SHELL
        )
        return PrimitiveResult.failed(
            Failure(kind, action, {"note": note}, f"near not confirmed: {note}", world.t_last),
            **info,
        )


def _offset(T: Pose3, along_approach_m: float) -> Pose3:
    return Pose3(T.rotation, T.translation + along_approach_m * T.rotation[:, 0])


def look_pose(target_armbase: ArrayLike, config: OKRobotConfig) -> Pose3:
    """The TCP pose (arm-base frame) that points the wrist camera at a target.

    OK-Robot points its camera at the object before it captures the grasp (or place) image; with
    a wrist camera that is an arm pose: :func:`anchor.primitives.look.look_pose` with the TCP at
    ``(look_x_m, 0, z)``, z = target height + ``look_raise_m`` clipped to ``look_z_range_m``.

    Args:
        target_armbase: Target position ``(3,)`` in the arm-base frame [m].
        config: Baseline settings.

    Returns:
        T_armbase_ee of the look pose.
    """
    return shared_look_pose(
        target_armbase, config.look_x_m, config.look_raise_m, config.look_z_range_m
    )


def _look_and_segment(
    world: WorldModel,
    name: str,
    ik_check: Callable[[Pose3], bool],
    config: OKRobotConfig,
    deadline: Deadline,
) -> tuple[ObjectAnchor | None, dict[str, object]]:
    """Point the camera at ``name``'s anchor (when IK allows) and segment it in a fresh frame.

    Without a fresh detection in ``confirm_frames`` frames, the remembered anchor (its last
    segment) is returned; ``None`` only when there is no anchor at all.
    """
    info: dict[str, object] = {}
    target = world.target_xyz(name)
    if target is not None and world.anchors is not None:
        info["look"] = point_camera_at(
            world, target, ik_check, config.look_candidates, config.look_z_range_m
        )
    anchor = None
    for _ in range(world.config.confirm_frames):
        deadline.check()
        world.perceive()
        anchor = world.anchor_of(name)
        snapshot = world.anchors
        if anchor is not None and snapshot is not None and anchor.last_seen >= snapshot.t:
            info["segment"] = "fresh"
            return anchor, info
    # open loop: with no fresh segment (a held item in front of the wrist camera, say) the
    # remembered anchor's last segment is used, as OK-Robot uses the view it has
    anchor = world.anchor_of(name)
    if anchor is not None:
        info["segment"] = "remembered"
    return anchor, info


class OKRobotGrasp(Primitive):
    """One grasp attempt chosen by OK-Robot's rule (mask filter, ``score - 0.1 angle**4``).

    The camera is first pointed at the target (as OK-Robot points its camera before the grasp
    image; the shared :func:`~anchor.primitives.look.point_camera_at`); the grasp frame is the
    first of up to ``confirm_frames`` frames (the agent's perception setting) in which the target
    is detected; proposals come from one call of the shared proposer on the target's segment in
    that frame, ranked by OK-Robot's rule (:func:`okrobot_grasp_ranking`). The first ranked
    proposal the hand can execute (the shared stack's detector-level collision and width checks
    and IK, :func:`~anchor.primitives.grasp.choose_executable`, without the agent's arm-link
    clearance) is executed once with the shared motion (:func:`~anchor.primitives.grasp.execute_grasp`:
    open, approach, close, lift, stow). Single frame, no temporal consistency (Eq. 11), no base
    refinement. Open loop like OK-Robot: the only checks are the gripper's own signals (closed on
    nothing: ``EMPTY_GRASP``; load lost while lifting: ``SLIP``); ``holding`` is not re-anchored
    (that is ANCHOR's physically anchored check).

    Args:
        config: Primitive settings (shared with the agent: offsets, timeouts).
        ik_check: ``f(T_armbase_ee) -> bool`` (the agent's IK check).
        okrobot: Baseline settings.
    """

    name = "grasp"
    arity = 1

    def __init__(
        self,
        config: PrimitiveConfig | None = None,
        ik_check: Callable[[Pose3], bool] | None = None,
        okrobot: OKRobotConfig | None = None,
    ) -> None:
        super().__init__(config)
        self.ik_check = ik_check if ik_check is not None else (lambda T: True)
        self.okrobot = OKRobotConfig() if okrobot is None else okrobot

    def execute(
        self, world: WorldModel, args: tuple[str, ...], deadline: Deadline, action: str
    ) -> PrimitiveResult:
        """Rank, check and execute one grasp of ``args[0]``."""
        (name,) = args
        cfg = self.config
        world.perceive()
        anchor, look = _look_and_segment(world, name, self.ik_check, self.okrobot, deadline)
        obs = world.observation
        if anchor is None or obs is None:
            return PrimitiveResult.failed(
                Failure(
                    FailureKind.TARGET_NOT_DETECTED,
                    action,
                    look,
                    f"{name!r} not detected in the grasp frame",
                    world.t_last,
                ),
                **look,
            )
        proposals = world.robot.propose(anchor.points_world)
        ranking = okrobot_grasp_ranking(
            proposals,
            anchor.points_world,
            obs.camera_pose,
            world.model.camera,
            angle_weight=self.okrobot.angle_weight,
        )
        info: dict[str, object] = {
            **look,
            "target_xyz": anchor.centroid.tolist(),
            "candidates": len(proposals),
            "in_mask": int(np.count_nonzero(ranking.in_mask)),
        }
        if ranking.best is None:
            return PrimitiveResult.failed(
                Failure(
                    FailureKind.NO_GRASP_CANDIDATE,
                    action,
                    info,
                    f"no grasp proposal inside the mask of {name!r}",
                    world.t_last,
                ),
                **info,
            )
        # the rank is OK-Robot's; the hand's feasibility checks (the collision and width checks
        # a grasp detector such as AnyGrasp makes, the arm's IK) and the motion are the shared
        # manipulation stack's, without the agent's arm-link clearance
        choice = choose_executable(
            world, anchor, proposals, [int(k) for k in ranking.order], self.ik_check, cfg
        )
        info.update(choice.counts())
        if choice.index is None or choice.T_grasp is None or choice.T_pre is None:
            return PrimitiveResult.failed(
                Failure(
                    FailureKind.IK_INFEASIBLE,
                    action,
                    {"tried": len(ranking.order), "blocked_by_obstacles": choice.blocked},
                    f"none of {len(ranking.order)} ranked grasps on {name!r} is collision-free "
                    "and passes the IK check",
                    world.t_last,
                ),
                **info,
            )
        k = choice.index
        world_grasp = world.arm_base() @ choice.T_grasp
        info.update(
            grasp_position=world_grasp.translation.tolist(),
            grasp_rotation=world_grasp.rotation.tolist(),
            grasp_score=float(ranking.scores[k]),
            grasp_angle_rad=float(ranking.angles_rad[k]),
        )
        failed = execute_grasp(
            world, name, choice.T_grasp, choice.T_pre, self.ik_check, cfg, deadline, action, info
        )
        if failed is not None:
            return failed
        world.held = name
        return PrimitiveResult.success(f"gripper loaded after lifting {name}", **info)


class OKRobotPlace(Primitive):
    """Release above OK-Robot's place point (:func:`okrobot_place_point`), top-down.

    Args:
        config: Primitive settings (shared with the agent).
        ik_check: ``f(T_armbase_ee) -> bool``.
        okrobot: Baseline settings.
    """

    name = "place"
    arity = 2

    def __init__(
        self,
        config: PrimitiveConfig | None = None,
        ik_check: Callable[[Pose3], bool] | None = None,
        okrobot: OKRobotConfig | None = None,
    ) -> None:
        super().__init__(config)
        self.ik_check = ik_check if ik_check is not None else (lambda T: True)
        self.okrobot = OKRobotConfig() if okrobot is None else okrobot

    def execute(
        self, world: WorldModel, args: tuple[str, ...], deadline: Deadline, action: str
    ) -> PrimitiveResult:
        """Place ``args[0]`` into ``args[1]``; success only when ``in`` is re-anchored."""
        item, container = args
        cfg = self.config
        world.perceive()
        reading = world.robot.gripper()
        if not gripper_loaded(world, reading):
            return PrimitiveResult.failed(
                Failure(
                    FailureKind.SLIP,
                    action,
                    {"width_m": reading.width_m, "current_a": reading.current_a},
                    f"{item!r} is no longer in the gripper",
                    world.t_last,
                )
            )
        box, look = _look_and_segment(world, container, self.ik_check, self.okrobot, deadline)
        if box is None:
            return PrimitiveResult.failed(
                Failure(
                    FailureKind.TARGET_NOT_DETECTED,
                    action,
                    look,
                    f"receptacle {container!r} not detected in the place frame",
                    world.t_last,
                ),
                **look,
            )
        # OK-Robot takes the place image with a head camera the carried item does not block;
        # the wrist camera's view past the held item shows a sliver of the receptacle, so the
        # place point comes from the receptacle as last seen with the hand empty, when known
        view = world.hand_empty_views.get(container) if isinstance(world, OKRobotWorld) else None
        if view is not None:
            box = view
            look["segment"] = "hand-empty view"
        pose = world.robot.pose()
        drop = okrobot_place_point(
            box.points_world, pose.xy, clearance_m=self.okrobot.place_clearance_m
        )
        info: dict[str, object] = {
            **look,
            "drop_position": drop.tolist(),
            "container_xyz": box.centroid.tolist(),
        }
        # the release motion is the shared stack's: top-down when the arm reaches, else the
        # approach pitched towards the point (a chassis-mounted arm rarely reaches 0.5 m out
        # top-down)
        chosen = choose_drop_pose(world, drop, self.ik_check, cfg)
        if chosen is None:
            return PrimitiveResult.failed(
                Failure(
                    FailureKind.IK_INFEASIBLE,
                    action,
                    info,
                    f"OK-Robot's place point above {container!r} fails the IK check",
                    world.t_last,
                ),
                **info,
            )
        T_pre, T_drop, pitch = chosen
        info["drop_pitch_rad"] = pitch
        robot = world.robot
        arm_failure = move_arm_through(
            world,
            (T_pre, T_drop),
            deadline,
            action,
            timeout_s=cfg.arm_timeout_s,
            info=info,
            home_on_failure=False,
        )
        if arm_failure is not None:
            return arm_failure
        robot.open_gripper()
        world.release()
        robot.move_to(T_pre, timeout_s=cfg.arm_timeout_s)
        robot.home(timeout_s=cfg.arm_timeout_s)
        state = world.refresh(cfg.confirm_frames)
        if state.holds("in", item, container):
            return PrimitiveResult.success(f"in {item} {container}", **info)
        evidence = state.why("in", item, container)
        note = evidence.note if evidence is not None else "no evidence"
        return PrimitiveResult.failed(
            Failure(
                FailureKind.PLACEMENT_MISS,
                action,
                {"note": note},
                f"in {item} {container} not re-anchored after release: {note}",
                world.t_last,
            ),
            **info,
        )


class OKRobotBaseline:
    """OK-Robot* (paper §IV-B): the agent's perception and navigation stack run open loop.

    A fixed script, no planner, no recovery: ``obj_find(item)``, ``obj_find(container)``,
    ``navigate(item)`` (OK-Robot's endpoint rule, no base refinement), ``grasp(item)`` (OK-Robot's
    ranking, one attempt), ``navigate(container)``, ``place(item, container)`` (OK-Robot's place
    point). The first failure terminates the episode (:class:`~anchor.recovery.NoRecoveryPolicy`).
    Both objects are localised before the robot picks anything up: OK-Robot looks the object and
    the receptacle up in the semantic memory it built before the task, and never searches with an
    item in the hand; here that memory is built by the shared exploration (``obj_find``), hand
    empty, so the held item cannot hide the receptacle from the wrist camera or slip during a
    search.
    The perception, world model, exploration, IK check and thresholds are the agent's own
    (built by an :class:`~anchor.agent.AnchorAgent` with recovery off), so only the navigation
    endpoint, the grasp choice, the place point and the missing recovery differ. The trace has the
    agent's format, so :func:`anchor.trace.metrics` applies unchanged.

    Adaptations to this platform, each documented where it lives: the endpoint rule sees the
    shared grid plus OK-Robot's point-cloud obstacle map (:class:`OKRobotWorld`); OK-Robot's
    memory keeps an object's last anchor after the tracker expires it
    (:meth:`OKRobotWorld.anchor_of`); before the grasp and place images the wrist camera is
    pointed at the object (:func:`look_pose`, OK-Robot points its head camera); the place point
    comes from the receptacle as last seen with the hand empty (the carried item blocks the
    wrist camera's view, not OK-Robot's head camera's); the grasp is checked only by the
    gripper's own signals (open loop).

    Args:
        robot: The robot.
        config: Baseline settings.
        agent_config: The agent configuration whose stack is shared (recovery is forced off).
        scene_graph_factory: As for :class:`~anchor.agent.AnchorAgent`.
        ik_check: As for :class:`~anchor.agent.AnchorAgent` (default: the arm model's IK).
        thresholds: Predicate thresholds (default: the agent's).
    """

    def __init__(
        self,
        robot: Robot,
        config: OKRobotConfig | None = None,
        *,
        agent_config: AgentConfig | None = None,
        scene_graph_factory: Callable[[], SceneGraph] | None = None,
        ik_check: Callable[[Pose3], bool] | None = None,
        thresholds: Thresholds | None = None,
    ) -> None:
        from anchor.agent import AgentConfig as _AgentConfig
        from anchor.agent import AnchorAgent

        self.config = OKRobotConfig() if config is None else config
        base = _AgentConfig() if agent_config is None else agent_config
        self.agent = AnchorAgent(
            robot,
            config=dataclasses.replace(base, hierarchical_recovery=False),
            scene_graph_factory=scene_graph_factory,
            ik_check=ik_check,
            thresholds=thresholds,
        )
        self.robot = robot

    def script(self, item: str, container: str) -> list[tuple[str, tuple[str, ...]]]:
        """The fixed action sequence (primitive name, arguments)."""
        return [
            ("obj_find", (item,)),
            ("obj_find", (container,)),
            ("navigate", (item,)),
            ("grasp", (item,)),
            ("navigate", (container,)),
            ("place", (item, container)),
        ]

    def primitives(self) -> dict[str, Primitive]:
        """The primitives of the script (``obj_find`` is the agent's)."""
        prim_cfg = self.agent.config.primitives
        ik = self.agent.ik_check()
        return {
            "obj_find": ObjFindPrimitive(prim_cfg),
            "navigate": OKRobotNavigate(prim_cfg, self.config),
            "grasp": OKRobotGrasp(prim_cfg, ik, self.config),
            "place": OKRobotPlace(prim_cfg, ik, self.config),
        }

    def run(self, instruction: str) -> EpisodeResult:
        """Run one episode of the script; failures end it (statuses, never exceptions)."""
        from anchor.agent import EpisodeResult, EpisodeStatus
        from anchor.predicates.evaluator import PredicateEvaluator
        from anchor.primitives.guard import GuardedRobot
        from anchor.recovery.policy import NoRecoveryPolicy, TerminationCause
        from anchor.trace import STAGES, TraceRecord, stage_of

        start = time.monotonic()
        agent = self.agent
        episode = f"okrobot-{self.config.seed}"
        spec = agent.generator.generate(instruction)
        goal = sorted(a for a in spec.goal if a.predicate == "in")
        if not goal:
            raise AnchorValueError(
                f"OK-Robot* runs pick-and-place tasks; {instruction!r} has no (in item container)"
            )
        item, container = goal[0].args
        guarded = GuardedRobot(self.robot, agent.config.adapter_timeouts)
        world = OKRobotWorld(
            guarded,
            spec,
            PredicateEvaluator(agent.thresholds, agent.shell),
            tracker_config=agent.thresholds.tracker_config(),
            scene_graph=None if agent.scene_graph_factory is None else agent.scene_graph_factory(),
            config=agent.config.primitives,
            okrobot=self.config,
        )
        prims = self.primitives()
        policy = NoRecoveryPolicy()
        steps = self.script(item, container)
        plan = tuple("(" + " ".join((n, *a)) + ")" for n, a in steps)
        records: list[TraceRecord] = []
        status, reason, success = EpisodeStatus.SUCCEEDED, "script completed", True
        for index, (name, args) in enumerate(steps):
            t0 = time.monotonic()
            state = world.refresh(1)
            t_obs = time.monotonic()
            timeout = (
                self.config.find_timeout_s if name == "obj_find" else self.config.step_timeout_s
            )
            result = prims[name].run(world, args, timeout)
            t_end = time.monotonic()
            decision = None
            if result.failure is not None:
                decision = policy.decide(result.failure)
            records.append(
                TraceRecord.cycle_record(
                    episode,
                    index,
                    state.t,
                    state,
                    plan=plan[index:],
                    mode="script",
                    action=plan[index],
                    outcome="succeeded" if result.ok else "failed",
                    failure=result.failure,
                    decision=decision,
                    timings={
                        "perceive_s": t_obs - t0,
                        "plan_s": 0.0,
                        "execute_s": t_end - t_obs,
                        "cycle_s": t_end - t0,
                    },
                    geometry=dict(result.geometry),
                    wall=t_end - start,
                )
            )
            if result.failure is not None:
                success = False
                cause = None if decision is None else decision.cause
                status = (
                    EpisodeStatus.TARGET_MISSING
                    if cause is TerminationCause.TARGET_MISSING
                    else EpisodeStatus.TERMINATED_ON_FAILURE
                )
                reason = f"{plan[index]}: {result.failure.kind.value}: {result.failure.message}"
                break
        wall = time.monotonic() - start
        t_first, t_last = world.t_first, world.t_last
        robot_time = t_last - t_first if math.isfinite(t_first) and math.isfinite(t_last) else 0.0
        t_end_robot = t_last if math.isfinite(t_last) else 0.0
        final_atoms = records[-1].atoms if records else ()
        end = TraceRecord(
            "end",
            episode,
            len(records),
            t_end_robot,
            atoms=final_atoms,
            status=status.value,
            success=success,
            wall=wall,
            note=reason,
        )
        stages: dict[str, bool | None] = {}
        for stage in STAGES:
            done = [r.outcome == "succeeded" for r in records if stage_of(r.action) == stage]
            stages[stage] = all(done) if done else None
        return EpisodeResult(
            success,
            status,
            reason,
            len(records),
            len(records),
            robot_time,
            wall,
            (*records, end),
            MappingProxyType(stages),
            spec,
            final_atoms,
            episode,
        )
