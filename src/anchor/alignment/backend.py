"""The refinement's backends: numpy (the reference) or numba-compiled loops (the ``fast`` extra).

``RefinerConfig.backend`` picks one: ``"numpy"`` (the vectorised kernel and swarm every number
in the project's reports was measured with), ``"numba"`` (:mod:`anchor.alignment._jit`: the
kernel, the swarm iterations, the polish, the cloud split, the annulus crop with the points'
features and stage 1's voxel merge compiled, the last three giving the numpy arrays bit for bit;
``pip install 'anchor-robotics[fast]'``) or ``"auto"``, which is ``"numpy"``. The compiled
kernel agrees with the numpy one to float32 rounding, not bit for bit, so a comparison inside a
swarm or the polish can go the other way on some scenes (``benchmarks/bench_alignment.py``
counts them: 1 of 171 benchmark scenes, 5 mm apart), and it does not become the default
silently. Without an occupancy grid (and with ``stage2_basins = 1``) stage 1, the re-ranking,
stage 2 and the polish run as one compiled call (:func:`compiled_stages`); with a grid the
swarms call the compiled kernel from the Python loop (the grid's ``footprint_free`` is Python).
The float64 scoring of the result is numpy in both.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anchor.alignment.config import RefinerConfig
from anchor.alignment.cost import Objective, _objective
from anchor.alignment.kernel import FusedKernel
from anchor.alignment.points import (
    _BRUTE_FORCE_PAIRS,
    CropRegion,
    PreparedCloud,
    _crop_constants,
    _near_target_limit,
    _validated,
    _weighted_voxels,
    prepare_cloud,
)
from anchor.alignment.pso import ParticleSwarm, PSOResult, StopReason
from anchor.alignment.quadrics import _chassis_frame_shell
from anchor.errors import AnchorValueError, require
from anchor.geometry import FloatArray, Pose3, as_points
from anchor.reachability.shell import DualEllipsoidShell
from anchor.types import FootprintBox

__all__ = [
    "BACKENDS",
    "Backend",
    "compiled_evaluator",
    "compiled_minimize",
    "compiled_objective",
    "compiled_polish",
    "compiled_prepare",
    "compiled_stages",
    "compiled_voxels",
    "load_jit",
    "numba_available",
    "resolve",
]

Backend = Literal["auto", "numpy", "numba"]
"""The values of ``RefinerConfig.backend``."""
BACKENDS: tuple[str, ...] = ("auto", "numpy", "numba")


def numba_available() -> bool:
    """Whether numba can be imported (the ``fast`` extra is installed)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def load_jit() -> ModuleType:
    """The compiled module :mod:`anchor.alignment._jit` (compiles or loads its cache on first use).

    Raises:
        AnchorDependencyError: numba is not installed; the message names the ``fast`` extra.
    """
    require("numba", "fast")
    from anchor.alignment import _jit

    return _jit


def resolve(backend: str) -> str:
    """``"numpy"`` or ``"numba"`` for a ``RefinerConfig.backend`` value (``"auto"``: numpy)."""
    if backend not in BACKENDS:
        raise AnchorValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    return "numba" if backend == "numba" else "numpy"


_LANES = 16
"""Point sets are padded to a multiple of this (the compiled loops' vector width x unroll), with
zero-weight points far from every pose: no scalar remainder loop, the same sums."""
_FAR_M = 1.0e3
"""Where the padding points sit [m] (local frame): they contribute exactly 0 and never hit."""
_SHELL_FAR = np.array([_FAR_M**2, 0.0, 0.0, 0.0, 0.0, 0.0, _FAR_M, 0.0, 0.0, 1.0])
"""The J_shell features of a padding point."""
_CHASSIS_FAR = np.array([_FAR_M**2, _FAR_M, 0.0, 1.0])
"""The J_chassis features of a padding point."""


def _padded(features: FloatArray, weights: FloatArray, far: FloatArray) -> tuple[Any, Any]:
    """``(F, N)`` features and ``(N,)`` weights as float32, padded with ``far`` columns."""
    n = features.shape[1]
    size = -(-n // _LANES) * _LANES
    feat = np.empty((features.shape[0], size), dtype=np.float32)
    feat[:, :n] = features
    feat[:, n:] = far[:, None]
    w = np.zeros(size, dtype=np.float32)
    w[:n] = weights
    return feat, w


def kernel_params(obj: FusedKernel) -> tuple[Any, ...]:
    """The constants :func:`anchor.alignment._jit.fused_cost` reads, from a float32 objective.

    Computed once per objective (kept on it).
    """
    cached: tuple[Any, ...] | None = getattr(obj, "_jit_params", None)
    if cached is not None:
        return cached
    if obj.dtype != np.dtype(np.float32):
        raise AnchorValueError(
            f"the compiled kernel runs in float32, got an objective in {obj.dtype}"
        )
    box = obj.footprint_box
    bounds = np.zeros(0) if box is None else np.array([box.x_min, box.x_max, box.y_min, box.y_max])
    pts = obj._chassis_pts
    cxy = np.ascontiguousarray(pts[:, :2].T) if box is not None else np.zeros((2, 0))
    align = obj._k_align if obj._d_ee is not None else -1
    w_a, w_s, w_c, _ = obj.weights
    nz_k, nz_m = np.nonzero(obj._fused_map_t)  # the map is sparse (~60-150 of 27 x 36)
    sfeat, swf = _padded(obj._shell_feat, obj._shell_wf, _SHELL_FAR)
    cfeat, cwf = _padded(obj._chassis_feat, obj._chassis_wf, _CHASSIS_FAR)
    params = (
        float(obj._origin[0]),
        float(obj._origin[1]),
        nz_k,
        nz_m,
        np.ascontiguousarray(obj._fused_map_t[nz_k, nz_m]),
        obj._fused_map_t.shape[0],
        np.array([obj._n_geom, obj._k_chassis, obj._k_reach, align], dtype=np.int64),
        np.ascontiguousarray(obj._reach_w, dtype=np.float64),
        np.array([w_a, w_s, w_c]),
        sfeat,
        swf,
        cfeat,
        cwf,
        np.array([obj._rho_clip, obj._beta_r, obj._beta_rb2], dtype=np.float32),
        bounds,
        cxy,
    )
    obj._jit_params = params  # type: ignore[attr-defined]
    return params


def compiled_prepare(
    target_world: ArrayLike,
    approach_world: ArrayLike,
    cloud_world: ArrayLike,
    config: RefinerConfig,
    *,
    target_points_world: ArrayLike | None = None,
) -> PreparedCloud:
    """:func:`~anchor.alignment.points.prepare_cloud` with the split compiled (the same arrays).

    Falls back to the numpy split in the case it answers with a k-d tree (many target points
    near many cloud points).

    Raises:
        AnchorValueError: As :func:`~anchor.alignment.points.prepare_cloud`.
    """
    jit = load_jit()
    target, approach, cloud = _validated(target_world, approach_world, cloud_world)
    own = np.zeros((0, 3))
    limit = 0.0
    if target_points_world is not None:
        own = as_points(target_points_world, "target_points_world") - target
        if own.shape[0]:
            limit = _near_target_limit(own, config.target_points_tolerance_m)
    tol = config.target_points_tolerance_m
    shell, chassis, counts = jit.split_cloud(
        cloud,
        target,
        np.ascontiguousarray(own),
        target_points_world is not None,
        limit,
        tol * tol,
        config.target_radius_m**2,
        config.ground_clearance_m,
        config.chassis_height_m,
        config.floor_object_max_z_m,
        config.support_radius_m**2,
        config.support_depth_m,
        _BRUTE_FORCE_PAIRS,
    )
    if counts[0] < 0:
        return prepare_cloud(
            target, approach, cloud, config, target_points_world=target_points_world
        )
    n_floor, n_target, n_obstacles, n_support = (int(c) for c in counts)
    return PreparedCloud(
        target_world=target,
        approach_world=approach,
        shell_local=shell,
        chassis_local=chassis,
        normalizer=float(max(n_obstacles, 1)),
        stats={
            "cloud": int(cloud.shape[0]),
            "floor": n_floor,
            "target": n_target,
            "obstacles": n_obstacles,
            "support": n_support,
        },
    )


def compiled_objective(
    prepared: PreparedCloud,
    shell: DualEllipsoidShell,
    T_base_armbase: Pose3,
    footprint_radius_m: float,
    config: RefinerConfig,
    region: CropRegion,
    footprint_box: FootprintBox | None,
) -> Objective:
    """:func:`~anchor.alignment.build_objective` of ``prepared`` cropped to ``region``, compiled.

    The crop and the points' features in one compiled pass (the same arrays); full resolution,
    kernel dtype ``config.dtype``.
    """
    jit = load_jit()
    outer, _ = _chassis_frame_shell(shell, T_base_armbase)
    consts = _crop_constants(
        region,
        prepared.target_world,
        outer,
        footprint_radius_m,
        config.alpha,
        config.chassis_sharpness,
        config.delta_m,
        config.crop_epsilon,
        footprint_box,
    )
    _, _, shell_pts, chassis_pts, sfeat, cfeat = jit.crop_features(
        prepared.shell_local, prepared.chassis_local, consts
    )
    return _objective(
        prepared,
        shell,
        T_base_armbase,
        float(footprint_radius_m),
        config,
        shell_pts,
        np.ones(shell_pts.shape[0]),
        chassis_pts,
        np.ones(chassis_pts.shape[0]),
        region,
        np.dtype(config.dtype).type,
        footprint_box,
        (sfeat, cfeat),
    )


_MAX_KEYS = 1 << 24
"""Voxel keys up to which :func:`compiled_voxels` sums in a dense table (16 M: 128 MB per
coordinate; the numpy merge's own limit, ``4 N + 4096``, is far below it for real clouds)."""


def compiled_voxels(
    points: FloatArray, weights: FloatArray, voxel_m: float, planar: bool
) -> tuple[FloatArray, FloatArray]:
    """:func:`anchor.alignment.points._weighted_voxels` compiled (the same arrays).

    Falls back to the numpy function in its sorting cases.
    """
    jit = load_jit()
    pts = np.ascontiguousarray(points, dtype=np.float64)
    w = np.ascontiguousarray(weights, dtype=np.float64)
    out, w_out, ok = jit.weighted_voxels(pts, w, float(voxel_m), bool(planar), _MAX_KEYS)
    if not ok:
        return _weighted_voxels(points, weights, voxel_m, planar)
    return out, w_out


def compiled_evaluator(
    obj: FusedKernel, polar: bool = False, infeasible_cost: float = 0.0
) -> Callable[[FloatArray], FloatArray]:
    """:meth:`FusedKernel.evaluator` on the compiled kernel (same rows, same meaning)."""
    if not (math.isfinite(infeasible_cost) and infeasible_cost >= 0.0):
        raise AnchorValueError(f"infeasible_cost must be finite and >= 0, got {infeasible_cost}")
    jit = load_jit()
    kp = kernel_params(obj)

    def cost(X: FloatArray) -> FloatArray:
        x = np.ascontiguousarray(X, dtype=np.float64)
        out = np.empty(x.shape[0])
        jit.fused_cost(x, polar, kp, float(infeasible_cost), out)
        return out

    return cost


def compiled_minimize(
    swarm: ParticleSwarm,
    obj: FusedKernel,
    lower: FloatArray,
    upper: FloatArray,
    *,
    polar: bool = False,
    infeasible_cost: float = 0.0,
    periodic_dims: Sequence[int] = (),
    seed: np.random.Generator,
    init: FloatArray | None = None,
) -> PSOResult:
    """:meth:`ParticleSwarm.minimize` of ``obj`` with the compiled loop (same random draws)."""
    jit = load_jit()
    start = swarm._start(lower, upper, periodic_dims, seed, init)
    x0 = start.x0.copy()
    lo, hi = start.lo, start.hi
    for k in range(lo.size):
        if start.periodic[k]:
            x0[:, k] = lo[k] + np.mod(x0[:, k] - lo[k], hi[k] - lo[k])
        else:
            np.maximum(x0[:, k], lo[k], out=x0[:, k])
            np.minimum(x0[:, k], hi[k], out=x0[:, k])
    out = jit.swarm(
        kernel_params(obj),
        polar,
        float(infeasible_cost),
        np.ascontiguousarray(x0),
        np.ascontiguousarray(start.v0),
        np.ascontiguousarray(start.draws),
        lo,
        hi,
        start.periodic,
        np.array([swarm.inertia_start, swarm.inertia_end]),
        float(swarm.velocity_clamp),
        int(swarm.patience),
        float(swarm.tolerance),
    )
    return _pso_result(swarm, out)


def compiled_polish(
    obj: FusedKernel,
    infeasible_cost: float,
    x0: FloatArray,
    cost0: float,
    lo: FloatArray,
    hi: FloatArray,
    rounds: int,
    step: FloatArray,
    stencil: FloatArray,
) -> tuple[FloatArray, float, int]:
    """The refiner's compass polish (``refine._polish``) on the compiled kernel."""
    jit = load_jit()
    x, c = jit.polish(
        kernel_params(obj),
        float(infeasible_cost),
        np.asarray(x0, dtype=np.float64),
        float(cost0),
        lo,
        hi,
        int(rounds),
        np.asarray(step, dtype=np.float64),
        stencil,
    )
    return x, float(c), stencil.shape[0] * rounds


def compiled_stages(
    swarm1: ParticleSwarm,
    swarm2: ParticleSwarm,
    coarse: FusedKernel,
    full: Objective,
    lo1: FloatArray,
    hi1: FloatArray,
    periodic1: Sequence[int],
    init1: FloatArray,
    lattice: FloatArray | None,
    target_xy: FloatArray,
    window: FloatArray,
    step: FloatArray,
    stencil: FloatArray,
    config: RefinerConfig,
    seed: np.random.Generator,
) -> tuple[
    PSOResult,
    PSOResult,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    float,
    tuple[NDArray[np.bool_], NDArray[np.bool_]],
]:
    """The refiner's stage 1, re-ranking, stage 2 and polish in one compiled call.

    The same steps and random draws as the Python sequence in ``BasePoseRefiner.refine``
    (stage 1 on ``coarse`` in polar coordinates from ``init1``, the lattice's best
    ``particles // 4`` poses replacing its last starts, the ``config.rerank`` lowest-cost
    personal bests re-scored on ``full``, stage 2 in ``window`` about the best of them on
    ``full`` cropped to the window, the compass polish). Both swarms' draws are taken from
    ``seed`` before the call, in the order ``ParticleSwarm._start`` takes them (stage 2's starts
    do not depend on its window until they are scaled to it).

    Returns:
        (stage-1 result, stage-2 result (unpolished), re-ranked poses, their costs, the stage-2
        centre, the polished pose, its cost, the crop masks of ``full``'s J_shell and J_chassis
        points for the stage-2 window).
    """
    jit = load_jit()
    if swarm1.particles != init1.shape[0]:
        raise AnchorValueError(
            f"init1 must have one row per stage-1 particle ({swarm1.particles}), "
            f"got {init1.shape[0]}"
        )
    start1 = swarm1._start(lo1, hi1, periodic1, seed, init1)
    # Stage 2's draws, as ParticleSwarm._start takes them: starts, velocities, iterations.
    p2 = swarm2.particles
    u0 = seed.random((p2, 3))
    uv = seed.random((p2, 3))
    draws2 = seed.random((swarm2.iterations, 2, p2, 3))
    draws2[:, 0] *= swarm2.cognitive
    draws2[:, 1] *= swarm2.social
    lat = np.zeros((0, 3)) if lattice is None else np.ascontiguousarray(lattice, dtype=np.float64)
    k_lat = min(swarm1.particles // 4, lat.shape[0])
    eps = config.crop_epsilon
    log_eps = math.log(1.0 / eps)
    outer = full._outer
    radius = math.sqrt(2.0) * float(window[0])
    reach_c = full.footprint_radius_m + full.delta_m + log_eps / full.chassis_sharpness
    if full.footprint_box is not None:
        reach_c = max(reach_c, full.footprint_box.circumradius_m)
    origin = full._origin
    crop = (
        float(outer.lambda_min),
        float(np.hypot(outer.center[0], outer.center[1])),
        float(origin[2] - outer.center[2]),
        1.0 + log_eps / full.alpha,
        float(reach_c),
        radius,
        float(origin[0]),
        float(origin[1]),
    )
    inertia = np.array([swarm1.inertia_start, swarm1.inertia_end])
    if (swarm2.inertia_start, swarm2.inertia_end, swarm2.velocity_clamp, swarm2.tolerance) != (
        swarm1.inertia_start,
        swarm1.inertia_end,
        swarm1.velocity_clamp,
        swarm1.tolerance,
    ):
        raise AnchorValueError("the two swarms must share inertia, velocity clamp and tolerance")
    r1, top, top_cost, centre, r2, xp, cp, keep_s, keep_c = jit.stages(
        kernel_params(coarse),
        kernel_params(full),
        (
            start1.x0,
            start1.v0,
            start1.draws,
            start1.lo,
            start1.hi,
            start1.periodic,
            lat,
            k_lat,
            np.asarray(target_xy, dtype=np.float64),
            int(config.rerank),
            int(swarm1.patience),
        ),
        (u0, uv, draws2, np.asarray(window, dtype=np.float64), max(p2 // 2, 1), swarm2.patience),
        (
            inertia,
            float(swarm1.velocity_clamp),
            float(swarm1.tolerance),
            float(config.infeasible_penalty),
            int(config.polish_rounds),
            np.asarray(step, dtype=np.float64),
            stencil,
        ),
        crop,
        np.ascontiguousarray(full._shell_pts, dtype=np.float64),
        np.ascontiguousarray(full._chassis_pts, dtype=np.float64),
        (_SHELL_FAR, _CHASSIS_FAR),
    )
    return (
        _pso_result(swarm1, r1),
        _pso_result(swarm2, r2),
        top,
        top_cost,
        centre,
        xp,
        float(cp),
        (keep_s, keep_c),
    )


def _pso_result(swarm: ParticleSwarm, out: tuple[Any, ...]) -> PSOResult:
    """A :class:`PSOResult` from :func:`anchor.alignment._jit.swarm`'s outputs."""
    gx, gc, px, pc, it, history, stop, initial = out
    return PSOResult(
        x=gx,
        cost=float(gc),
        evaluations=swarm.particles * (int(it) + 1),
        iterations=int(it),
        history=history,
        stop_reason=StopReason.STAGNATION if stop == 1 else StopReason.MAX_ITERATIONS,
        initial_best_cost=float(initial),
        personal_best_x=px,
        personal_best_cost=pc,
    )
