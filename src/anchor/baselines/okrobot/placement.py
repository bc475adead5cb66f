"""OK-Robot's place point on a receptacle.

Reproduces ``ok-robot-manipulation/src/anygrasp_manipulation/object_handler.py::ObjectHandler.place``:
the median of the receptacle's distinct 1 cm floor-plane cells, at the top height of the points
within 0.1 m across the line of sight and no farther than the median, plus 0.1 m. The code is
written from that rule, not copied.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from anchor.baselines.okrobot.navigation_map import _xy
from anchor.errors import AnchorValueError
from anchor.geometry import FloatArray, as_points

__all__ = ["okrobot_place_point"]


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
