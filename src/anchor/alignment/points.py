"""The obstacle point sets of J_shell and J_chassis: split, crop and merge (see ``cost.py``)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from anchor.alignment.config import RefinerConfig
from anchor.alignment.quadrics import _ShellGeometry
from anchor.errors import AnchorValueError
from anchor.geometry import FloatArray, as_points
from anchor.types import FootprintBox

_BRUTE_FORCE_PAIRS = 65536
"""Up to this many (near cloud point, target point) pairs the target test is brute force."""


@dataclass(frozen=True, slots=True)
class CropRegion:
    """Where the candidate chassis origins may lie: a disc in the floor plane (world frame)."""

    center_xy: tuple[float, float]
    """Disc centre (x, y) [m], world frame."""
    radius_m: float
    """Disc radius [m]; every candidate chassis origin is within it."""


def _weighted_voxels(
    points: FloatArray, weights: FloatArray, voxel_m: float, planar: bool = False
) -> tuple[FloatArray, FloatArray]:
    """Weighted voxel centroids: one point per occupied voxel carrying the summed weight.

    Voxels come out in increasing order of their linear key (one sort, then segment sums).
    ``planar``: merge in floor-plane cells instead (the points' z ignored, the centroids at
    z = 0), the same as voxels of the points with z set to 0. Weights must be > 0.
    """
    w_in = np.asarray(weights, dtype=np.float64)
    if points.shape[0] == 0:
        if planar:
            points = points.copy()
            points[:, 2] = 0.0
        return points, w_in
    rows = 2 if planar else 3
    # Column-major copy: numpy's axis-0 reductions of an (N, 3) array are ~30x slower.
    cols = np.ascontiguousarray(points[:, :rows].T)
    q = cols * (1.0 / voxel_m)
    q -= np.floor(q.min(axis=1))[:, None]
    idx = q.astype(np.int64)  # q >= 0: truncation is floor
    dims = [int(v) + 1 for v in idx.max(axis=1)]
    n_keys = math.prod(dims)  # Python ints: no overflow
    if n_keys >= 2**62:  # keys would overflow int64: sort the voxel indices lexicographically
        order = np.lexsort(idx[::-1])
        srt = np.take(idx, order, axis=1)
        change = np.any(srt[:, 1:] != srt[:, :-1], axis=0)
        start = np.flatnonzero(np.concatenate(([True], change)))
        wp = w_in.take(order)
        w = np.add.reduceat(wp, start)
        sums = np.add.reduceat(np.take(cols, order, axis=1) * wp, start, axis=1)
        sums /= w
    else:
        keys = idx[0] * dims[1] + idx[1]
        if not planar:
            keys *= dims[2]
            keys += idx[2]
        if n_keys <= 4 * keys.size + 4096:
            # Few possible voxels: sum by key directly (no sort), keep the occupied ones (the
            # weights are > 0, so a voxel is occupied exactly when its weight sum is).
            w_all = np.bincount(keys, weights=w_in, minlength=n_keys)
            occupied = np.flatnonzero(w_all)
            w = np.asarray(w_all.take(occupied), dtype=np.float64)
            out = np.zeros((occupied.size, 3))
            for axis in range(rows):
                sums = np.bincount(keys, weights=cols[axis] * w_in, minlength=n_keys)
                out[:, axis] = sums.take(occupied) / w
            return out, w
        order = np.argsort(keys)
        k = keys.take(order)
        start = np.flatnonzero(np.concatenate(([True], k[1:] != k[:-1])))
        wp = w_in.take(order)
        w = np.add.reduceat(wp, start)
        sums = np.add.reduceat(np.take(cols, order, axis=1) * wp, start, axis=1)
        sums /= w
    out = np.zeros((w.size, 3))
    out[:, :rows] = sums.T
    return out, w


VoxelMerge = Callable[[FloatArray, FloatArray, float, bool], tuple[FloatArray, FloatArray]]
"""A function with the signature and results of :func:`_weighted_voxels`."""


def _merge_points(
    shell_local: FloatArray,
    shell_w: FloatArray,
    chassis_local: FloatArray,
    chassis_w: FloatArray,
    voxel_m: float | None,
    chassis_pixel_m: float | None,
    voxels: VoxelMerge | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The coarse point sets: J_shell points in voxels, J_chassis points in floor cells.

    ``voxels``: the merge to use (default :func:`_weighted_voxels`; the numba backend passes
    its compiled twin, which gives the same arrays).
    """
    merge = _weighted_voxels if voxels is None else voxels
    if voxel_m is not None:
        shell_local, shell_w = merge(shell_local, shell_w, voxel_m, False)
    if chassis_pixel_m is not None:  # J_chassis ignores height: merge on the floor plane
        chassis_local, chassis_w = merge(chassis_local, chassis_w, chassis_pixel_m, True)
    elif voxel_m is not None:
        chassis_local, chassis_w = merge(chassis_local, chassis_w, voxel_m, False)
    return shell_local, shell_w, chassis_local, chassis_w


def _vector3(name: str, value: ArrayLike) -> FloatArray:
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise AnchorValueError(f"{name} must be 3 numbers, got {value!r}") from exc
    if arr.shape != (3,) or not np.isfinite(arr).all():
        raise AnchorValueError(f"{name} must be 3 finite numbers [m], got {arr.tolist()}")
    return arr


@dataclass(frozen=True, slots=True, eq=False)
class PreparedCloud:
    """The obstacle split of one cloud for one target (module docstring), reusable across stages."""

    target_world: FloatArray
    """Target position ``(3,)`` [m], world frame (the local origin)."""
    approach_world: FloatArray
    """Unit approach direction ``(3,)``, world frame."""
    shell_local: FloatArray
    """J_shell candidate points ``(N, 3)`` relative to the target [m]."""
    chassis_local: FloatArray
    """J_chassis candidate points ``(M, 3)`` relative to the target [m]."""
    normalizer: float
    """|P|: obstacle count (>= 1)."""
    stats: dict[str, int]
    """Point counts: cloud, floor, target, obstacles, support."""


def _validated(
    target_world: ArrayLike, approach_world: ArrayLike, cloud_world: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The target ``(3,)``, the unit approach ``(3,)`` and the cloud ``(N, 3)``, validated."""
    target = _vector3("target_world", target_world)
    approach = _vector3("approach_world", approach_world)
    norm = math.sqrt(float(approach @ approach))  # = np.linalg.norm, without its wrapper
    if norm <= 1e-12:
        raise AnchorValueError(
            f"approach_world must be a non-zero direction, got {approach.tolist()}"
        )
    cloud = as_points(cloud_world, "cloud_world", allow_empty=False)
    return target, approach / norm, cloud


def _near_target_limit(own_local: FloatArray, tolerance_m: float) -> float:
    """Squared distance [m^2] beyond which a cloud point cannot lie on the target's points."""
    reach = float(np.sqrt(np.max(np.sum(own_local * own_local, axis=1))))
    return (reach + tolerance_m) ** 2


def prepare_cloud(
    target_world: ArrayLike,
    approach_world: ArrayLike,
    cloud_world: ArrayLike,
    config: RefinerConfig | None = None,
    *,
    target_points_world: ArrayLike | None = None,
) -> PreparedCloud:
    """Validate the inputs and split the cloud into the J_shell and J_chassis point sets.

    Raises:
        AnchorValueError: NaN/empty/malformed cloud, non-finite target, zero approach vector.
    """
    if config is None:
        config = RefinerConfig()
    target, unit_approach, cloud = _validated(target_world, approach_world, cloud_world)
    n_cloud = cloud.shape[0]
    # Masks via np.compress on (N, 3) rows and column arithmetic: boolean row indexing and
    # per-row einsum/hypot are several times slower in numpy.
    above_floor = cloud[:, 2] >= config.ground_clearance_m
    local = cloud.compress(above_floor, axis=0)
    for k in range(3):  # column by column: a (3,) broadcast over (N, 3) runs N loops of 3
        local[:, k] -= target[k]
    lx, ly, lz = local[:, 0], local[:, 1], local[:, 2]
    horiz_d2 = lx * lx + ly * ly
    if target_points_world is not None:
        own = as_points(target_points_world, "target_points_world") - target
        is_target = np.zeros(local.shape[0], dtype=bool)
        if own.shape[0] > 0 and local.shape[0] > 0:
            # Only points near the target can lie on it: query those.
            d2 = horiz_d2 + lz * lz
            limit = _near_target_limit(own, config.target_points_tolerance_m)
            near = np.flatnonzero(d2 <= limit)
            tol = config.target_points_tolerance_m
            if 0 < near.size * own.shape[0] <= _BRUTE_FORCE_PAIRS:
                # Few pairs: all squared distances at once (cheaper than building a tree; the
                # same test, squared distance < tol^2, summed over x, y, z in order).
                d2_pairs = cdist(local.take(near, axis=0), own, "sqeuclidean")
                is_target[near] = d2_pairs.min(axis=1) < tol * tol
            elif near.size:
                dist, _ = cKDTree(own).query(
                    local.take(near, axis=0), k=1, distance_upper_bound=tol
                )
                is_target[near] = np.isfinite(dist)
    else:
        is_target = horiz_d2 + lz * lz <= config.target_radius_m**2
    keep = ~is_target
    low = local[:, 2] + target[2] <= config.chassis_height_m
    on_floor = bool(np.any(is_target)) and (
        float(np.min(lz[is_target])) + target[2] <= config.floor_object_max_z_m
    )
    # the gripper reaches into the target, the body must not stand on it: the points of a
    # target standing on the floor (a box, a basket) count for J_chassis and the footprint
    # check (one on a table is kept off by the table)
    chassis_local = local.compress(low if on_floor else (low & keep), axis=0)
    local = local.compress(keep, axis=0)
    horiz_d2 = horiz_d2.compress(keep)
    lz = local[:, 2]
    support = (
        (horiz_d2 <= config.support_radius_m**2) & (lz <= 0.0) & (lz >= -config.support_depth_m)
    )
    stats = {
        "cloud": n_cloud,
        "floor": int(n_cloud - np.count_nonzero(above_floor)),
        "target": int(np.count_nonzero(is_target)),
        "obstacles": int(local.shape[0]),
        "support": int(np.count_nonzero(support)),
    }
    return PreparedCloud(
        target_world=target,
        approach_world=unit_approach,
        shell_local=local.compress(~support, axis=0),
        chassis_local=chassis_local,
        normalizer=float(max(local.shape[0], 1)),
        stats=stats,
    )


def _crop_constants(
    region: CropRegion,
    target: FloatArray,
    outer: _ShellGeometry,
    footprint_radius_m: float,
    alpha: float,
    chassis_sharpness: float,
    delta_m: float,
    crop_epsilon: float,
    footprint_box: FootprintBox | None = None,
) -> tuple[float, float, float, float, float, float, float]:
    """The constants of :func:`_crop_masks` for ``region``.

    ``(cx, cy, pad, lam, dz_off, shell_limit, chassis_limit2)``: the region centre relative to
    the target [m], its radius plus the outer ellipsoid's horizontal centre offset [m], the
    ellipsoid's smallest eigenvalue, its height offset [m], and the J_shell / J_chassis limits.

    Raises:
        AnchorValueError: A non-finite region or a negative radius.
    """
    cx = float(region.center_xy[0]) - float(target[0])
    cy = float(region.center_xy[1]) - float(target[1])
    rad = float(region.radius_m)
    if not (math.isfinite(cx) and math.isfinite(cy) and math.isfinite(rad) and rad >= 0.0):
        raise AnchorValueError(f"region must be finite with radius >= 0, got {region}")
    log_eps = math.log(1.0 / crop_epsilon)
    # J_shell: sigma(alpha (1 - d_out)) < exp(alpha (1 - d_out)) <= eps once
    # d_out >= 1 + ln(1/eps)/alpha; d_out >= lambda_min |u|^2 with |u_xy| >= rho_min - |c_xy|.
    c_xy = float(np.hypot(outer.center[0], outer.center[1]))
    dz_off = float(target[2]) - float(outer.center[2])
    # J_chassis: softplus(beta (R - rho)) < exp(beta (R - rho)) <= eps once
    # rho >= R + ln(1/eps)/beta.
    reach_c = footprint_radius_m + delta_m + log_eps / chassis_sharpness
    if footprint_box is not None:  # the hard check needs every point the rectangle can cover
        reach_c = max(reach_c, footprint_box.circumradius_m)
    return (
        cx,
        cy,
        rad + c_xy,
        float(outer.lambda_min),
        dz_off,
        1.0 + log_eps / alpha,
        (reach_c + rad) ** 2,
    )


def _crop_masks(
    shell_local: FloatArray,
    chassis_local: FloatArray,
    region: CropRegion,
    target: FloatArray,
    outer: _ShellGeometry,
    footprint_radius_m: float,
    alpha: float,
    chassis_sharpness: float,
    delta_m: float,
    crop_epsilon: float,
    footprint_box: FootprintBox | None = None,
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Which J_shell / J_chassis points can contribute more than ``crop_epsilon`` in ``region``."""
    cx, cy, pad, lam, dz_off, shell_limit, chassis_limit2 = _crop_constants(
        region,
        target,
        outer,
        footprint_radius_m,
        alpha,
        chassis_sharpness,
        delta_m,
        crop_epsilon,
        footprint_box,
    )
    dx, dy = shell_local[:, 0] - cx, shell_local[:, 1] - cy
    rho_min = np.sqrt(dx * dx + dy * dy)
    rho_min -= pad
    np.maximum(rho_min, 0.0, out=rho_min)
    dz = shell_local[:, 2] + dz_off
    shell_keep = lam * (rho_min * rho_min + dz * dz) < shell_limit
    dx, dy = chassis_local[:, 0] - cx, chassis_local[:, 1] - cy
    chassis_keep = dx * dx + dy * dy < chassis_limit2
    return shell_keep, chassis_keep
