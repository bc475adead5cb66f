"""OK-Robot's navigation map: 0.1 m cells from the point cloud, inflated by the robot's footprint.

Reproduces ``ok-robot-navigation/a_star/map_util.py::get_occupancy_map_from_dataset`` (a cell is
occupied when observed points in the obstacle height band fall in it; every occupied cell blocks
the square of ``occ_avoid = ceil(occ_avoid_radius / resolution)`` cells about it; a never-observed
cell is not navigable in the "conservative" map) and the height band of
``ok-robot-navigation/path_planning.py::main`` (floor to floor + 1.5 m). The code is written from
those rules, not copied.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from anchor.errors import AnchorValueError
from anchor.geometry import AABB, FloatArray, as_points
from anchor.world.occupancy import OccupancyGrid

__all__ = [
    "FREE",
    "OCCUPIED",
    "UNKNOWN",
    "OccupancyArray",
    "blocked_cells",
    "cell_centres",
    "inflation_cells_for",
    "obstacle_cells",
    "occupancy_array_from_grid",
    "with_obstacle_points",
]

FREE = 0
"""Cell code: observed free."""
OCCUPIED = 1
"""Cell code: observed occupied."""
UNKNOWN = -1
"""Cell code: never observed (OK-Robot treats it as occupied)."""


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


def inflation_cells_for(radius_m: float, resolution_m: float) -> int:
    """OK-Robot's ``occ_avoid``: the inflation radius in whole cells, ``ceil(radius / resolution)``.

    ``ok-robot-navigation/a_star/path_planner.py::PathPlanner.__init__`` with
    ``occ_avoid_radius`` (0.2 m for the Stretch in ``configs/path.yaml``; here the robot's own
    footprint radius).
    """
    if not (math.isfinite(radius_m) and radius_m >= 0.0):
        raise AnchorValueError(
            f"inflation radius must be a finite length >= 0 [m], got {radius_m!r}"
        )
    if not (math.isfinite(resolution_m) and resolution_m > 0.0):
        raise AnchorValueError(f"resolution_m must be a positive length [m], got {resolution_m!r}")
    return math.ceil(radius_m / resolution_m - 1e-9)


def blocked_cells(grid: OccupancyArray, inflation_cells: int = 2) -> NDArray[np.bool_]:
    """Cells OK-Robot will not stand in.

    Occupied cells dilated by the ``(2k+1) x (2k+1)`` square of ``k = inflation_cells``, plus
    every unknown cell (``map_util.get_occupancy_map_from_dataset`` with ``conservative=True``;
    upstream's slice ``[i - k : i + k]`` stops one cell short on the high side, a slicing
    artefact; the square here is symmetric).
    """
    if inflation_cells < 0:
        raise AnchorValueError(f"inflation_cells must be >= 0, got {inflation_cells}")
    occupied = grid.cells == OCCUPIED
    if inflation_cells > 0 and occupied.any():
        side = 2 * inflation_cells + 1
        occupied = ndimage.binary_dilation(occupied, structure=np.ones((side, side), dtype=bool))
    return np.asarray(occupied | (grid.cells == UNKNOWN))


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
