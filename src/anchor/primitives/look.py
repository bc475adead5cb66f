"""Point the wrist camera at a remembered target before perceiving it again.

A wrist camera sees only what the arm points it at. After base alignment the chassis faces the
approach the shell favours, which can leave the target outside the camera's field of view from the
stowed arm; before a primitive concludes that a target is not detected, it aims the camera at the
target's last anchor and looks again. The look pose (:func:`look_pose`) puts the TCP at
``(x, 0, z)`` in the arm-base frame, ``z`` a little above the target, its approach axis aimed at
the target (the wrist camera looks roughly along the approach axis). :func:`point_camera_at` tries
a short list of such poses and moves to the first one the IK check accepts.

Both the agent's ``grasp`` and the OK-Robot* baseline (which points its camera at the object before
it captures the grasp and place images) use it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from anchor.geometry import Pose3
from anchor.primitives.context import WorldModel, arm_path_clear_of

__all__ = ["DEFAULT_LOOK_CANDIDATES", "DEFAULT_LOOK_Z_RANGE_M", "look_pose", "point_camera_at"]

DEFAULT_LOOK_CANDIDATES: tuple[tuple[float, float], ...] = (
    (0.15, 0.1),
    (0.15, 0.25),
    (0.25, 0.2),
    (0.05, 0.3),
    (0.25, 0.35),
    (0.35, 0.35),
)
"""(TCP forward offset, height above the target) pairs [m], tried in order. The last two are for
targets near the floor (a basket, a box): there the lower poses clip at the arm base's height
(``DEFAULT_LOOK_Z_RANGE_M``) and aiming the gripper steeply down from there meets the Go2's body,
so without them no look at a floor receptacle is IK-feasible and it is seen only from the side."""

DEFAULT_LOOK_Z_RANGE_M: tuple[float, float] = (0.0, 0.5)
"""Allowed TCP heights of a look pose in the arm-base frame [m]."""


def look_pose(
    target_armbase: ArrayLike,
    x_m: float,
    raise_m: float,
    z_range_m: tuple[float, float] = DEFAULT_LOOK_Z_RANGE_M,
    *,
    along_bearing: bool = False,
) -> Pose3:
    """The TCP pose (arm-base frame) that points the wrist camera at a target.

    Args:
        target_armbase: Target position ``(3,)`` in the arm-base frame [m].
        x_m: TCP offset from the arm base [m]: forward, or with ``along_bearing`` towards the
            target's bearing (for a target well to the side, which a wrist on the forward axis
            cannot face).
        raise_m: TCP height above the target [m], clipped to ``z_range_m``.
        z_range_m: Allowed TCP heights [m].
        along_bearing: Offset the TCP towards the target's bearing instead of straight ahead.

    Returns:
        T_armbase_ee: the TCP at ``(x_m, 0, z)`` (or ``x_m`` along the bearing), its approach
        axis aimed at the target, the closing axis horizontal.
    """
    t = np.asarray(target_armbase, dtype=np.float64).reshape(3)
    lo, hi = z_range_m
    z = float(np.clip(t[2] + raise_m, lo, hi))
    if along_bearing and float(np.hypot(t[0], t[1])) > 1e-6:
        b = t[:2] / float(np.hypot(t[0], t[1]))
        p = np.array([x_m * b[0], x_m * b[1], z])
    else:
        p = np.array([x_m, 0.0, z])
    a = t - p
    norm = float(np.linalg.norm(a))
    a = a / norm if norm > 1e-6 else np.array([1.0, 0.0, 0.0])
    closing = np.cross(np.array([0.0, 0.0, 1.0]), a)
    if float(np.linalg.norm(closing)) < 1e-6:
        closing = np.array([0.0, 1.0, 0.0])
    closing /= np.linalg.norm(closing)
    return Pose3(np.column_stack([a, closing, np.cross(a, closing)]), p)


def point_camera_at(
    world: WorldModel,
    target_world: ArrayLike,
    ik_check: Callable[[Pose3], bool],
    candidates: Sequence[tuple[float, float]] = DEFAULT_LOOK_CANDIDATES,
    z_range_m: tuple[float, float] = DEFAULT_LOOK_Z_RANGE_M,
) -> str:
    """Move the arm to the first IK-feasible look pose at ``target_world`` (world frame, m).

    The ``candidates`` are tried with the TCP offset forward, then towards the target's bearing.

    With an object in the hand (:attr:`WorldModel.held_box_tcp`), a candidate the arm cannot
    reach from the stowed pose with the load clear of the body is skipped.

    Returns:
        ``"ik_infeasible"`` when no candidate passes the IK check, ``"load_blocked"`` when the
        feasible ones would swing the load into the body, else the status value of the arm
        motion (``"succeeded"`` when the camera now points at the target).
    """
    target_armbase = world.arm_base().inverse().apply(np.asarray(target_world, dtype=np.float64))
    status = "ik_infeasible"
    expect = getattr(ik_check, "expect", None)
    if expect is not None:  # a batching IK check solves the candidates together
        expect(
            [
                look_pose(target_armbase, x_m, raise_m, z_range_m, along_bearing=along)
                for along in (False, True)
                for x_m, raise_m in candidates
            ]
        )
    # a carried load must not swing into the robot's body on the way (from the stowed arm)
    load, held = world.held_box_tcp, world.held
    load_check = load is not None and held is not None and world.arm_path_clear is not None
    for along_bearing in (False, True):
        for x_m, raise_m in candidates:
            T_look = look_pose(target_armbase, x_m, raise_m, z_range_m, along_bearing=along_bearing)
            if not ik_check(T_look):
                continue
            if load_check and not arm_path_clear_of(world, str(held), [None, T_look], load):
                status = "load_blocked"
                continue
            result = world.robot.move_to(T_look, timeout_s=world.config.arm_timeout_s)
            status = result.status.value
            if result.ok:
                return status
    return status
