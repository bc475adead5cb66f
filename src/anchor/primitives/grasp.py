"""``grasp``: two-frame temporally consistent 6-DoF grasping (§III-D.3, Eq. 11).

Candidates are proposed on the target's segmented cloud in two consecutive frames. Each current
candidate g^(t) is matched to its nearest previous candidate g^(t-1) by the pose distance
``|dt| / tol_t + dtheta / tol_r`` (dtheta the rotation angle between them, with the parallel
gripper's 180-degree symmetry about the approach axis); pairs beyond either tolerance are dropped.
The survivors are ranked by (Eq. 11)

    Score(g^(t), g^(t-1)) = F(g^(t)) * R(g^(t), g^(t-1)),

* F, a thresholded tilt penalty: with tilt the angle between the approach axis and gravity (the
  gravity-aligned top-down approach), F = 1 for tilt <= tilt_free and
  F = exp(-((tilt - tilt_free) / tilt_scale)^2) beyond (small deviations free, large ones sharply
  penalised);
* R = C * s^(t), temporal consistency C = exp(-(dt/tol_t)^2 - (dtheta/tol_r)^2) times the
  proposer's raw confidence.

The best candidate whose grasp and pre-grasp poses pass the IK check is executed (open, pre-grasp,
grasp, close, lift, stow). Closing on nothing (width / current below the loaded-grasp thresholds)
is an ``EMPTY_GRASP``; losing the load while lifting a ``SLIP``; success requires ``holding`` to be
re-anchored (loaded gripper and the object in the wrist ROI).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from anchor.geometry import FloatArray, Pose3
from anchor.predicates.state import ROBOT
from anchor.primitives.context import (
    Deadline,
    Primitive,
    PrimitiveConfig,
    PrimitiveResult,
    WorldModel,
    motion_failure,
)
from anchor.recovery.failures import Failure, FailureKind
from anchor.types import GraspCandidates, GripperReading

__all__ = ["Grasp", "GraspScores", "gripper_path_clear", "score_grasps", "tilt_penalty"]

_FLIP = np.diag([1.0, -1.0, -1.0])
"""180 degrees about the approach axis: the same parallel-jaw grasp."""
_DOWN = np.array([0.0, 0.0, -1.0])


def tilt_penalty(approach_world: FloatArray, free_rad: float, scale_rad: float) -> FloatArray:
    """F of Eq. (11) for approach axes ``(K, 3)``: 1 within ``free_rad`` of straight down."""
    a = np.asarray(approach_world, dtype=np.float64).reshape(-1, 3)
    a = a / np.maximum(np.linalg.norm(a, axis=1, keepdims=True), 1e-12)
    tilt = np.arccos(np.clip(a @ _DOWN, -1.0, 1.0))
    excess = np.maximum(tilt - free_rad, 0.0)
    return np.asarray(np.exp(-((excess / scale_rad) ** 2)), dtype=np.float64)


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
    f = tilt_penalty(current.approach_axes, config.tilt_free_rad, config.tilt_scale_rad)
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
    s = np.clip(rel @ (-a), 0.0, length_m)
    nearest = start - np.outer(s, a)
    d = np.linalg.norm(obstacles_world - nearest, axis=1)
    return int(np.count_nonzero(d <= radius_m)) <= max_points


def _offset(T: Pose3, along_approach_m: float) -> Pose3:
    """``T`` moved by ``along_approach_m`` along its own approach (+x) axis."""
    return Pose3(T.rotation, T.translation + along_approach_m * T.rotation[:, 0])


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

    def _loaded(self, world: WorldModel, reading: GripperReading) -> bool:
        th = world.evaluator.thresholds
        return reading.current_a >= th.loaded_current_a and reading.width_m >= th.min_closed_width_m

    def execute(
        self, world: WorldModel, args: tuple[str, ...], deadline: Deadline, action: str
    ) -> PrimitiveResult:
        """Select, check and execute a grasp of ``args[0]``; success only with ``holding``."""
        (name,) = args
        cfg = self.config
        if world.held == name:
            world.held = None
        world.perceive()
        anchor = world.anchor_of(name)
        t = world.t_last
        if anchor is None or not world.seen_now(anchor):
            return PrimitiveResult.failed(
                Failure(
                    FailureKind.TARGET_NOT_DETECTED,
                    action,
                    {"anchor": None if anchor is None else anchor.id},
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
        first = world.robot.propose(anchor.points_world)
        deadline.check()
        world.perceive()
        anchor2 = world.anchor_of(name)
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
        second = world.robot.propose(anchor2.points_world)
        scores = score_grasps(second, first, cfg)
        order = scores.order(cfg.min_score)
        info: dict[str, object] = {
            "target_xyz": anchor2.centroid.tolist(),
            "candidates": [len(first), len(second)],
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
        T_world_armbase = world.arm_base()
        T_armbase_world = T_world_armbase.inverse()
        cloud = world.obstacles_near(T_world_armbase.translation, 1.2)
        if world.observation is not None and world.observation.cloud_world.shape[0] > 0:
            cloud = np.concatenate([cloud, world.observation.cloud_world])
        lo = anchor2.aabb.lo - 0.01
        hi = anchor2.aabb.hi + 0.01
        obstacles = cloud[~np.all((cloud >= lo) & (cloud <= hi), axis=1)]
        obstacles_armbase = T_armbase_world.apply(obstacles) if obstacles.shape[0] else obstacles
        chosen: tuple[int, Pose3, Pose3] | None = None
        blocked = 0
        for k in order:
            if not gripper_path_clear(
                second.pose(k),
                obstacles,
                cfg.gripper_clearance_m,
                cfg.gripper_length_m,
                cfg.max_obstacle_points,
            ):
                blocked += 1
                continue
            T_grasp = T_armbase_world @ second.pose(k)
            T_pre = _offset(T_grasp, -cfg.pregrasp_offset_m)
            if not (self.ik_check(T_grasp) and self.ik_check(T_pre)):
                continue
            if self.arm_clear is not None and not (
                self.arm_clear(T_grasp, obstacles_armbase)
                and self.arm_clear(T_pre, obstacles_armbase)
            ):
                blocked += 1
                continue
            chosen = (k, T_grasp, T_pre)
            break
        info["blocked_by_obstacles"] = blocked
        if chosen is None:
            return PrimitiveResult.failed(
                Failure(
                    FailureKind.IK_INFEASIBLE,
                    action,
                    {"tried": len(order), "blocked_by_obstacles": blocked},
                    f"none of {len(order)} ranked grasps on {name!r} is collision-free and "
                    "passes the IK check",
                    world.t_last,
                ),
                **info,
            )
        k, T_grasp, T_pre = chosen
        world_grasp = T_world_armbase @ T_grasp
        info.update(
            grasp_position=world_grasp.translation.tolist(),
            grasp_rotation=world_grasp.rotation.tolist(),
            grasp_score=float(scores.score[k]),
            grasp_tilt_factor=float(scores.tilt_factor[k]),
        )
        robot = world.robot
        robot.open_gripper()
        T_above = Pose3(T_pre.rotation, T_pre.translation + np.array([0.0, 0.0, cfg.lift_m]))
        approach = [T_pre, T_grasp]
        if self.ik_check(T_above):
            approach.insert(0, T_above)
        for T in approach:
            deadline.check()
            result = robot.move_to(T, timeout_s=cfg.arm_timeout_s)
            if not result.ok:
                robot.home(timeout_s=cfg.arm_timeout_s)
                return PrimitiveResult.failed(
                    motion_failure(result, action, arm=True, t=world.t_last), **info
                )
        reading = robot.close_gripper()
        if not self._loaded(world, reading):
            robot.open_gripper()
            robot.move_to(T_pre, timeout_s=cfg.arm_timeout_s)
            robot.home(timeout_s=cfg.arm_timeout_s)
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
        lift = Pose3(T_grasp.rotation, T_grasp.translation + np.array([0.0, 0.0, cfg.lift_m]))
        result = robot.move_to(lift, timeout_s=cfg.arm_timeout_s)
        if not result.ok:
            robot.home(timeout_s=cfg.arm_timeout_s)
            return PrimitiveResult.failed(
                motion_failure(result, action, arm=True, t=world.t_last), **info
            )
        robot.home(timeout_s=cfg.arm_timeout_s)
        reading = robot.gripper()
        if not self._loaded(world, reading):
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
