"""OK-Robot*'s grasp and place steps, open loop, inside OK-Robot's retry loop.

Reproduce ``ok-robot-hw/run.py::run_manipulation`` and ``run.py::run_place``: each step runs the
retry loop (:func:`~anchor.baselines.okrobot.retry.manipulation_tries`) around one try per image;
the grasp try is ``ObjectHandler.pickup`` (OK-Robot's ranking, then the first proposal the hand
can execute), the place try ``ObjectHandler.place`` (OK-Robot's place point). Neither step checks
its outcome: OK-Robot's ``HelloRobot.pickup`` closes the gripper until it meets resistance and
reports nothing, and ``run_place`` opens it above the point and returns; whether the item ended up
in the receptacle is for the episode's ground truth to say. The gripper's readings are recorded in
the trace, not acted on.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from anchor.baselines.okrobot.config import OKRobotConfig
from anchor.baselines.okrobot.grasp_ranking import okrobot_grasp_ranking
from anchor.baselines.okrobot.placement import okrobot_place_point
from anchor.baselines.okrobot.retry import RetryOutcome, manipulation_tries
from anchor.geometry import FloatArray, Pose3
from anchor.primitives.context import (
    Deadline,
    Primitive,
    PrimitiveConfig,
    PrimitiveResult,
    WorldModel,
    move_arm_through,
)
from anchor.primitives.grasp import choose_executable, execute_grasp
from anchor.primitives.look import look_pose as shared_look_pose
from anchor.primitives.place import choose_drop_pose
from anchor.recovery.failures import Failure, FailureKind
from anchor.world.anchors import ObjectAnchor

__all__ = ["OKRobotGrasp", "OKRobotPlace", "look_pose"]

_GRIPPER_SIGNALS = (FailureKind.EMPTY_GRASP, FailureKind.SLIP)
"""Outcomes only the gripper's own signals reveal; OK-Robot does not read them."""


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


def _exhausted(
    outcome: RetryOutcome, name: str, action: str, world: WorldModel, what: str
) -> PrimitiveResult:
    """The step's failure after the loop used every image without an executable pose."""
    info = outcome.info()
    if outcome.detections == 0:
        return PrimitiveResult.failed(
            Failure(
                FailureKind.TARGET_NOT_DETECTED,
                action,
                {"tries": outcome.images},
                f"{name!r} not detected in any of {outcome.images} images",
                world.t_last,
            ),
            **info,
        )
    kind = FailureKind.NO_GRASP_CANDIDATE if what == "grasp" else FailureKind.IK_INFEASIBLE
    return PrimitiveResult.failed(
        Failure(
            kind,
            action,
            {"tries": outcome.images, "detections": outcome.detections},
            f"no executable {what} pose on {name!r} in {outcome.images} images",
            world.t_last,
        ),
        **info,
    )


def _with(result: PrimitiveResult, outcome: RetryOutcome) -> PrimitiveResult:
    """``result`` with the loop's record added to its geometry."""
    geometry = {**dict(result.geometry), **outcome.info()}
    if result.failure is not None:
        return PrimitiveResult.failed(result.failure, **geometry)
    return PrimitiveResult.success(result.message, **geometry)


class OKRobotGrasp(Primitive):
    """OK-Robot's pick: the retry loop around OK-Robot's grasp choice, executed open loop.

    Each try (one image in which the target is detected: up to ``confirm_frames`` frames, the
    agent's perception setting) asks the shared proposer for proposals on the target's segment,
    ranks them by OK-Robot's rule (:func:`okrobot_grasp_ranking`: mask filter, score guard,
    ``score - 0.1 angle**4``) and executes the first one the hand can (the detector-level
    collision and width checks and the arm's IK of the shared stack,
    :func:`~anchor.primitives.grasp.choose_executable`, standing in for AnyGrasp's collision
    detection; OK-Robot's Stretch reaches any pose in front of it, the X5 does not) with the shared
    motion (:func:`~anchor.primitives.grasp.execute_grasp`). No proposal in the mask, or none
    executable, is OK-Robot's "no pose": the loop tries again. The agent's arm-link clearance
    applies too: a contact of the arm with the scene is a fault of the platform, not a rule of
    OK-Robot's. Once a grasp is executed the step
    reports success whatever the gripper felt (open loop).

    Args:
        config: Primitive settings (shared with the agent: offsets, timeouts).
        ik_check: ``f(T_armbase_ee) -> bool`` (the agent's IK check).
        okrobot: Baseline settings.
        arm_clear: ``f(T_armbase_ee, obstacles_armbase (N, 3)) -> bool``, the agent's arm-link
            clearance (``None``: not checked); the arm must not touch the scene.
    """

    name = "grasp"
    arity = 1

    def __init__(
        self,
        config: PrimitiveConfig | None = None,
        ik_check: Callable[[Pose3], bool] | None = None,
        okrobot: OKRobotConfig | None = None,
        *,
        arm_clear: Callable[[Pose3, FloatArray], bool] | None = None,
    ) -> None:
        super().__init__(config)
        self.ik_check = ik_check if ik_check is not None else (lambda T: True)
        self.okrobot = OKRobotConfig() if okrobot is None else okrobot
        self.arm_clear = arm_clear

    def execute(
        self, world: WorldModel, args: tuple[str, ...], deadline: Deadline, action: str
    ) -> PrimitiveResult:
        """Run the loop on ``args[0]``; success once a grasp has been executed."""
        (name,) = args
        world.perceive()

        def attempt(anchor: ObjectAnchor, crop: bool) -> PrimitiveResult | None:
            return self._try(world, name, anchor, crop, deadline, action)

        outcome = manipulation_tries(
            world, name, self.ik_check, self.okrobot, deadline, action, attempt
        )
        if outcome.result is None:
            return _exhausted(outcome, name, action, world, "grasp")
        return _with(outcome.result, outcome)

    def _try(
        self,
        world: WorldModel,
        name: str,
        anchor: ObjectAnchor,
        crop: bool,
        deadline: Deadline,
        action: str,
    ) -> PrimitiveResult | None:
        cfg = self.config
        obs = world.observation
        if obs is None:
            return None
        proposals = world.propose(anchor.points_world)
        ranking = okrobot_grasp_ranking(
            proposals,
            anchor.points_world,
            obs.camera_pose,
            world.model.camera,
            angle_weight=self.okrobot.angle_weight,
            rescore_min_score=self.okrobot.rescore_min_score,
            crop=crop,
        )
        if ranking.best is None:
            return None
        choice = choose_executable(
            world,
            anchor,
            proposals,
            [int(k) for k in ranking.order],
            self.ik_check,
            cfg,
            arm_clear=self.arm_clear,
        )
        if choice.index is None or choice.T_grasp is None or choice.T_pre is None:
            return None
        k = choice.index
        world_grasp = world.arm_base() @ choice.T_grasp
        info: dict[str, object] = {
            "target_xyz": anchor.centroid.tolist(),
            "candidates": len(proposals),
            "in_mask": int(np.count_nonzero(ranking.in_mask)),
            "crop": crop,
            **choice.counts(),
            "grasp_position": world_grasp.translation.tolist(),
            "grasp_rotation": world_grasp.rotation.tolist(),
            "grasp_score": float(ranking.scores[k]),
            "grasp_angle_rad": float(ranking.angles_rad[k]),
        }
        failed = execute_grasp(
            world, name, choice.T_grasp, choice.T_pre, self.ik_check, cfg, deadline, action, info
        )
        reading = world.robot.gripper()
        info.update(gripper_width_m=reading.width_m, gripper_current_a=reading.current_a)
        if failed is not None and failed.failure is not None:
            if failed.failure.kind not in _GRIPPER_SIGNALS:
                return failed
            # open loop: OK-Robot does not read the gripper; it carries on as if it held the item
            info["gripper_signal"] = failed.failure.kind.value
            return PrimitiveResult.success(f"grasp of {name} executed", **info)
        world.held = name
        return PrimitiveResult.success(f"grasp of {name} executed", **info)


class OKRobotPlace(Primitive):
    """OK-Robot's place: the retry loop around OK-Robot's place point, released open loop.

    Each try (one image in which the receptacle is detected) computes OK-Robot's place point
    (:func:`okrobot_place_point`) from the receptacle's segment and releases there with the
    shared release motion (top-down when the arm reaches, else pitched towards the point:
    :func:`~anchor.primitives.place.choose_drop_pose`); a point the arm cannot reach is "no pose"
    and the loop tries again. After the release the arm stows and the step reports success: no
    perception check (OK-Robot's ``run_place`` has none).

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
        """Run the loop on the receptacle ``args[1]``; success once the gripper has opened."""
        item, container = args
        world.perceive()

        def attempt(anchor: ObjectAnchor, crop: bool) -> PrimitiveResult | None:
            return self._try(world, item, container, anchor, deadline, action)

        outcome = manipulation_tries(
            world, container, self.ik_check, self.okrobot, deadline, action, attempt
        )
        if outcome.result is None:
            return _exhausted(outcome, container, action, world, "place")
        return _with(outcome.result, outcome)

    def _try(
        self,
        world: WorldModel,
        item: str,
        container: str,
        box: ObjectAnchor,
        deadline: Deadline,
        action: str,
    ) -> PrimitiveResult | None:
        cfg = self.config
        drop = okrobot_place_point(
            box.points_world, world.robot.pose().xy, clearance_m=self.okrobot.place_clearance_m
        )
        chosen = choose_drop_pose(world, drop, self.ik_check, cfg)
        if chosen is None:
            return None
        T_pre, T_drop, pitch = chosen
        info: dict[str, object] = {
            "drop_position": drop.tolist(),
            "container_xyz": box.centroid.tolist(),
            "drop_pitch_rad": pitch,
        }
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
        return PrimitiveResult.success(f"released {item} above {container}", **info)
