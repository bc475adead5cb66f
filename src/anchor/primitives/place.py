"""``place``: release the held item into the container (§III-D.4).

The camera is first pointed at the container's anchor from where the robot stands
(:func:`~anchor.primitives.look.point_camera_at`) and the anchor re-observed; it then gives the
drop pose: the middle of its points' x-y extent (the opening's
centre, which a one-sided view does not bias the way the centroid is biased) and its surface
height (the top of its points) plus the held item's half height and a safety clearance in z, with
the hand pitched as steeply down as the arm allows: top-down first, then the approach axis
lowered towards the container in ``drop_pitches_rad`` steps (the item sits between the fingers at
the TCP, so any of them releases it over the same point; a chassis-mounted arm often cannot reach
0.5 m out top-down). The drop and a pre-drop pose above it are IK-checked before any motion; the
arm moves there, opens, retreats and stows; the primitive re-anchors and succeeds **only** when
``in(item, container)`` holds (Eq. 2). A missing load before the motion is a ``SLIP``; a release
that does not end in the container a ``PLACEMENT_MISS``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from anchor.geometry import FloatArray, Pose3
from anchor.primitives.context import (
    Deadline,
    Primitive,
    PrimitiveConfig,
    PrimitiveResult,
    WorldModel,
    arm_path_clear_of,
    move_arm_through,
)
from anchor.primitives.look import point_camera_at
from anchor.primitives.verify import VerifyConfig, scene_change
from anchor.recovery.failures import Failure, FailureKind

__all__ = [
    "Place",
    "choose_drop_pose",
    "choose_drop_route",
    "container_centre_xy",
    "drop_position",
    "pitched_rotation",
    "top_down_rotation",
]


def top_down_rotation(yaw: float) -> FloatArray:
    """TCP rotation ``(3, 3)`` (columns approach, closing, binormal) approaching straight down."""
    a = np.array([0.0, 0.0, -1.0])
    c = np.array([math.cos(yaw + math.pi / 2), math.sin(yaw + math.pi / 2), 0.0])
    return np.column_stack([a, c, np.cross(a, c)])


def pitched_rotation(yaw: float, pitch_rad: float) -> FloatArray:
    """TCP rotation ``(3, 3)`` approaching along heading ``yaw``, pitched ``pitch_rad`` down.

    ``pitch_rad`` = pi/2 is :func:`top_down_rotation` (closing axis across the heading), 0 a
    level approach; the closing axis stays horizontal.
    """
    a = np.array(
        [
            math.cos(pitch_rad) * math.cos(yaw),
            math.cos(pitch_rad) * math.sin(yaw),
            -math.sin(pitch_rad),
        ]
    )
    c = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    return np.column_stack([a, c, np.cross(a, c)])


def drop_position(
    container_points_world: FloatArray, item_height_m: float, clearance_m: float
) -> FloatArray:
    """TCP drop position ``(3,)`` [m], world frame.

    x-y: the opening's centre (:func:`container_centre_xy`); z: the container's top + the item's
    half height + ``clearance_m``.
    """
    pts = np.asarray(container_points_world, dtype=np.float64).reshape(-1, 3)
    centre = container_centre_xy(pts)
    top = float(pts[:, 2].max())
    return np.array([centre[0], centre[1], top + 0.5 * item_height_m + clearance_m])


def container_centre_xy(container_points_world: FloatArray) -> FloatArray:
    """The opening's centre ``(2,)`` [m]: the middle of the points' 1st-99th percentile x-y box.

    A container seen from one side shows its near wall's outside and its far wall's inside, so the
    points' centroid sits several centimetres towards the viewer; the extent of those points
    spans the opening from wall to wall, and its middle does not move with the viewpoint.
    """
    pts = np.asarray(container_points_world, dtype=np.float64).reshape(-1, 3)
    lo, hi = np.percentile(pts[:, :2], [1.0, 99.0], axis=0)
    return np.asarray(0.5 * (lo + hi), dtype=np.float64)


DROP_VIA_LIFTS_M = (0.10, 0.20)
"""Heights above the pre-drop pose of the via pose a carried load may swing through [m]."""


def choose_drop_pose(
    world: WorldModel,
    drop_world: FloatArray,
    ik_check: Callable[[Pose3], bool],
    config: PrimitiveConfig,
    route_clear: Callable[[list[Pose3]], bool] | None = None,
) -> tuple[Pose3, Pose3, float] | None:
    """``(T_pre, T_drop, pitch)`` releasing at ``drop_world`` ``(3,)`` [m], or ``None``.

    The hand is pitched as steeply down as the arm allows: top-down first, then the approach
    lowered towards the drop point in ``config.drop_pitches_rad`` steps, each with both wrist
    rolls of the symmetric gripper; the pre-drop pose sits ``pregrasp_offset_m`` above. Both
    poses (arm-base frame) must pass ``ik_check``. With ``route_clear`` (whether the arm can move
    from the stowed pose through the given poses, the load clear), the first candidate with a
    clear route wins (see :func:`drop_route`); when none has one, the first IK-feasible one.
    """
    found = choose_drop_route(world, drop_world, ik_check, config, route_clear)
    if found is None:
        return None
    route, pitch = found
    return route[-2], route[-1], pitch


def choose_drop_route(
    world: WorldModel,
    drop_world: FloatArray,
    ik_check: Callable[[Pose3], bool],
    config: PrimitiveConfig,
    route_clear: Callable[[list[Pose3]], bool] | None = None,
) -> tuple[list[Pose3], float] | None:
    """``(poses, pitch)``: the TCP poses from the stowed arm to the release, ending ``T_pre, T_drop``.

    As :func:`choose_drop_pose`; the route is ``[T_pre, T_drop]``, or, when swinging the load
    straight there is not clear, ``[T_via, T_pre, T_drop]`` with ``T_via`` the pre-drop pose
    raised by one of :data:`DROP_VIA_LIFTS_M` (the load passes above the body and the scene).
    """
    drop = np.asarray(drop_world, dtype=np.float64).reshape(3)
    T_world_armbase = world.arm_base()
    T_armbase_world = T_world_armbase.inverse()
    base_yaw = world.robot.pose().theta
    out = drop[:2] - T_world_armbase.translation[:2]
    heading = math.atan2(float(out[1]), float(out[0])) if np.linalg.norm(out) > 1e-6 else 0.0
    candidates: list[tuple[Pose3, Pose3, float]] = []
    for pitch in config.drop_pitches_rad:
        R = (
            top_down_rotation(base_yaw)
            if pitch >= math.pi / 2 - 1e-9
            else pitched_rotation(heading, pitch)
        )
        # either wrist roll of the symmetric gripper (pi about the approach axis)
        for R_roll in (R, R @ np.diag([1.0, -1.0, -1.0])):
            T_drop = T_armbase_world @ Pose3(R_roll, drop)
            T_pre = Pose3(
                T_drop.rotation,
                T_drop.translation + np.array([0.0, 0.0, config.pregrasp_offset_m]),
            )
            candidates.append((T_pre, T_drop, float(pitch)))
    expect = getattr(ik_check, "expect", None)
    if expect is not None:  # a batching IK check solves the candidates together
        expect([T for T_pre, T_drop, _ in candidates for T in (T_pre, T_drop)])
    feasible = [(a, b, p) for a, b, p in candidates if ik_check(a) and ik_check(b)]
    if not feasible:
        return None
    if route_clear is None:
        return [feasible[0][0], feasible[0][1]], feasible[0][2]
    for T_pre, T_drop, pitch in feasible:
        routes = [[T_pre, T_drop]]
        for lift in DROP_VIA_LIFTS_M:
            T_via = Pose3(T_pre.rotation, T_pre.translation + np.array([0.0, 0.0, lift]))
            routes.append([T_via, T_pre, T_drop])
        for route in routes:
            if (len(route) == 2 or ik_check(route[0])) and route_clear(route):
                return route, pitch
    return [feasible[0][0], feasible[0][1]], feasible[0][2]


class Place(Primitive):
    """Drop the held item above the centre of the container's opening; success only with ``in``.

    Args:
        config: Primitive settings.
        ik_check: ``f(T_armbase_ee) -> bool``, whether a TCP pose is kinematically feasible.
    """

    name = "place"
    arity = 2

    def __init__(
        self, config: PrimitiveConfig | None = None, ik_check: Callable[[Pose3], bool] | None = None
    ) -> None:
        super().__init__(config)
        self.ik_check = ik_check if ik_check is not None else (lambda T: True)
        self.verify = VerifyConfig()
        """Thresholds of the scene-change check on the container."""

    def execute(
        self, world: WorldModel, args: tuple[str, ...], deadline: Deadline, action: str
    ) -> PrimitiveResult:
        """Place ``args[0]`` into ``args[1]``."""
        item, container = args
        cfg = self.config
        world.perceive()
        reading = world.robot.gripper()
        if not world.evaluator.thresholds.loaded(reading):
            return PrimitiveResult.failed(
                Failure(
                    FailureKind.SLIP,
                    action,
                    {"width_m": reading.width_m, "current_a": reading.current_a},
                    f"{item!r} is no longer in the gripper",
                    world.t_last,
                )
            )
        change = scene_change(world, container, self.verify, container=True)
        if change is not None:
            where = f"moved {change.distance_m:.2f} m" if change.kind == "moved" else "is gone"
            return PrimitiveResult.failed(
                Failure(
                    FailureKind.SCENE_CHANGED,
                    action,
                    {"object": container, **change.to_dict()},
                    f"container {container!r} {where} since it was anchored",
                    world.t_last,
                    escalate=True,
                )
            )
        box = world.anchor_of(container)
        if box is None:
            return PrimitiveResult.failed(
                Failure(
                    FailureKind.TARGET_NOT_DETECTED,
                    action,
                    {},
                    f"container {container!r} not detected",
                    world.t_last,
                )
            )
        # look at the container from close by first: the anchor from the approach is often a
        # far, one-sided view (a low box's near wall), and a drop point from it misses
        look = point_camera_at(world, box.centroid, self.ik_check)
        for _ in range(cfg.confirm_frames):
            deadline.check()
            world.perceive()
            fresh = world.anchor_of(container)
            if fresh is not None and world.seen_now(fresh):
                box = fresh
                break
        held = world.anchor_of(item)
        height = float(held.aabb.extent[2]) if held is not None else 0.05
        drop = drop_position(box.points_world, height, cfg.drop_clearance_m)
        info: dict[str, object] = {
            "look": look,
            "drop_position": drop.tolist(),
            "container_xyz": box.centroid.tolist(),
        }
        load = world.held_box_tcp
        route_clear = None
        if world.arm_path_clear is not None and load is not None:

            def route_clear(route: list[Pose3]) -> bool:
                return arm_path_clear_of(world, item, [None, *route], load)

        chosen = choose_drop_route(world, drop, self.ik_check, cfg, route_clear)
        if chosen is not None:
            info["drop_pitch_rad"] = chosen[1]
            info["drop_via"] = len(chosen[0]) > 2
            if route_clear is not None:
                info["load_route_clear"] = route_clear(chosen[0])
        if chosen is None:
            return PrimitiveResult.failed(
                Failure(
                    FailureKind.IK_INFEASIBLE,
                    action,
                    info,
                    f"drop pose above {container!r} fails the IK check",
                    world.t_last,
                ),
                **info,
            )
        route = chosen[0]
        T_pre, T_drop = route[-2], route[-1]
        robot = world.robot
        arm_failure = move_arm_through(
            world,
            route,
            deadline,
            action,
            timeout_s=cfg.arm_timeout_s,
            info=info,
            home_on_failure=True,
        )
        if arm_failure is not None:
            return arm_failure
        # one frame at the drop pose: the carried item's anchor follows the hand there, so the
        # release is judged from where the item was let go, not from where the arm was stowed
        world.perceive()
        robot.open_gripper()
        world.release()  # the item's anchor stays where it was let go
        robot.move_to(T_pre, timeout_s=cfg.arm_timeout_s)
        # re-anchor from above the container: from the stowed pose a low container's content is
        # often out of view, and from the pre-drop pose it can be nearer than the depth camera's
        # minimum range; rise to ``view_lift_m`` above the drop, or back off along the approach
        # axis by as much, when the arm can
        views = (
            Pose3(T_drop.rotation, T_drop.translation + frac * cfg.view_lift_m * step)
            for step in (np.array([0.0, 0.0, 1.0]), -T_drop.rotation[:, 0])
            for frac in (1.0, 0.7)
        )
        T_view = next((T for T in views if self.ik_check(T)), None)
        if T_view is not None:
            robot.move_to(T_view, timeout_s=cfg.arm_timeout_s)
        state = world.refresh(cfg.confirm_frames)
        robot.home(timeout_s=cfg.arm_timeout_s)
        if not state.holds("in", item, container):
            # from close above, a small container can sit inside the depth camera's minimum
            # range; look once more from the stowed arm, which sees it from farther off
            state = world.refresh(cfg.confirm_frames)
        if state.holds("in", item, container):
            return PrimitiveResult.success(f"in {item} {container} confirmed", **info)
        evidence = state.why("in", item, container)
        note = evidence.note if evidence is not None else "no evidence"
        values = dict(evidence.values) if evidence is not None else {}
        return PrimitiveResult.failed(
            Failure(
                FailureKind.PLACEMENT_MISS,
                action,
                {"note": note, **values},
                f"in {item} {container} not re-anchored after release: {note}",
                world.t_last,
            ),
            **info,
        )
