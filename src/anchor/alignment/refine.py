"""Operability-aware base-pose refinement (paper Sec. III-B.2): two-stage coarse-to-fine PSO.

Stage 1 searches the *reach annulus*: the chassis poses from which the target can lie inside the
shell's outer ellipsoid, parameterised as (r, phi, psi): the chassis origin at distance r and
bearing phi from the target, heading ``theta = phi + pi + psi`` (psi = 0 faces the target). The
radii ``[r_min, r_max]`` and the psi range come from the horizontal slice of the outer ellipsoid at
the target's height (:func:`reach_annulus`). Stage 1 is a wide, short swarm on the obstacle cloud
cropped to the annulus and merged: J_shell points into weighted voxel centroids
(``stage1.voxel_m``), J_chassis points into floor-plane cells (``stage1.chassis_pixel_m``; that
term only sees horizontal distances). A merged evaluation costs a tenth of a full-resolution one,
so the budget goes there (``stage1_lattice``, 4 by default, adds the best poses of a polar
lattice of the annulus to its starts). The ``rerank`` stage-1 personal bests with the lowest coarse cost
are re-scored on the full-resolution cloud (the merge can reorder nearby basins) and the best of
them centres stage 2, a small Cartesian swarm in a window around it on the full-resolution
cloud, with poses failing the hard checks penalised (``infeasible_penalty``), and a compass
search about its best (``polish_rounds``) that only moves to cheaper poses. All stages use the
same cost J (:mod:`anchor.alignment.cost`, fused kernel, float32 by default); the result is
scored in float64.

A pose is *feasible* when the target is inside the shell (``d_out <= 1, d_in >= 1``), no obstacle
point lies inside the footprint disc ``r_b`` (or, with a :class:`~anchor.types.FootprintBox`, the
rectangle at the pose's heading) and, with an occupancy grid, the footprint is known free (the
disc, or the discs covering the rectangle). J_chassis is Eq. (10)'s disc either way.

The result is the lowest-cost feasible candidate the swarms found. When they found none, the
5 cm x 5 deg grid of the annulus (:func:`~anchor.alignment.region.grid_poses`; every pose from
which the target can be in the shell) is checked and its cheapest feasible pose returned
(``stage = "grid"``), so ``refine`` is feasible whenever a grid pose is. Otherwise the result is
infeasible, with the swarms' lowest-cost pose, the reasons and a
:class:`~anchor.alignment.region.FeasibilityCertificate` (per bearing sector: grid poses failing
the shell, the footprint, the floor).
"""

from __future__ import annotations

import enum
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from anchor.alignment import backend
from anchor.alignment.config import RefinerConfig, StageConfig
from anchor.alignment.cost import CropRegion, Objective, PreparedCloud, build_objective
from anchor.alignment.points import _vector3, prepare_cloud
from anchor.alignment.pso import ParticleSwarm, PSOResult
from anchor.alignment.region import (
    FeasibilityCertificate,
    ReachAnnulus,
    SectorReasons,
    _grid_layout,
    _polar_to_poses,
    _poses_to_polar,
    reach_annulus,
)
from anchor.errors import AnchorAdapterError, AnchorValueError
from anchor.geometry import FloatArray, Pose2, Pose3
from anchor.reachability.shell import DualEllipsoidShell
from anchor.types import FootprintBox

__all__ = [
    "BasePoseRefiner",
    "FeasibilityCertificate",
    "FootprintOccupancy",
    "GridSearch",
    "ReachAnnulus",
    "RefinementResult",
    "RefinementStatus",
    "RefinerConfig",
    "StageConfig",
    "StageResult",
    "reach_annulus",
]


@runtime_checkable
class FootprintOccupancy(Protocol):
    """What the refiner needs from an occupancy grid (e.g. ``anchor.world.occupancy``)."""

    def footprint_free(self, centers_xy: FloatArray, radius_m: float) -> NDArray[np.bool_]:
        """``(P,)``: every cell of the disc ``radius_m`` [m] around ``centers_xy (P, 2)`` is free."""
        ...


class RefinementStatus(enum.Enum):
    """Outcome of :meth:`BasePoseRefiner.refine`."""

    FEASIBLE = "feasible"
    """A pose reaching the target with a free footprint was found."""
    INFEASIBLE = "infeasible"
    """The swarms found no feasible pose; ``pose`` is the lowest-cost one, ``reasons`` say why."""
    UNREACHABLE = "unreachable"
    """No chassis pose can reach the target's height; nothing was optimised."""


@dataclass(frozen=True, slots=True)
class StageResult:
    """One swarm stage."""

    name: str
    """``"coarse"`` or ``"fine"``."""
    pose: Pose2
    """Stage best chassis pose, world frame."""
    cost: float
    """Stage best cost on the stage's own objective (kernel dtype, plus any occupancy and, in the
    fine stage, infeasibility penalty)."""
    evaluations: int
    """Particle evaluations."""
    iterations: int
    """Swarm iterations run."""
    stop_reason: str
    """Why the swarm stopped."""
    n_shell_points: int
    """Points J_shell summed over in this stage."""
    n_chassis_points: int
    """Points J_chassis summed over in this stage."""
    time_s: float
    """Wall time [s] (objective build + swarm)."""
    particles_xy: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    """The swarm's personal-best positions ``(P, 2)`` in the world frame [m] at the end of the
    stage (filled for the fine stage; for viewers)."""


@dataclass(frozen=True, slots=True)
class RefinementResult:
    """Outcome of one refinement."""

    status: RefinementStatus
    """Feasible, infeasible or unreachable."""
    pose: Pose2
    """Refined chassis pose (world frame); the best found even when infeasible."""
    cost: float
    """Total J at :attr:`pose`, full-resolution objective, float64."""
    terms: Mapping[str, float]
    """Unweighted J_align, J_shell, J_chassis, J_reach at :attr:`pose`."""
    feasible: bool
    """``status is FEASIBLE``."""
    reasons: tuple[str, ...]
    """Why the pose is infeasible (empty when feasible)."""
    evaluations: int
    """Particle evaluations over all stages."""
    time_s: float
    """Wall time [s]."""
    stages: tuple[StageResult, ...] = ()
    """Per-stage results (coarse, fine)."""
    target_d_out: float = math.inf
    """d_out of the target at :attr:`pose` (<= 1 inside the outer ellipsoid)."""
    target_d_in: float = math.inf
    """d_in of the target at :attr:`pose` (>= 1 outside the inner ellipsoid)."""
    footprint_hits: int = 0
    """Obstacle points inside the footprint disc r_b at :attr:`pose`."""
    annulus: ReachAnnulus | None = None
    """The stage-1 search region (``None`` when unreachable)."""
    stage: str = "fine"
    """Which stage produced :attr:`pose`: ``"fine"`` (stage 2 or its scored candidates),
    ``"coarse"`` (a stage-1 personal best), ``"grid"`` (the exhaustive grid of the search
    region, run when the swarms found no feasible pose) or ``"none"`` (unreachable)."""
    certificate: FeasibilityCertificate | None = None
    """When the grid ran: its per-sector verdicts (a certificate of infeasibility when
    :attr:`feasible` is false: no pose of the 5 cm x 5 deg grid passes the hard checks)."""


@dataclass(frozen=True, slots=True, eq=False)
class GridSearch:
    """The feasible poses of the search region's grid, cheapest first, and the per-sector verdicts."""

    poses: FloatArray
    """Feasible grid poses ``(F, 3)`` (x [m], y [m], theta [rad]), world frame, by cost."""
    costs: FloatArray
    """Their J ``(F,)`` on the full-resolution objective, float64."""
    certificate: FeasibilityCertificate
    """Counts of grid poses per bearing sector and failed check."""


def _inner_linspace(start: float, stop: float, steps: int) -> list[float]:
    """``np.linspace(start, stop, steps + 2)[1:-1]``, the same floats (``i * step + start``)."""
    step = (stop - start) / (steps + 1)
    return [i * step + start for i in range(1, steps + 1)]


def _turn_linspace(n: int) -> list[float]:
    """``np.linspace(-pi, pi, n, endpoint=False)``, the same floats."""
    step = 2.0 * math.pi / n
    return [i * step - math.pi for i in range(n)]


def _polar_lattice(annulus: ReachAnnulus, steps: int) -> FloatArray:
    """``(K, 3)`` polar poses (r, phi, psi): ``steps`` radii and headings, ``4 steps`` bearings."""
    r = _inner_linspace(annulus.r_min_m, annulus.r_max_m, steps)
    phi = _turn_linspace(4 * steps)
    if annulus.psi_periodic:
        psi = _turn_linspace(steps)
    else:
        psi = _inner_linspace(annulus.psi_min_rad, annulus.psi_max_rad, steps)
    out = np.empty((len(r) * len(phi) * len(psi), 3))  # = meshgrid(r, phi, psi, "ij"), raveled
    out[:, 0] = np.repeat(r, len(phi) * len(psi))
    out[:, 1] = np.tile(np.repeat(phi, len(psi)), len(r))
    out[:, 2] = np.tile(psi, len(r) * len(phi))
    return out


_STENCIL = np.array(
    [
        (i, j, k)
        for i in (-1, 0, 1)
        for j in (-1, 0, 1)
        for k in (-1, 0, 1)
        if (i, j, k) != (0, 0, 0)
    ],
    dtype=np.float64,
)
"""The 26 neighbour offsets of a 3 x 3 x 3 stencil, in steps."""


def _polish(
    cost: Callable[[FloatArray], FloatArray],
    x0: FloatArray,
    cost0: float,
    lo: FloatArray,
    hi: FloatArray,
    rounds: int,
    step: FloatArray,
) -> tuple[FloatArray, float, int]:
    """Compass search of ``cost`` from ``x0`` (cost ``cost0``) inside ``[lo, hi]``.

    Each round costs the 26 stencil neighbours of the current pose at the current ``step``
    ``(3,)`` (x [m], y [m], theta [rad]), clipped to the box, and moves to the cheapest when it is
    strictly cheaper, else halves the step. Returns the pose, its cost (never above ``cost0``) and
    the evaluations.
    """
    x, c, h = np.array(x0, dtype=np.float64), float(cost0), np.array(step, dtype=np.float64)
    for _ in range(rounds):
        X = np.clip(x + _STENCIL * h, lo, hi)
        costs = cost(X)
        k = int(np.argmin(costs))
        if costs[k] < c:
            x, c = X[k].copy(), float(costs[k])
        else:
            h *= 0.5
    return x, c, 26 * rounds


def _outside(pose: FloatArray, centre: FloatArray, window: FloatArray) -> bool:
    """Whether ``pose`` lies outside the stage-2 window about ``centre`` (heading wrapped)."""
    d = np.abs(pose - centre)
    d[2] = abs((float(pose[2] - centre[2]) + math.pi) % (2.0 * math.pi) - math.pi)
    return bool(np.any(d > window))


class BasePoseRefiner:
    """Refines a navigation endpoint into an operable chassis pose (Eqs. 7-10).

    Args:
        shell: Reachability shell in the arm-base frame.
        T_base_armbase: Arm base in the floor-level chassis frame (includes the standing height).
        footprint_radius_m: Chassis footprint radius r_b [m] (J_chassis, Eq. 10).
        config: Weights, term parameters and swarm schedule.
        footprint_box: The chassis rectangle for the hard footprint checks (obstacle points
            inside it, known-free floor under it, at each pose's heading); ``None`` checks the
            disc r_b. A long, narrow body fits poses its bounding disc does not. The checks grow
            it by ``config.footprint_box_margin_m``.
    """

    def __init__(
        self,
        shell: DualEllipsoidShell,
        T_base_armbase: Pose3,
        footprint_radius_m: float,
        config: RefinerConfig | None = None,
        *,
        footprint_box: FootprintBox | None = None,
    ) -> None:
        if not isinstance(shell, DualEllipsoidShell):
            raise AnchorValueError(
                f"shell must be a DualEllipsoidShell, got {type(shell).__name__}"
            )
        if not isinstance(T_base_armbase, Pose3):
            raise AnchorValueError(
                f"T_base_armbase must be a Pose3, got {type(T_base_armbase).__name__}"
            )
        if not (math.isfinite(footprint_radius_m) and footprint_radius_m > 0.0):
            raise AnchorValueError(f"footprint_radius_m must be > 0 [m], got {footprint_radius_m}")
        self.shell = shell
        self.T_base_armbase = T_base_armbase
        if footprint_box is not None and not isinstance(footprint_box, FootprintBox):
            raise AnchorValueError(
                f"footprint_box must be a FootprintBox or None, got {type(footprint_box).__name__}"
            )
        self.footprint_radius_m = float(footprint_radius_m)
        self.footprint_box = footprint_box
        """The chassis rectangle as given (``None``: the disc r_b)."""
        self.config = config if config is not None else RefinerConfig()
        self.checked_box = (
            None
            if footprint_box is None
            else footprint_box.grown(self.config.footprint_box_margin_m)
        )
        """:attr:`footprint_box` grown by ``config.footprint_box_margin_m``: what is checked."""
        self.compiled = backend.resolve(self.config.backend) == "numba"
        """Whether the kernel, the swarms, the polish and the cloud split run compiled
        (``config.backend``)."""
        if self.compiled:
            backend.load_jit()  # a missing numba fails here, naming the extra

    def build_objective(
        self,
        target_world: ArrayLike,
        approach_world: ArrayLike,
        cloud_world: ArrayLike,
        *,
        target_points_world: ArrayLike | None = None,
        region: CropRegion | None = None,
        voxel_size_m: float | None = None,
        dtype: str | None = None,
        prepared: PreparedCloud | None = None,
        chassis_pixel_m: float | None = None,
    ) -> Objective:
        """The objective this refiner optimises (see :func:`~anchor.alignment.build_objective`)."""
        return build_objective(
            target_world,
            approach_world,
            cloud_world,
            self.shell,
            self.T_base_armbase,
            self.footprint_radius_m,
            self.config,
            target_points_world=target_points_world,
            region=region,
            voxel_size_m=voxel_size_m,
            dtype=dtype,
            prepared=prepared,
            chassis_pixel_m=chassis_pixel_m,
            footprint_box=self.checked_box,
        )

    def refine(
        self,
        target_world: ArrayLike,
        approach_world: ArrayLike,
        cloud_world: ArrayLike,
        current_pose: Pose2,
        *,
        occupancy: FootprintOccupancy | None = None,
        target_points_world: ArrayLike | None = None,
        seed: int | np.random.Generator | None = None,
    ) -> RefinementResult:
        """Find a low-cost feasible chassis pose for reaching ``target_world``.

        Args:
            target_world: Target position ``(3,)`` [m], world frame.
            approach_world: End-effector approach direction ``(3,)``, world frame.
            cloud_world: Observed cloud ``(N, 3)`` [m], world frame.
            current_pose: The navigation endpoint; seeds the coarse swarm when inside the annulus.
            occupancy: Optional grid; poses whose footprint is not known free are rejected.
            target_points_world: The target's own points ``(M, 3)`` [m] (not obstacles).
            seed: Seed or generator (default ``config.seed``).

        Returns:
            A :class:`RefinementResult`; an infeasible or unreachable target is a status, not an
            exception.

        Raises:
            AnchorValueError: NaN/empty cloud, non-finite target, zero approach vector.
            AnchorAdapterError: ``occupancy.footprint_free`` raised or returned a bad shape.
        """
        t0 = time.perf_counter()
        cfg = self.config
        if not isinstance(current_pose, Pose2):
            raise AnchorValueError(
                f"current_pose must be a Pose2, got {type(current_pose).__name__}"
            )
        target = _vector3("target_world", target_world)
        rng = (
            seed
            if isinstance(seed, np.random.Generator)
            else np.random.default_rng(cfg.seed if seed is None else seed)
        )
        annulus = reach_annulus(self.shell, self.T_base_armbase, float(target[2]))
        radius = 0.0 if annulus is None else annulus.r_max_m
        # Validates the approach and the cloud before any optimisation.
        prepare = backend.compiled_prepare if self.compiled else prepare_cloud
        prepared = prepare(
            target, approach_world, cloud_world, cfg, target_points_world=target_points_world
        )
        # The full-resolution objective over the whole annulus (re-ranking, stage 2, scoring)
        # and its merged copy for stage 1.
        region = CropRegion((float(target[0]), float(target[1])), radius)
        if self.compiled:
            full = backend.compiled_objective(
                prepared,
                self.shell,
                self.T_base_armbase,
                self.footprint_radius_m,
                cfg,
                region,
                self.checked_box,
            )
        else:
            full = self.build_objective(
                target, approach_world, cloud_world, region=region, prepared=prepared
            )
        s1 = cfg.stage1
        coarse = full
        if s1.voxel_m is not None or s1.chassis_pixel_m is not None:
            merge = backend.compiled_voxels if self.compiled else None
            coarse = full._coarsened(s1.voxel_m, s1.chassis_pixel_m, merge)
        if annulus is None:
            return RefinementResult(
                status=RefinementStatus.UNREACHABLE,
                pose=current_pose,
                cost=math.inf,
                terms=MappingProxyType({}),
                feasible=False,
                reasons=(
                    f"target height {target[2]:.3f} m is outside the shell's vertical reach for "
                    "every chassis pose",
                ),
                evaluations=0,
                time_s=time.perf_counter() - t0,
            )
        txy = target[:2]
        footprint = (
            f"the footprint radius {self.footprint_radius_m:.3f} m"
            if self.footprint_box is None
            else "the footprint box"
        )

        def penalised(cost_of: Callable[[FloatArray], FloatArray], X: FloatArray) -> FloatArray:
            cost = cost_of(X)
            if occupancy is not None:
                cost = cost + cfg.occupancy_penalty * ~self.footprint_free(occupancy, X)
            return cost

        # ---- stage 1: polar swarm over the reach annulus, voxel-merged cloud
        ts = time.perf_counter()
        lo1 = np.array([annulus.r_min_m, -math.pi, annulus.psi_min_rad])
        hi1 = np.array([annulus.r_max_m, math.pi, annulus.psi_max_rad])
        periodic1: tuple[int, ...] = (1, 2) if annulus.psi_periodic else (1,)
        init1 = self._stage1_init(annulus, lo1, hi1, coarse, current_pose, txy, s1.particles, rng)
        # Compiled, the swarm loops run in numba unless the occupancy penalty needs Python.
        looped = self.compiled and occupancy is None
        s2 = cfg.stage2
        win = np.array([s2.window_xy_m, s2.window_xy_m, s2.window_theta_rad])
        step = np.array([cfg.polish_step_m, cfg.polish_step_m, math.radians(cfg.polish_step_deg)])
        if looped and cfg.stage2_basins == 1:
            # Stage 1, the re-ranking, stage 2 and the polish in one compiled call (the same
            # steps and random draws as below); the stage-1 time covers the call.
            lattice = (
                _polar_lattice(annulus, cfg.stage1_lattice) if cfg.stage1_lattice > 0 else None
            )
            n_lattice = 0 if lattice is None else int(lattice.shape[0])
            run = backend.compiled_stages(
                self._swarm(s1),
                self._swarm(s2),
                coarse,
                full,
                lo1,
                hi1,
                periodic1,
                init1,
                lattice,
                txy,
                win,
                step,
                _STENCIL,
                cfg,
                rng,
            )
            res1, res2, top, top_cost, best1, x2, cost2_best, keep = run
            stage1 = self._stage_result(
                "coarse",
                _polar_to_poses(res1.x[None, :], txy)[0],
                res1,
                coarse,
                time.perf_counter() - ts,
            )
            ts = time.perf_counter()
            fine = full._subset(
                CropRegion((float(best1[0]), float(best1[1])), math.sqrt(2.0) * s2.window_xy_m),
                keep[0],
                keep[1],
            )
            n_rerank = int(top.shape[0])
            n_polish = _STENCIL.shape[0] * cfg.polish_rounds
            n_fine = res2.evaluations + n_polish
        else:
            coarse_cost = self._evaluator(coarse, polar=True)

            def stage1_cost(R: FloatArray) -> FloatArray:
                cost = coarse_cost(R)
                if occupancy is not None:
                    X = _polar_to_poses(R, txy)
                    cost = cost + cfg.occupancy_penalty * ~self.footprint_free(occupancy, X)
                return cost

            n_lattice = 0
            if cfg.stage1_lattice > 0:
                # A coarse polar lattice of the annulus on the merged cloud; its best poses replace
                # the last random starts (basins a short swarm might not reach from random ones).
                lattice = _polar_lattice(annulus, cfg.stage1_lattice)
                lat_cost = stage1_cost(lattice)
                n_lattice = int(lattice.shape[0])
                k = min(s1.particles // 4, n_lattice)
                best_lat = np.argsort(lat_cost, kind="stable")[:k]
                init1[s1.particles - k :] = lattice[best_lat]
            if looped:
                res1 = backend.compiled_minimize(
                    self._swarm(s1),
                    coarse,
                    lo1,
                    hi1,
                    polar=True,
                    periodic_dims=periodic1,
                    seed=rng,
                    init=init1,
                )
            else:
                res1 = self._swarm(s1).minimize(
                    stage1_cost,
                    lo1,
                    hi1,
                    periodic_dims=periodic1,
                    seed=rng,
                    init=init1,
                )
            best1 = _polar_to_poses(res1.x[None, :], txy)[0]
            stage1 = self._stage_result("coarse", best1, res1, coarse, time.perf_counter() - ts)

            # ---- re-ranking on the full-resolution objective over the annulus
            ts = time.perf_counter()
            full_cost = self._evaluator(full, infeasible_cost=cfg.infeasible_penalty)
            # Re-rank: the stage-1 personal bests with the lowest coarse cost, re-scored on the full
            # cloud, pick the stage-2 centre (the voxel merge can reorder nearby basins).
            cand1 = _polar_to_poses(res1.personal_best_x, txy)
            order1 = np.argsort(res1.personal_best_cost, kind="stable")
            top = cand1.take(order1[: max(cfg.rerank, 1)], axis=0)
            top_cost = penalised(full_cost, top)
            n_rerank = int(top.shape[0])
            best1 = top[int(np.argmin(top_cost))]

            # ---- stage 2: Cartesian window around the re-ranked best, full-resolution cloud

            def fine_stage(
                centre: FloatArray,
            ) -> tuple[PSOResult, Objective, Callable[[FloatArray], FloatArray], FloatArray]:
                near = top.copy()
                near[:, 2] = centre[2] + np.mod(near[:, 2] - centre[2] + math.pi, 2 * math.pi)
                near[:, 2] -= math.pi
                inside = np.flatnonzero(np.all(np.abs(near - centre) <= win, axis=1))
                inside = inside[np.argsort(top_cost.take(inside), kind="stable")]
                init2 = near.take(inside, axis=0)[: max(s2.particles // 2, 1)]
                # The full cloud cropped to what can matter inside the window (J changes < 1e-5).
                fine = full.cropped(
                    CropRegion(
                        (float(centre[0]), float(centre[1])), math.sqrt(2.0) * s2.window_xy_m
                    ),
                    cfg.crop_epsilon,
                )
                fine_cost = self._evaluator(fine, infeasible_cost=cfg.infeasible_penalty)

                def cost(X: FloatArray) -> FloatArray:
                    return penalised(fine_cost, X)

                if looped:
                    res = backend.compiled_minimize(
                        self._swarm(s2),
                        fine,
                        centre - win,
                        centre + win,
                        infeasible_cost=cfg.infeasible_penalty,
                        seed=rng,
                        init=init2,
                    )
                else:
                    res = self._swarm(s2).minimize(
                        cost, centre - win, centre + win, seed=rng, init=init2
                    )
                return res, fine, cost, centre

            res2, fine, cost2, centre2 = fine_stage(best1)
            n_fine = res2.evaluations
            if cfg.stage2_basins > 1:
                # Other basins: the next re-ranked candidates outside the windows searched so far.
                centres = [best1]
                for k in np.argsort(top_cost, kind="stable"):
                    if len(centres) >= cfg.stage2_basins:
                        break
                    cand = top[int(k)]
                    if all(_outside(cand, c, win) for c in centres):
                        centres.append(cand)
                        res_k, fine_k, cost_k, centre_k = fine_stage(cand)
                        n_fine += res_k.evaluations
                        if res_k.cost < res2.cost:
                            res2, fine, best1, cost2, centre2 = (
                                res_k,
                                fine_k,
                                cand,
                                cost_k,
                                centre_k,
                            )
            lo2, hi2 = centre2 - win, centre2 + win
            if looped:
                x2, cost2_best, n_polish = backend.compiled_polish(
                    fine,
                    cfg.infeasible_penalty,
                    res2.x,
                    res2.cost,
                    lo2,
                    hi2,
                    cfg.polish_rounds,
                    step,
                    _STENCIL,
                )
            else:
                x2, cost2_best, n_polish = _polish(
                    cost2, res2.x, res2.cost, lo2, hi2, cfg.polish_rounds, step
                )
            n_fine += n_polish
        stage2 = self._stage_result(
            "fine",
            x2,
            res2,
            fine,
            time.perf_counter() - ts,
            res2.personal_best_x[:, :2],
            cost=cost2_best,
            evaluations=res2.evaluations + n_polish,
        )

        # ---- score candidates on the float64 full-resolution objective, prefer feasible ones
        exact = fine.with_dtype(np.float64)
        # The stage-2 best first (its cost includes the infeasibility penalty, so it is feasible
        # whenever stage 2 saw a feasible pose); more candidates only if the float64 checks
        # disagree.
        cands = x2[None, :]
        costs, d_out, d_in, hits, free, ok, scored_terms = self._score(exact, cands, occupancy)
        n_scored = 1
        stage = "fine"
        if not ok[0]:
            order2 = np.argsort(res2.personal_best_cost, kind="stable")[: cfg.score_candidates]
            cands = np.vstack(
                [x2[None, :], res2.x[None, :], res2.personal_best_x.take(order2, axis=0), best1]
            )
            cands = cands[np.all(np.abs(cands - best1) <= win + 1e-9, axis=1)]
            costs, d_out, d_in, hits, free, ok, scored_terms = self._score(exact, cands, occupancy)
            n_scored += int(cands.shape[0])
        if not np.any(ok):
            # Nothing feasible near the stage-2 centre: try the other basins stage 1 visited
            # (its personal bests, lowest coarse cost first).
            cand1 = _polar_to_poses(res1.personal_best_x, txy)
            order1 = np.argsort(res1.personal_best_cost, kind="stable")
            more = cand1.take(order1[: max(4 * cfg.rerank, 1)], axis=0)
            wide = full.with_dtype(np.float64)
            scored = self._score(wide, more, occupancy)
            n_scored += int(more.shape[0])
            if np.any(scored[5]):
                exact, cands = wide, more
                costs, d_out, d_in, hits, free, ok, scored_terms = scored
                stage = "coarse"
        certificate: FeasibilityCertificate | None = None
        if not np.any(ok) and cfg.grid_fallback:
            # Nothing feasible among the swarms' candidates: the exhaustive grid decides.
            wide = full.with_dtype(np.float64)
            found = self._grid_search(wide, annulus, txy, occupancy, limit=1)
            certificate = found.certificate
            n_scored += certificate.poses
            if found.poses.shape[0]:
                exact, cands, stage = wide, found.poses[:1], "grid"
                costs, d_out, d_in, hits, free, ok, scored_terms = self._score(
                    exact, cands, occupancy
                )
        pick = int(np.argmin(np.where(ok, costs, np.inf))) if np.any(ok) else int(np.argmin(costs))
        x = cands[pick]
        terms = {k: float(v[pick]) for k, v in scored_terms.items()}
        reasons: list[str] = []
        if not d_out[pick] <= 1.0:
            reasons.append(
                f"target outside the shell's outer ellipsoid (d_out = {d_out[pick]:.3f} > 1)"
            )
        if not d_in[pick] >= 1.0:
            reasons.append(f"target inside the shell's inner core (d_in = {d_in[pick]:.3f} < 1)")
        if hits[pick] > 0:
            reasons.append(f"{int(hits[pick])} obstacle point(s) inside {footprint}")
        if not free[pick]:
            reasons.append("footprint not known free in the occupancy grid")
        feasible = not reasons
        if certificate is not None and not feasible:
            reasons.append("no feasible pose on the search region's grid: " + certificate.summary())
        return RefinementResult(
            status=RefinementStatus.FEASIBLE if feasible else RefinementStatus.INFEASIBLE,
            pose=Pose2.from_array(x),
            cost=float(costs[pick]),
            terms=MappingProxyType(terms),
            feasible=feasible,
            reasons=tuple(reasons),
            evaluations=res1.evaluations + n_lattice + n_rerank + n_fine + n_scored,
            time_s=time.perf_counter() - t0,
            stages=(stage1, stage2),
            target_d_out=float(d_out[pick]),
            target_d_in=float(d_in[pick]),
            footprint_hits=int(hits[pick]),
            annulus=annulus,
            stage=stage,
            certificate=certificate,
        )

    def grid_search(
        self,
        target_world: ArrayLike,
        approach_world: ArrayLike,
        cloud_world: ArrayLike,
        *,
        occupancy: FootprintOccupancy | None = None,
        target_points_world: ArrayLike | None = None,
        limit: int | None = None,
    ) -> GridSearch | None:
        """Every feasible pose of the search region's grid, cheapest first (``None``: unreachable).

        The grid of :func:`~anchor.alignment.region.grid_poses` (``config.grid_step_m`` x
        ``config.grid_step_deg``) over the reach annulus, checked like :meth:`refine`'s result
        (target in the shell, no obstacle point in the footprint, footprint known free in
        ``occupancy``) and scored on the full-resolution float64 objective. The same search
        :meth:`refine` falls back to; use it to try the feasible poses in order (e.g. with an
        extra check the refiner does not know, such as a grasp's IK). ``limit``: return only
        the ``limit`` cheapest (costed by branch and bound; the certificate still counts all).

        Raises:
            AnchorValueError: As :meth:`refine`.
            AnchorAdapterError: ``occupancy.footprint_free`` raised or returned a bad shape.
        """
        target = _vector3("target_world", target_world)
        annulus = reach_annulus(self.shell, self.T_base_armbase, float(target[2]))
        if annulus is None:
            return None
        objective = self.build_objective(
            target,
            approach_world,
            cloud_world,
            target_points_world=target_points_world,
            region=CropRegion((float(target[0]), float(target[1])), annulus.r_max_m),
            dtype="float64",
        )
        return self._grid_search(objective, annulus, target[:2], occupancy, limit)

    def _grid_search(
        self,
        exact: Objective,
        annulus: ReachAnnulus,
        target_xy: FloatArray,
        occupancy: FootprintOccupancy | None,
        limit: int | None = None,
        chunk: int = 8192,
    ) -> GridSearch:
        """:meth:`grid_search` on a float64 objective cropped to the annulus."""
        cfg = self.config
        step_rad = math.radians(cfg.grid_step_deg)
        positions, which, heads = _grid_layout(annulus, target_xy, cfg.grid_step_m, step_rad)
        X = np.column_stack([positions[which], heads])
        n = X.shape[0]
        # First failed check per pose: 1 shell, 2 footprint points, 3 floor, 0 feasible.
        verdict = np.ones(n, dtype=np.int8)
        unknown = np.zeros(n, dtype=bool)
        allow_unknown = getattr(occupancy, "traversable_at", None)
        reach = np.zeros(n, dtype=bool)
        for start in range(0, n, chunk):
            d_out, d_in = exact._target_quadrics(exact._coefficients(X[start : start + chunk]))
            part = d_out <= 1.0
            if d_in is not None:
                part &= d_in >= 1.0
            reach[start : start + chunk] = part
        clear = self._grid_clear(exact, X, positions, which, reach)
        verdict[reach & ~clear] = 2
        for start in range(0, n, chunk):
            x = X[start : start + chunk]
            idx = np.flatnonzero(reach[start : start + chunk] & clear[start : start + chunk])
            if idx.size and occupancy is not None:
                free = self.footprint_free(occupancy, x[idx])
                bad = idx[~free]
                verdict[start + bad] = 3
                if bad.size and callable(allow_unknown):
                    unknown[start + bad] = self._not_occupied(allow_unknown, x[bad])
                idx = idx[free]
            verdict[start + idx] = 0
        ok = np.flatnonzero(verdict == 0)
        ok, ok_costs = self._cheapest(exact, X, ok, limit)
        # Bearing sectors of the chassis origin seen from the target.
        bearing = np.arctan2(X[:, 1] - target_xy[1], X[:, 0] - target_xy[0])
        k = cfg.grid_sectors
        sector = np.minimum(((bearing + math.pi) / (2.0 * math.pi) * k).astype(np.int64), k - 1)
        sectors = []
        for j in range(k):
            m = sector == j
            v = verdict[m]
            sectors.append(
                SectorReasons(
                    bearing_min_rad=-math.pi + 2.0 * math.pi * j / k,
                    bearing_max_rad=-math.pi + 2.0 * math.pi * (j + 1) / k,
                    poses=int(m.sum()),
                    outside_shell=int(np.count_nonzero(v == 1)),
                    footprint=int(np.count_nonzero(v == 2)),
                    floor=int(np.count_nonzero(v == 3)),
                    unknown_floor=int(np.count_nonzero(unknown[m])),
                    feasible=int(np.count_nonzero(v == 0)),
                )
            )
        certificate = FeasibilityCertificate(
            step_m=cfg.grid_step_m,
            step_rad=step_rad,
            r_min_m=annulus.r_min_m,
            r_max_m=annulus.r_max_m,
            sectors=tuple(sectors),
        )
        return GridSearch(poses=X[ok], costs=ok_costs, certificate=certificate)

    @staticmethod
    def _cheapest(
        exact: Objective, X: FloatArray, ok: NDArray[np.intp], limit: int | None, chunk: int = 512
    ) -> tuple[NDArray[np.intp], FloatArray]:
        """The ``limit`` lowest-cost poses of ``X[ok]`` (all when ``None``) and their costs.

        Branch and bound: ``w_a J_align + w_r J_reach`` needs no points and bounds J from below
        (the point terms are >= 0), so poses are costed in chunks in increasing order of that
        bound until the bound reaches the ``limit``-th best cost found.
        """
        if ok.size == 0:
            return ok, np.zeros(0)
        x = X[ok]
        w_a, _, _, w_r = exact.weights
        bound = w_a * exact._align(x) + w_r * exact._reach(exact._coefficients(x))
        order = np.argsort(bound, kind="stable")
        keep = ok.size if limit is None else min(limit, ok.size)
        got_idx: list[NDArray[np.intp]] = []
        got_cost: list[FloatArray] = []
        kth = math.inf
        for start in range(0, order.size, chunk):
            part = order[start : start + chunk]
            if bound[part[0]] >= kth:
                break
            got_idx.append(part)
            got_cost.append(exact._fused(x[part]))
            if limit is not None:
                costs = np.concatenate(got_cost)
                if costs.size >= keep:
                    kth = float(np.partition(costs, keep - 1)[keep - 1])
        idx = np.concatenate(got_idx)
        costs = np.concatenate(got_cost)
        best = np.argsort(costs, kind="stable")[:keep]
        return ok[idx[best]], costs[best]

    def _grid_clear(
        self,
        exact: Objective,
        X: FloatArray,
        positions: FloatArray,
        which: NDArray[np.int64],
        reach: NDArray[np.bool_],
    ) -> NDArray[np.bool_]:
        """``(P,)``: no obstacle point strictly inside the checked footprint of the grid poses.

        The same test as :meth:`Objective.footprint_hits` (evaluated where ``reach``), decided
        per position where it can be: the nearest J_chassis point (k-d tree) beyond the
        footprint's circumradius clears every heading, one inside its inradius blocks every
        heading; the headings of the other positions are tested against the points within the
        circumradius. Poses outside ``reach`` come out ``False``.
        """
        clear = np.zeros(X.shape[0], dtype=bool)
        pts = exact.chassis_points_world()[:, :2]
        if pts.shape[0] == 0:
            clear[reach] = True
            return clear
        box = self.checked_box
        r_out = self.footprint_radius_m if box is None else box.circumradius_m
        r_in = self.footprint_radius_m if box is None else box.inradius_m
        tree = cKDTree(pts)
        near, _ = tree.query(positions, k=1)
        pos_clear = near > r_out + 1e-9
        pos_hit = near < r_in - 1e-9
        clear[reach & pos_clear[which]] = True
        undecided = np.flatnonzero(reach & ~pos_clear[which] & ~pos_hit[which])
        if undecided.size == 0:
            return clear
        if box is None:  # the rare disc at its rim: the exact test
            clear[undecided] = exact._footprint_hits(X[undecided]) == 0
            return clear
        order = undecided[np.argsort(which[undecided], kind="stable")]
        groups = np.split(order, np.flatnonzero(np.diff(which[order])) + 1)
        for idx in groups:
            centre = positions[which[idx[0]]]
            nb = tree.query_ball_point(centre, r_out + 1e-6)
            if not nb:
                clear[idx] = True
                continue
            rel = pts[nb] - centre  # (N, 2)
            c, s = np.cos(X[idx, 2]), np.sin(X[idx, 2])
            u = c[:, None] * rel[None, :, 0] + s[:, None] * rel[None, :, 1]
            v = c[:, None] * rel[None, :, 1] - s[:, None] * rel[None, :, 0]
            clear[idx] = ~box.contains_uv(u, v).any(axis=1)
        return clear

    def _not_occupied(self, traversable_at: Any, X: FloatArray) -> NDArray[np.bool_]:
        """``(P,)``: no occupied cell under each pose's footprint (unknown cells allowed)."""
        centres, radius = self.footprint_discs(X)
        try:
            flat = np.asarray(
                traversable_at(centres.reshape(-1, 2), radius, allow_unknown=True), dtype=bool
            )
        except Exception as exc:
            raise AnchorAdapterError(
                f"occupancy.traversable_at raised {type(exc).__name__}: {exc}"
            ) from exc
        if flat.shape != (centres.shape[0] * centres.shape[1],):
            raise AnchorAdapterError(
                f"occupancy.traversable_at must return {centres.shape[0] * centres.shape[1]} "
                f"booleans, got shape {flat.shape}"
            )
        return np.asarray(flat.reshape(centres.shape[:2]).all(axis=1), dtype=bool)

    # ------------------------------------------------------------------ helpers
    def _score(
        self, exact: Objective, cands: FloatArray, occupancy: FootprintOccupancy | None
    ) -> tuple[
        FloatArray,
        FloatArray,
        FloatArray,
        NDArray[np.int64],
        NDArray[np.bool_],
        NDArray[np.bool_],
        dict[str, FloatArray],
    ]:
        """Cost and hard checks of candidate poses: (cost, d_out, d_in, hits, free, feasible, terms).

        ``exact.terms(cands)`` and the same checks as ``exact.target_quadrics(cands)`` and
        ``exact.footprint_hits(cands)``, validating the poses and computing their quadric
        coefficients once; the cost is Eq. (7) plus J_reach of those terms
        (:meth:`Objective.total_from_terms`, the fused kernel's J to float64 rounding).
        """
        x = exact._poses(cands)
        coefs = exact._coefficients(x)
        terms = exact._terms(x, coefs)
        costs = exact.total_from_terms(terms)
        d_out, d_in_or_none = exact._target_quadrics(coefs)
        d_in = np.full(x.shape[0], np.inf) if d_in_or_none is None else d_in_or_none
        hits = exact._footprint_hits(x)
        free = np.ones(x.shape[0], dtype=bool)
        if occupancy is not None:
            free = self.footprint_free(occupancy, x)
        ok = (d_out <= 1.0) & (d_in >= 1.0) & (hits == 0) & free
        return costs, d_out, d_in, hits, free, ok, terms

    @staticmethod
    def _stage1_init(
        annulus: ReachAnnulus,
        lo: FloatArray,
        hi: FloatArray,
        objective: Objective,
        current_pose: Pose2,
        target_xy: FloatArray,
        particles: int,
        rng: np.random.Generator,
    ) -> FloatArray:
        """Stratified stage-1 start: bearings phi evenly spread (jittered), r and psi uniform.

        Every other particle faces the target (psi ~ N(0, 0.3)) from 0.5-1.0 r_max. The first
        rows are aligned seeds (behind the target along the approach at 0.85, 0.7 and 0.55 r_max,
        facing d_ee) and the current pose when it lies inside the annulus.
        """
        span = hi - lo
        init = lo + rng.random((particles, 3)) * span
        init[:, 1] = -math.pi + 2.0 * math.pi * (np.arange(particles) + rng.random(particles)) / (
            particles
        )
        # Every other particle starts facing the target (psi ~ 0) at a comfortable range.
        n_odd = particles // 2
        init[1::2, 0] = hi[0] * rng.uniform(0.5, 1.0, n_odd)
        init[1::2, 2] = rng.normal(0.0, 0.3, n_odd)
        seeds = []
        d_ee = objective.approach_xy
        if d_ee is not None:
            phi = math.atan2(-float(d_ee[1]), -float(d_ee[0]))
            for frac in (0.85, 0.7, 0.55):
                seeds.append([frac * float(hi[0]), phi, 0.0])
        polar0 = _poses_to_polar(current_pose.as_array()[None, :], target_xy)[0]
        if np.all(polar0 >= lo) and np.all(polar0 <= hi):
            seeds.append(polar0.tolist())
        if seeds:
            init[: len(seeds)] = np.asarray(seeds)[:particles]
        np.maximum(init, lo, out=init)  # = np.clip(init, lo, hi)
        np.minimum(init, hi, out=init)
        return init

    def _evaluator(
        self, obj: Objective, polar: bool = False, infeasible_cost: float = 0.0
    ) -> Callable[[FloatArray], FloatArray]:
        """``obj``'s swarm cost (:meth:`Objective.evaluator`), compiled with the numba backend."""
        if self.compiled:
            return backend.compiled_evaluator(obj, polar=polar, infeasible_cost=infeasible_cost)
        return obj.evaluator(polar=polar, infeasible_cost=infeasible_cost)

    @staticmethod
    def _swarm(stage: StageConfig) -> ParticleSwarm:
        return ParticleSwarm(
            particles=stage.particles, iterations=stage.iterations, patience=stage.patience
        )

    @staticmethod
    def _stage_result(
        name: str,
        x: FloatArray,
        res: PSOResult,
        obj: Objective,
        elapsed: float,
        particles_xy: FloatArray | None = None,
        *,
        cost: float | None = None,
        evaluations: int | None = None,
    ) -> StageResult:
        return StageResult(
            name=name,
            pose=Pose2.from_array(x),
            cost=res.cost if cost is None else cost,
            evaluations=res.evaluations if evaluations is None else evaluations,
            iterations=res.iterations,
            stop_reason=res.stop_reason.value,
            n_shell_points=obj.n_shell_points,
            n_chassis_points=obj.n_chassis_points,
            time_s=elapsed,
            particles_xy=np.zeros((0, 2)) if particles_xy is None else particles_xy,
        )

    def footprint_free(self, occupancy: Any, X: FloatArray) -> NDArray[np.bool_]:
        """``(P,)``: the footprint of each pose ``(P, 3)`` covers known-free cells of ``occupancy``.

        The disc r_b about each position, or, with :attr:`footprint_box`, the discs covering the
        rectangle at each pose's heading (:meth:`FootprintBox.covering_discs`), all free.

        Raises:
            AnchorAdapterError: ``occupancy.footprint_free`` raised or returned a bad shape.
        """
        X = np.asarray(X, dtype=np.float64)
        if self.checked_box is None:
            return self._free(occupancy, X[:, :2], self.footprint_radius_m)
        centres, radius = self.footprint_discs(X)
        free = self._free(occupancy, centres.reshape(-1, 2), radius)
        return np.asarray(free.reshape(centres.shape[:2]).all(axis=1), dtype=bool)

    def footprint_discs(self, X: ArrayLike) -> tuple[FloatArray, float]:
        """World-frame discs covering the checked footprint of each pose ``(P, 3)``.

        Returns:
            Centres ``(P, K, 2)`` [m] and their radius [m]: the disc r_b about each position
            (K = 1) without a footprint box, else :meth:`FootprintBox.discs_at` of
            :attr:`checked_box`.
        """
        if self.checked_box is None:
            X = np.asarray(X, dtype=np.float64).reshape(-1, 3)
            return X[:, None, :2].copy(), self.footprint_radius_m
        return self.checked_box.discs_at(np.asarray(X, dtype=np.float64))

    @staticmethod
    def _free(occupancy: Any, xy: FloatArray, radius_m: float) -> NDArray[np.bool_]:
        try:
            free = np.asarray(occupancy.footprint_free(np.ascontiguousarray(xy), radius_m))
        except Exception as exc:
            raise AnchorAdapterError(
                f"occupancy.footprint_free raised {type(exc).__name__}: {exc}"
            ) from exc
        if free.shape != (xy.shape[0],):
            raise AnchorAdapterError(
                f"occupancy.footprint_free must return ({xy.shape[0]},) booleans, got {free.shape}"
            )
        return np.asarray(free, dtype=bool)
