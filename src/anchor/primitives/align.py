"""``align``: operability-aware base alignment on the latest target anchor (§III-D.2).

The target is the latest anchor of the object in A_t, or x̂_o when it is momentarily undetected.
:class:`~anchor.alignment.BasePoseRefiner` turns it into an operable chassis pose (Eqs. 7-10:
approach alignment, shell intrusion, chassis footprint, target in the shell); the base drives
there along the occupancy grid's path (a short SE(2) motion when already close), then the
primitive re-anchors over ``confirm_frames`` frames and succeeds **only** when ``aligned`` holds
(when only the target's segmentation stability is missing and the latest frame does show it, up
to ``confirm_frames`` more frames are observed first).
Aligning for a grasp (nothing held), ``aligned`` is also checked against the grasps proposed on
the target (:meth:`Align.operable_goal`): when none passes the hand and IK checks from where the
base stands, the base moves on to the cheapest feasible pose of the refiner's grid from
which one does, and re-anchors there.
When every candidate is rejected only because its footprint has not been observed yet (unknown
cells, nothing occupied), the base first drives to where the range scan can sweep it and the
refinement runs again (up to ``observe_footprint_attempts`` times).

With ``use_refiner=False`` (the base-alignment ablation) the endpoint is the naive one: ``standoff_m``
from the detection on the line towards the robot, facing it; success then only needs ``near``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from anchor.alignment.refine import BasePoseRefiner, RefinementResult, RefinementStatus
from anchor.errors import AnchorValueError
from anchor.geometry import FloatArray, Pose2, Pose3
from anchor.predicates.state import ROBOT, SymbolicState
from anchor.primitives.context import (
    Deadline,
    Primitive,
    PrimitiveConfig,
    PrimitiveResult,
    WorldModel,
    motion_failure,
)
from anchor.primitives.find import drive_along_grid_path, occupied_within, path_via, straight_leg
from anchor.primitives.grasp import choose_executable
from anchor.recovery.failures import Failure, FailureKind
from anchor.types import FootprintBox
from anchor.world.occupancy import OccupancyGrid

__all__ = ["Align", "naive_endpoint"]


def naive_endpoint(target_xy: FloatArray, robot_xy: FloatArray, standoff_m: float) -> Pose2:
    """The detection's endpoint: ``standoff_m`` from the target towards the robot, facing it."""
    away = np.asarray(robot_xy, float) - np.asarray(target_xy, float)
    norm = float(np.linalg.norm(away))
    unit = away / norm if norm > 1e-9 else np.array([-1.0, 0.0])
    xy = np.asarray(target_xy, float) + standoff_m * unit
    return Pose2(float(xy[0]), float(xy[1]), math.atan2(-float(unit[1]), -float(unit[0])))


class _NotOccupied:
    """An occupancy view whose footprint test allows unobserved floor (no occupied cell)."""

    def __init__(self, grid: OccupancyGrid) -> None:
        self.grid = grid

    def footprint_free(self, centers_xy: FloatArray, radius_m: float) -> NDArray[np.bool_]:
        """``(P,)``: no occupied cell within ``radius_m`` [m] of each centre ``(P, 2)``."""
        return np.asarray(self.grid.traversable_at(centers_xy, radius_m, allow_unknown=True))


class Align(Primitive):
    """Refine the base pose for a target, drive there, confirm ``aligned``.

    Args:
        config: Primitive settings.
        refiner: The base-pose refiner (``None`` with ``use_refiner=False``).
        fallback_refiner: Tried when ``refiner`` finds no feasible pose (e.g. the same robot with a
            less shrunk shell: less margin, but feasible in tighter spots).
        use_refiner: ``False`` runs the base-alignment ablation (naive endpoint).
        rng: Generator for the refiner's swarms (deterministic per seed).
        grasp_ik: ``f(T_armbase_ee) -> bool``, the grasp primitive's IK check. With it, a pose
            for grasping (nothing held) must also be operable for the grasps proposed on the
            target (:meth:`operable_goal`); ``None``: the shell alone decides.
        arm_clear: The grasp primitive's arm-clearance check (used with ``grasp_ik``).
    """

    name = "align"
    arity = 1
    monitors_holding = True

    def __init__(
        self,
        config: PrimitiveConfig | None = None,
        refiner: BasePoseRefiner | None = None,
        *,
        fallback_refiner: BasePoseRefiner | None = None,
        box_refiners: tuple[BasePoseRefiner, ...] = (),
        use_refiner: bool = True,
        rng: np.random.Generator | None = None,
        grasp_ik: Callable[[Pose3], bool] | None = None,
        arm_clear: Callable[[Pose3, FloatArray], bool] | None = None,
    ) -> None:
        super().__init__(config)
        if use_refiner and refiner is None:
            raise AnchorValueError("Align needs a BasePoseRefiner unless use_refiner=False")
        self.refiner = refiner
        self.fallback_refiner = fallback_refiner
        boxes = {r.checked_box for r in box_refiners}
        if None in boxes or len(boxes) > 1:
            raise AnchorValueError(
                "Align's box_refiners must all check the same footprint_box (one robot body), "
                f"got {sorted(map(str, boxes))}"
            )
        self.box_refiners = tuple(box_refiners)
        self.slot_box: FootprintBox | None = box_refiners[0].checked_box if box_refiners else None
        """The footprint the box refiners check, used to walk into and out of their poses."""
        self.use_refiner = use_refiner
        self.rng = np.random.default_rng(0) if rng is None else rng
        self.grasp_ik = grasp_ik
        self.arm_clear = arm_clear
        self._refined: tuple[BasePoseRefiner, RefinementResult, FloatArray, FloatArray] | None = (
            None
        )

    def _goal(
        self, world: WorldModel, name: str, target: FloatArray, action: str
    ) -> tuple[Pose2 | None, Pose2 | None, Failure | None, dict[str, object]]:
        """(goal, entry pose or ``None``, failure, info) for ``name`` at ``target``."""
        pose = world.robot.pose()
        if not self.use_refiner or self.refiner is None:
            return naive_endpoint(target[:2], pose.xy, self.config.standoff_m), None, None, {}
        anchor = world.anchor_of(name)
        d = target[:2] - pose.xy
        approach = np.array([d[0], d[1], 0.0])
        if float(np.linalg.norm(approach)) < 1e-6:
            approach = np.array([math.cos(pose.theta), math.sin(pose.theta), 0.0])
        if self.config.align_approach == "grasp" and anchor is not None:
            candidates = world.propose(anchor.points_world)
            if len(candidates) > 0:
                axis = np.asarray(candidates.approach_axes[int(np.argmax(candidates.scores))])
                # within about 78 deg of vertical: a top-down grasp, Eq. (8) faces the target
                steep = float(np.linalg.norm(axis[:2])) < 0.2
                approach = np.array([0.0, 0.0, -1.0]) if steep else axis.astype(np.float64)
        obs = world.observation
        cloud = obs.cloud_world if obs is not None else np.zeros((0, 3))
        target_pts = anchor.points_world if anchor is not None else None
        if cloud.shape[0] == 0:
            cloud = target_pts if target_pts is not None else target[None, :]
        refiners = [r for r in (self.refiner, self.fallback_refiner) if r is not None]

        def refine_all(cloud: FloatArray, pose: Pose2) -> tuple[BasePoseRefiner, RefinementResult]:
            """The first refiner's feasible result, else the last refiner's."""
            for refiner in refiners:
                result = refiner.refine(
                    target,
                    approach,
                    cloud,
                    pose,
                    occupancy=world.grid,
                    target_points_world=target_pts,
                    seed=self.rng,
                )
                if result.feasible:
                    break
            return refiner, result

        refiner, result = refine_all(cloud, pose)
        info: dict[str, object] = {}
        observed: list[list[float]] = []
        for _ in range(self.config.observe_footprint_attempts):
            if result.feasible or world.grid is None:
                break
            viewed = self._observe_footprint(world, target, approach, cloud, target_pts)
            if viewed is None:
                break
            observed.append(viewed)
            info["observed_footprints"] = observed
            pose = world.robot.pose()
            obs = world.observation
            if obs is not None and obs.cloud_world.shape[0] > 0:
                cloud = obs.cloud_world
            refiner, result = refine_all(cloud, pose)
        self._refined = (refiner, result, approach, cloud)
        info |= {
            "refiner": refiners.index(refiner),
            "refined_pose": result.pose.as_array().tolist(),
            "refine_cost": result.cost,
            "refine_status": result.status.value,
            "refine_stage": result.stage,
            "refine_time_s": result.time_s,
            # the fine swarm's final particles, for viewers (anchor.viz)
            "particles_xy": result.stages[-1].particles_xy.tolist() if result.stages else [],
        }
        if result.status is not RefinementStatus.UNREACHABLE and not result.feasible:
            boxed = self._box_goal(world, target, approach, cloud, target_pts)
            if boxed is not None:
                goal, entry, box_info = boxed
                return goal, entry, None, info | box_info
        if result.status is RefinementStatus.UNREACHABLE or not result.feasible:
            return (
                None,
                None,
                Failure(
                    FailureKind.NO_FEASIBLE_BASE_POSE,
                    action,
                    {"status": result.status.value, "reasons": list(result.reasons)},
                    "no feasible base pose: " + "; ".join(result.reasons),
                    world.t_last,
                ),
                info,
            )
        return result.pose, None, None, info

    def _box_goal(
        self,
        world: WorldModel,
        target: FloatArray,
        approach: FloatArray,
        cloud: FloatArray,
        target_pts: FloatArray | None,
    ) -> tuple[Pose2, Pose2 | None, dict[str, object]] | None:
        """A pose for the chassis' footprint box where its bounding disc found none.

        The disc (:attr:`RobotModel.footprint_radius_m`) bounds the long, narrow body with up
        to twice its width; beside a floor basket or in a gap between two pieces of furniture
        it rejects every pose. The ``box_refiners`` check the rectangle instead. A pose is
        taken only when the base can get there: its disc is free (drive there as usual) or an
        entry pose exists from which it walks straight in without turning
        (:func:`~anchor.primitives.find.straight_leg`). Returns (goal, entry or ``None``, info).
        """
        grid = world.grid
        if grid is None:
            return None
        radius = world.model.footprint_radius_m
        for k, refiner in enumerate(self.box_refiners):
            result = refiner.refine(
                target,
                approach,
                cloud,
                world.robot.pose(),
                occupancy=grid,
                target_points_world=target_pts,
                seed=self.rng,
            )
            if not result.feasible:
                continue
            info: dict[str, object] = {
                "box_refiner": k,
                "box_refined_pose": result.pose.as_array().tolist(),
            }
            if bool(grid.footprint_free(result.pose.xy[None], radius)[0]):
                return result.pose, None, info
            assert self.slot_box is not None
            entry = straight_leg(world, result.pose, self.slot_box)
            if entry is not None:
                info["entry_pose"] = entry.as_array().tolist()
                return result.pose, entry, info
        return None

    def _stabilise(
        self, world: WorldModel, name: str, state: SymbolicState, predicate: str
    ) -> SymbolicState:
        """Observe up to ``confirm_frames`` more frames while only segmentation stability fails.

        A target the camera has only just picked up again (it was behind the carried item, say)
        is detected in the latest frame but not yet in k of the last m: its track is not stable
        after the usual confirmation frames although nothing else is wrong. Re-anchoring over a
        few more frames (as ``obj_find`` does for a partly occluded target) decides.
        """
        for _ in range(self.config.confirm_frames):
            evidence = state.why("aligned", ROBOT, name)
            note = evidence.note if evidence is not None else ""
            anchor = world.anchor_of(name)
            if "stabl" not in note or anchor is None or not world.seen_now(anchor):
                break
            state = world.refresh(1)
            if state.holds(predicate, ROBOT, name):
                break
        return state

    def operable_goal(
        self, world: WorldModel, name: str, goal: Pose2, target: FloatArray, info: dict[str, object]
    ) -> Pose2:
        """``goal`` (the base pose now), or a pose from which a proposed grasp is executable.

        The dual-ellipsoid shell is a surrogate of where the arm can operate, fitted over
        orientations; it cannot tell whether the grasps this object offers - their approach
        axes and the pre-grasp behind them - are kinematically feasible from a given base pose,
        and near its boundary they often are not (an upright bottle close to the arm base at
        30 degrees to the side: no proposed grasp has IK for grasp and pre-grasp). So the grasps
        proposed on the target's cloud are checked from the current arm-base pose
        (:func:`~anchor.primitives.grasp.choose_executable`: hand clearance, fit, IK of grasp
        and pre-grasp, arm clearance; the best ``operable_candidates`` by proposer score). When
        none is executable, the feasible poses of the refiner's grid
        (:meth:`~anchor.alignment.BasePoseRefiner.grid_search`: known-free footprint, target
        inside the shell) are tried in order of cost, up to ``operable_poses`` poses, and the
        first with an executable grasp replaces ``goal``. ``goal`` is kept when nothing can be
        told (no grasp check, no candidates) or no grid pose does better.
        ``info["grasp_check"]`` records the verdict.
        """
        cfg = self.config
        anchor = world.anchor_of(name)
        if self.grasp_ik is None or cfg.operable_poses <= 0 or anchor is None:
            return goal
        candidates = world.propose(anchor.points_world)
        if len(candidates) == 0:
            info["grasp_check"] = "no grasp candidates"
            return goal
        order = [int(k) for k in np.argsort(-candidates.scores, kind="stable")]
        order = order[: cfg.operable_candidates]
        ik = self.grasp_ik

        def executable(pose: Pose2 | None) -> bool:
            choice = choose_executable(
                world,
                anchor,
                candidates,
                order,
                ik,
                cfg,
                arm_clear=self.arm_clear,
                T_world_armbase=None if pose is None else world.model.arm_base_in_world(pose),
            )
            return choice.index is not None

        if executable(None):
            info["grasp_check"] = "operable"
            return goal
        found = None
        if self._refined is not None and world.grid is not None:
            refiner, _, approach, cloud = self._refined
            found = refiner.grid_search(
                target,
                approach,
                cloud,
                occupancy=world.grid,
                target_points_world=anchor.points_world,
                limit=cfg.operable_poses,
            )
        if found is not None:
            for tried in range(min(cfg.operable_poses, found.poses.shape[0])):
                pose = Pose2.from_array(found.poses[tried])
                if executable(pose):
                    info["grasp_check"] = f"goal not operable; grid pose {tried + 1} is"
                    info["operable_goal_cost"] = float(found.costs[tried])
                    return pose
        info["grasp_check"] = "no operable pose found; goal kept"
        return goal

    def _observe_footprint(
        self,
        world: WorldModel,
        target: FloatArray,
        approach: FloatArray,
        cloud: FloatArray,
        target_pts: FloatArray | None,
    ) -> list[float] | None:
        """Drive to where the best pose's unobserved footprint can be seen; ``None`` if pointless.

        The refiner rejects footprints that are not known free. When the pose it would choose
        without the grid has no occupied cell in its footprint, only unknown ones (floor the
        sensors have not swept yet, e.g. the far side of a table), the base drives along the
        path towards it (unknown cells allowed) to the first point within
        ``observe_footprint_m`` of it or the last known-free point before the path enters
        unknown space, facing it, and observes: the range scan then sweeps the footprint.
        Returns the viewpoint ``[x, y, theta]`` it drove to.
        """
        grid = world.grid
        assert grid is not None and self.refiner is not None
        pose = world.robot.pose()
        probe = self.refiner.refine(
            target, approach, cloud, pose, target_points_world=target_pts, seed=self.rng
        )
        radius = world.model.footprint_radius_m
        probe_pose: Pose2 | None = probe.pose if probe.feasible else None
        overlaps = False
        if probe_pose is not None:
            centres, disc = self.refiner.footprint_discs(probe_pose.as_array())
            overlaps = occupied_within(grid, centres[0], disc)
        if probe_pose is None or overlaps:
            # the unconstrained optimum overlaps furniture: the best pose whose footprint is
            # merely not occupied (unknown floor allowed) is the one worth observing
            unblocked = self.refiner.refine(
                target,
                approach,
                cloud,
                pose,
                occupancy=_NotOccupied(grid),
                target_points_world=target_pts,
                seed=self.rng,
            )
            probe_pose = unblocked.pose if unblocked.feasible else None
        if probe_pose is None:
            return None
        path = grid.shortest_path(pose.xy, probe_pose.xy, radius, allow_unknown=True)
        if not path.ok:
            return None
        waypoints = path.waypoints_xy
        free = grid.footprint_free(waypoints, radius)
        stop = waypoints.shape[0] - 1
        for k in range(1, waypoints.shape[0]):
            near = (
                float(np.linalg.norm(waypoints[k] - probe_pose.xy))
                <= self.config.observe_footprint_m
            )
            if near or not free[k]:
                stop = k if (near and free[k]) else max(k - 1, 0)
                break
        xy = waypoints[stop]
        d = probe_pose.xy - xy
        heading = (
            math.atan2(float(d[1]), float(d[0])) if float(np.linalg.norm(d)) > 1e-6 else pose.theta
        )
        goal = Pose2(float(xy[0]), float(xy[1]), heading)
        via = path_via(waypoints[: stop + 1])
        result = world.robot.navigate_to(goal, via=via, timeout_s=self.config.nav_timeout_s)
        for _ in range(self.config.confirm_frames):
            world.perceive()
        if not result.ok:
            return None
        return [goal.x, goal.y, goal.theta]

    def execute(
        self, world: WorldModel, args: tuple[str, ...], deadline: Deadline, action: str
    ) -> PrimitiveResult:
        """Refine, move, re-anchor; success only when ``aligned`` (``near`` in the ablation)."""
        (name,) = args
        world.robot.home(timeout_s=self.config.arm_timeout_s)
        world.perceive()
        target = world.target_xyz(name)
        if target is None:
            return PrimitiveResult.failed(
                Failure(
                    FailureKind.TARGET_NOT_DETECTED,
                    action,
                    {},
                    f"no anchor and no expected anchor for {name!r}",
                    world.t_last,
                )
            )
        deadline.check()
        goal, entry, failure, info = self._goal(world, name, target, action)
        info["target_xyz"] = target.tolist()
        if failure is not None or goal is None:
            assert failure is not None
            return PrimitiveResult.failed(failure, **info)
        info["goal_pose"] = goal.as_array().tolist()
        pose = world.robot.pose()
        world.slot = None
        drive_failure = drive_along_grid_path(
            world,
            pose,
            goal if entry is None else entry,
            deadline,
            action,
            timeout_s=self.config.nav_timeout_s,
            info=info,
            plan_beyond_m=0.5,
            goal_tolerance=not self.use_refiner,
        )
        if drive_failure is None and entry is not None:
            deadline.check()
            result = world.robot.navigate_to(goal, timeout_s=self.config.nav_timeout_s)
            if not result.ok:
                drive_failure = PrimitiveResult.failed(
                    motion_failure(result, action, arm=False, t=world.t_last), **info
                )
        if drive_failure is not None:
            return drive_failure
        if "box_refined_pose" in info and world.grid is not None and self.slot_box is not None:
            free = world.grid.footprint_free(goal.xy[None], world.model.footprint_radius_m)
            world.slot = None if bool(free[0]) else (goal, self.slot_box)
        state = world.refresh(self.config.confirm_frames)
        here = world.robot.pose()
        info["base_pose_after"] = here.as_array().tolist()
        predicate = "aligned" if self.use_refiner else "near"
        if not state.holds(predicate, ROBOT, name):
            state = self._stabilise(world, name, state, predicate)
        if self.use_refiner and world.held is None and state.holds(predicate, ROBOT, name):
            better = self.operable_goal(world, name, here, target, info)
            if better is not here:
                info["operable_pose"] = better.as_array().tolist()
                drive_failure = drive_along_grid_path(
                    world,
                    here,
                    better,
                    deadline,
                    action,
                    timeout_s=self.config.nav_timeout_s,
                    info=info,
                    plan_beyond_m=0.5,
                    goal_tolerance=False,
                )
                if drive_failure is not None:
                    return drive_failure
                state = world.refresh(self.config.confirm_frames)
                info["base_pose_after"] = world.robot.pose().as_array().tolist()
        if state.holds(predicate, ROBOT, name):
            return PrimitiveResult.success(f"{predicate} {name} confirmed", **info)
        evidence = state.why("aligned", ROBOT, name)
        note = evidence.note if evidence is not None else ""
        anchor = world.anchor_of(name)
        if anchor is None or "not in A_t" in note or "not grounded" in note:
            kind = FailureKind.TARGET_NOT_DETECTED
        elif "stabl" in note:
            kind = FailureKind.UNSTABLE_SEGMENTATION
        else:
            kind = FailureKind.TARGET_OUTSIDE_SHELL
        values = dict(evidence.values) if evidence is not None else {}
        return PrimitiveResult.failed(
            Failure(
                kind,
                action,
                {"note": note, **values},
                f"{predicate} not confirmed: {note}",
                world.t_last,
            ),
            **info,
        )
