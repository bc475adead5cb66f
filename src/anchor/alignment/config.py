"""Weights, term parameters and swarm schedule of the base-pose refinement."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

from anchor.errors import AnchorValueError

__all__ = ["RefinerConfig", "StageConfig"]


@dataclass(frozen=True, slots=True)
class StageConfig:
    """One swarm stage."""

    particles: int
    """Swarm size."""
    iterations: int
    """Maximum velocity updates."""
    voxel_m: float | None = None
    """Voxel edge [m] the cropped obstacle cloud is merged to (``None``: full resolution)."""
    chassis_pixel_m: float | None = None
    """Floor-plane cell [m] the J_chassis points are merged to instead (the term only sees
    horizontal distances, so stacked points merge exactly); ``None``: as ``voxel_m``."""
    window_xy_m: float = 0.15
    """Stage 2 only: half-width of the (x, y) search window around the stage-1 best [m]."""
    window_theta_rad: float = 0.175
    """Stage 2 only: half-width of the heading window around the stage-1 best [rad]."""
    patience: int = 8
    """Stop after this many iterations without relative improvement above 1e-6."""

    def __post_init__(self) -> None:
        if self.particles < 2 or self.iterations < 0 or self.patience < 1:
            raise AnchorValueError(
                f"stage needs particles >= 2, iterations >= 0, patience >= 1, got {self}"
            )
        if self.voxel_m is not None and not self.voxel_m > 0.0:
            raise AnchorValueError(f"voxel_m must be > 0 or None, got {self.voxel_m}")
        if self.chassis_pixel_m is not None and not self.chassis_pixel_m > 0.0:
            raise AnchorValueError(
                f"chassis_pixel_m must be > 0 or None, got {self.chassis_pixel_m}"
            )
        if not (self.window_xy_m > 0.0 and self.window_theta_rad > 0.0):
            raise AnchorValueError(f"stage windows must be > 0, got {self}")


def _stage1_default() -> StageConfig:
    # voxel_m 0.4 (0.3 until 2026-12-20): a third fewer J_shell points per stage-1 evaluation;
    # the same grid-optimal hits and feasibility recall on the benchmark's scenes 1000-1029 and
    # the held-out 2000-2029 of every family (benchmarks/results/alignment/2026-12-20-*.md).
    return StageConfig(particles=256, iterations=6, voxel_m=0.4, chassis_pixel_m=0.15, patience=3)


def _stage2_default() -> StageConfig:
    return StageConfig(particles=8, iterations=4, voxel_m=None, patience=3)


@dataclass(frozen=True, slots=True)
class RefinerConfig:
    """Weights, term parameters and swarm schedule of the refinement.

    Load from YAML/JSON with ``anchor.config.load_config(RefinerConfig, path)``.
    """

    w_a: float = 1.0
    """Weight of J_align (Eq. 7)."""
    w_s: float = 2.0
    """Weight of J_shell (Eq. 7)."""
    w_c: float = 30.0
    """Weight of J_chassis (Eq. 7)."""
    w_r: float = 1.0
    """Weight of the target-reachability term J_reach."""
    alpha: float = 10.0
    """Sigmoid sharpness alpha of Eq. (9), on the dimensionless quadratic forms d."""
    chassis_sharpness: float = 50.0
    """Softplus sharpness beta of Eq. (10) [1/m]: phi(z) = softplus(beta z), z in metres."""
    reach_sharpness: float = 10.0
    """Softplus sharpness kappa of J_reach (on d_out(t) - 1 and 1 - d_in(t))."""
    delta_m: float = 0.08
    """Footprint safety margin delta of Eq. (10) [m]."""
    footprint_box_margin_m: float = 0.03
    """With a footprint box (:class:`~anchor.types.FootprintBox`): the hard checks use it grown
    by this on every side [m] (base tracking error, the cloud's noise)."""
    ground_clearance_m: float = 0.03
    """Points below this height [m] are floor, not obstacles (the floor is z = 0)."""
    chassis_height_m: float = 1.0
    """Only points up to this height [m] count for J_chassis and the footprint check."""
    floor_object_max_z_m: float = 0.10
    """A target whose lowest point is at most this high [m] stands on the floor: its own points
    count for J_chassis and the footprint check (the body must not stand on a box or basket
    the arm reaches into)."""
    target_radius_m: float = 0.05
    """Without ``target_points_world``: cloud points this close [m] to the target are its own."""
    target_points_tolerance_m: float = 0.01
    """With ``target_points_world``: cloud points this close [m] to one of them are the target's."""
    support_radius_m: float = 0.15
    """J_shell ignores points within this horizontal distance [m] of the target ..."""
    support_depth_m: float = 0.12
    """... and at most this far [m] below it: the support surface the gripper approaches over."""
    crop_epsilon: float = 1e-5
    """Points whose term contribution is below this for every candidate are cropped."""
    occupancy_penalty: float = 100.0
    """Cost added inside the swarms to poses whose footprint is not known free."""
    infeasible_penalty: float = 10.0
    """Cost added in the re-ranking and stage 2 (full-resolution cloud) to poses failing the
    hard checks (target outside the shell, an obstacle point inside the footprint), so the fine
    search stays among feasible poses; 0 lets it follow J alone."""
    stage1: StageConfig = field(default_factory=_stage1_default)
    """Coarse stage over the reach annulus (merged cloud): a wide, short swarm, J_shell in 0.4 m
    voxels (0.3 m until 2026-12-20: the same hits and recall on the benchmark's dev and held-out
    seeds, a third fewer points per evaluation), J_chassis in 0.15 m floor cells."""
    score_candidates: int = 3
    """When the stage-2 best fails the float64 hard checks: stage-2 personal bests (lowest cost
    first) re-scored in float64 with it and the stage-2 centre; the lowest-cost feasible one is
    the result."""
    rerank: int = 16
    """Stage-1 personal bests (lowest coarse cost first) re-scored on the full-resolution cloud;
    the best of them centres stage 2."""
    stage2: StageConfig = field(default_factory=_stage2_default)
    """Fine stage in a window around the re-ranked stage-1 best (full-resolution cloud)."""
    stage1_lattice: int = 4
    """With ``n > 0``: before stage 1, a polar lattice of the annulus (n radii x 4n bearings x n
    headings) is costed on the merged cloud and its best ``particles // 4`` poses replace the
    last random stage-1 starts (0: random starts only). The default 4 (256 lattice poses, 13 %
    of the budget) finds the basins a short random-start swarm misses (synthetic benchmark
    scenes 1000-1029: 30 of 30 hits against 29 of 30 with 0)."""
    stage2_basins: int = 1
    """Fine stages run: around the re-ranked best, then around the next re-ranked candidates
    outside the windows already searched; the lowest stage-2 cost wins."""
    polish_rounds: int = 6
    """After stage 2: rounds of a compass search about its best on the stage-2 objective (each
    round costs the 26 neighbours of a 3 x 3 x 3 stencil, moves to the cheapest if it is
    cheaper, else halves the steps); 0 skips it. Never raises the stage-2 cost."""
    polish_step_m: float = 0.04
    """First position step of the polish [m]."""
    polish_step_deg: float = 4.0
    """First heading step of the polish [deg]."""
    grid_fallback: bool = True
    """When the swarms find no feasible pose: search the 5 cm x 5 deg grid of the whole search
    region (every pose from which the target can be in the shell) and return its cheapest
    feasible pose, or a :class:`~anchor.alignment.FeasibilityCertificate` of why none is."""
    grid_step_m: float = 0.05
    """Position step of that grid [m]."""
    grid_step_deg: float = 5.0
    """Heading step of that grid [deg] (must divide 360)."""
    grid_sectors: int = 8
    """Bearing sectors the certificate reports separately."""
    dtype: Literal["float32", "float64"] = "float32"
    """Kernel dtype inside the swarms (results are always re-scored in float64)."""
    seed: int = 0
    """Default seed of the swarms."""
    backend: Literal["auto", "numpy", "numba"] = "auto"
    """Where the swarms, the kernel, the polish and the cloud split run: ``"numpy"`` (vectorised, the reference
    every reported number was measured with), ``"numba"`` (compiled loops, the ``fast`` extra:
    ``pip install 'anchor-robotics[fast]'``; float32 kernel only) or ``"auto"`` (= numpy: the
    compiled kernel agrees to float32 rounding, not bit for bit, see
    :mod:`anchor.alignment.backend`). The float64 scoring of the result is numpy in every case."""

    def __post_init__(self) -> None:
        for name in (
            "w_a",
            "w_s",
            "w_c",
            "w_r",
            "delta_m",
            "footprint_box_margin_m",
            "ground_clearance_m",
            "occupancy_penalty",
            "infeasible_penalty",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise AnchorValueError(f"RefinerConfig.{name} must be finite and >= 0, got {value}")
        for name in (
            "alpha",
            "chassis_sharpness",
            "reach_sharpness",
            "chassis_height_m",
            "floor_object_max_z_m",
            "target_radius_m",
            "target_points_tolerance_m",
            "support_radius_m",
            "crop_epsilon",
            "polish_step_m",
            "polish_step_deg",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise AnchorValueError(f"RefinerConfig.{name} must be finite and > 0, got {value}")
        if not (math.isfinite(self.support_depth_m) and self.support_depth_m >= 0.0):
            raise AnchorValueError(f"support_depth_m must be >= 0, got {self.support_depth_m}")
        if self.dtype not in ("float32", "float64"):
            raise AnchorValueError(f"dtype must be 'float32' or 'float64', got {self.dtype!r}")
        if self.backend not in ("auto", "numpy", "numba"):
            raise AnchorValueError(
                f"RefinerConfig.backend must be 'auto', 'numpy' or 'numba', got {self.backend!r}"
            )
        if self.backend == "numba" and self.dtype != "float32":
            raise AnchorValueError(
                "RefinerConfig.backend='numba' runs the float32 kernel; use dtype='float32' or "
                f"backend='numpy' (got dtype={self.dtype!r})"
            )
        if not (isinstance(self.score_candidates, int) and self.score_candidates >= 0):
            raise AnchorValueError(
                f"RefinerConfig.score_candidates must be an integer >= 0, got "
                f"{self.score_candidates!r}"
            )
        if not (math.isfinite(self.grid_step_m) and 0.005 <= self.grid_step_m <= 1.0):
            raise AnchorValueError(
                f"RefinerConfig.grid_step_m must be in [0.005, 1] m, got {self.grid_step_m!r}"
            )
        steps = 360.0 / self.grid_step_deg if self.grid_step_deg > 0 else math.nan
        if not (math.isfinite(steps) and abs(steps - round(steps)) < 1e-9 and steps >= 4):
            raise AnchorValueError(
                f"RefinerConfig.grid_step_deg must divide 360 into >= 4 steps, got "
                f"{self.grid_step_deg!r}"
            )
        if not (isinstance(self.grid_sectors, int) and self.grid_sectors >= 1):
            raise AnchorValueError(
                f"RefinerConfig.grid_sectors must be an integer >= 1, got {self.grid_sectors!r}"
            )
        if not (isinstance(self.stage1_lattice, int) and self.stage1_lattice >= 0):
            raise AnchorValueError(
                f"RefinerConfig.stage1_lattice must be an integer >= 0, got {self.stage1_lattice!r}"
            )
        if not (isinstance(self.stage2_basins, int) and self.stage2_basins >= 1):
            raise AnchorValueError(
                f"RefinerConfig.stage2_basins must be an integer >= 1, got {self.stage2_basins!r}"
            )
        if not (isinstance(self.polish_rounds, int) and self.polish_rounds >= 0):
            raise AnchorValueError(
                f"RefinerConfig.polish_rounds must be an integer >= 0, got {self.polish_rounds!r}"
            )
        if not (isinstance(self.rerank, int) and self.rerank >= 1):
            raise AnchorValueError(
                f"RefinerConfig.rerank must be an integer >= 1, got {self.rerank!r}"
            )

    @classmethod
    def paper(cls, **overrides: Any) -> RefinerConfig:
        """Eqs. (7)-(10) literally, solved by the two-stage PSO alone.

        ``J = w_a J_align + w_s J_shell + w_c J_chassis`` with unit weights (the paper gives no
        values), the plain softplus ``phi(z) = log(1 + e^z)`` of Eq. (10) (``beta = 1``), no
        J_reach (``w_r = 0``), no occupancy or infeasibility penalty inside the swarms and no
        grid fallback. The point-set semantics (floor, the target's own points and its support
        surface are not obstacles) and the hard feasibility checks of the result are the same
        as the defaults'. ``overrides`` replace any field (e.g. ``alpha``, ``seed``).
        """
        fields: dict[str, Any] = {
            "w_a": 1.0,
            "w_s": 1.0,
            "w_c": 1.0,
            "w_r": 0.0,
            "chassis_sharpness": 1.0,
            "occupancy_penalty": 0.0,
            "infeasible_penalty": 0.0,
            "grid_fallback": False,
        }
        fields.update(overrides)
        return cls(**fields)

    @property
    def max_evaluations(self) -> int:
        """Cost evaluations of one refinement when nothing has to fall back.

        Both swarms at their iteration limits, the polish, the re-ranking and the final float64
        scoring, counted at its maximum (the polished stage-2 best, then, if its hard checks
        fail, it again, the unpolished stage-2 best when there is a polish, ``score_candidates``
        stage-2 personal bests and the stage-2 centre).
        The grid fallback, which runs only when no swarm candidate is feasible, adds its grid
        poses to ``RefinementResult.evaluations``.
        """
        s1, s2 = self.stage1, self.stage2
        swarms = s1.particles * (s1.iterations + 1) + 4 * self.stage1_lattice**3
        swarms += self.stage2_basins * s2.particles * (s2.iterations + 1)
        swarms += 26 * self.polish_rounds
        scored = 1 + min(self.score_candidates, s2.particles) + 2 + int(self.polish_rounds > 0)
        return swarms + min(self.rerank, s1.particles) + scored
