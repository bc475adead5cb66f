"""OK-Robot's manipulation retry loop: centre on the object, then other camera tilts and base shifts.

Reproduces the two halves of OK-Robot's loop (the rules, not the code):

* ``ok-robot-manipulation/src/anygrasp_manipulation/object_handler.py::ObjectHandler.manipulate``
  (the workstation): at most 11 images per step; when the first image detects the object the
  robot is centred on its bounding box (``ObjectHandler.center_robot``: a base move that brings
  the box centre onto the camera's centre column, a head tilt onto its centre row) and the step
  starts again from there; a later image that finds no object, or no grasp pose, asks for another
  try; the 11th image is the last (``crop_flag``: no mask filter, no angle penalty).
* ``ok-robot-hw/utils/grasper_utils.py::capture_and_process_image`` (the robot): after a failed
  try, the head tilts by -0.1 then +0.1 rad from the centred tilt; after both, the base moves
  0.1 m sideways (then 0.2 m the other way, then 0.1 m back) and the tilts start again; after the
  last move back it gives up on the next failure. ``run.py::run_manipulation`` / ``run_place``
  then move the base back to where the step began (the point the navigation map vouched for).

Adapted to a front-mounted arm with a wrist camera: the Stretch's base moves along its drive axis,
which is across its side-facing camera's view, so "sideways" here is a lateral step of the
holonomic Go2 (heading kept); centring puts the box centre straight ahead of the arm base (the
Stretch's camera column over the arm's plane); a head tilt is the wrist camera aimed
``r * tan(tilt)`` above or below the box centre, ``r`` the horizontal distance from the arm base;
the arm is stowed before each base move. A lateral step whose centre would stand in a cell
OK-Robot's own inflated map blocks is not taken (the try is made from where the base is): the
base must not touch the scene.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from anchor.baselines.okrobot.config import OKRobotConfig
from anchor.baselines.okrobot.navigation import inflation_radius, navigation_array
from anchor.baselines.okrobot.navigation_map import blocked_cells, inflation_cells_for
from anchor.geometry import FloatArray, Pose2, Pose3
from anchor.primitives.context import Deadline, PrimitiveResult, WorldModel, motion_failure
from anchor.primitives.look import point_camera_at
from anchor.world.anchors import ObjectAnchor

__all__ = ["RetryOutcome", "View", "manipulation_tries", "view_schedule"]


@dataclass(frozen=True, slots=True)
class View:
    """Where one image of the loop is taken, relative to the centred pose."""

    base_offset_m: float
    """Lateral offset of the base from the centred pose, +left of its heading [m]."""
    tilt_rad: float
    """Camera tilt from the centred aim, + up [rad]."""


def view_schedule(config: OKRobotConfig) -> tuple[View, ...]:
    """The views after centring, in order (``capture_and_process_image``'s sequence).

    At each base offset (0, then the running sum of ``side_shifts_m`` but the last) the centred
    tilt and then each of ``tilt_offsets_rad``; finally the centred view at the last offset (0 m
    with OK-Robot's shifts). OK-Robot's values give 10 views.
    """
    offsets = [0.0]
    for shift in config.side_shifts_m:
        offsets.append(offsets[-1] + shift)
    views: list[View] = []
    for offset in offsets[:-1]:
        views.append(View(offset, 0.0))
        views.extend(View(offset, tilt) for tilt in config.tilt_offsets_rad)
    views.append(View(offsets[-1], 0.0))
    return tuple(views)


Attempt = Callable[[ObjectAnchor, bool], PrimitiveResult | None]
"""One try on a detected object: ``f(anchor, crop) -> result``, ``None`` for "no pose, try again"."""


@dataclass(slots=True)
class RetryOutcome:
    """How the loop ended."""

    result: PrimitiveResult | None
    """The attempt's result (success or its execution failure), a base motion failure, or
    ``None`` when every image was used without an executable pose."""
    images: int = 0
    """Images taken [-]."""
    detections: int = 0
    """Images in which the object was detected [-]."""
    log: list[dict[str, object]] = field(default_factory=list)
    """One entry per image: view, whether detected, what happened."""

    def info(self) -> dict[str, object]:
        """The loop's record for a primitive's trace."""
        return {"tries": self.images, "detections": self.detections, "try_log": self.log}


def _left(pose: Pose2) -> FloatArray:
    return np.array([-math.sin(pose.theta), math.cos(pose.theta)])


def _detect(world: WorldModel, name: str, deadline: Deadline) -> tuple[ObjectAnchor | None, str]:
    """The object's anchor for this image, and whether it is ``"fresh"`` or ``"tracked"``.

    Up to ``confirm_frames`` frames; the first that segments the object gives the fresh anchor.
    Without one, the tracker's anchor of the object, when it still holds one: the agent's place
    step falls back on it the same way (a held item in front of the wrist camera can hide the
    receptacle, which OK-Robot's head camera would see past). ``(None, "")`` otherwise.
    """
    for _ in range(world.config.confirm_frames):
        deadline.check()
        world.perceive()
        anchor = world.anchor_of(name)
        if anchor is not None and world.seen_now(anchor):
            return anchor, "fresh"
    anchor = world.anchor_of(name)
    return (anchor, "tracked") if anchor is not None else (None, "")


def _aim(world: WorldModel, centre: FloatArray, tilt_rad: float) -> FloatArray:
    """The point to aim the camera at for ``tilt_rad`` off the centred aim at ``centre``."""
    if tilt_rad == 0.0:
        return centre
    r = float(np.linalg.norm(centre[:2] - world.arm_base().translation[:2]))
    return np.asarray(centre + np.array([0.0, 0.0, r * math.tan(tilt_rad)]), dtype=np.float64)


def _standable(world: WorldModel, goal: Pose2, config: OKRobotConfig) -> bool:
    """Whether ``goal``'s cell is free in OK-Robot's inflated navigation map (or there is none)."""
    cells = navigation_array(world, world.robot.pose(), config)
    if cells is None:
        return True
    radius = inflation_radius(world, config)
    blocked = blocked_cells(cells, inflation_cells_for(radius, cells.resolution_m))
    row, col = (math.floor(v + 0.5) for v in cells.cell_of(goal.xy))
    h, w = cells.shape
    return 0 <= row < h and 0 <= col < w and not bool(blocked[row, col])


def _move_base(
    world: WorldModel, goal: Pose2, config: OKRobotConfig, action: str
) -> tuple[PrimitiveResult | None, str]:
    """Stow the arm and step the base to ``goal``; ``(failure or None, what happened)``."""
    if world.robot.pose().distance_to(goal) < 0.01:
        return None, "in place"
    if not _standable(world, goal, config):
        return None, "blocked"
    world.robot.home(timeout_s=world.config.arm_timeout_s)
    result = world.robot.navigate_to(goal, timeout_s=world.config.nav_timeout_s)
    if not result.ok:
        return PrimitiveResult.failed(
            motion_failure(result, action, arm=False, t=world.t_last)
        ), result.status.value
    return None, "moved"


def manipulation_tries(
    world: WorldModel,
    name: str,
    ik_check: Callable[[Pose3], bool],
    config: OKRobotConfig,
    deadline: Deadline,
    action: str,
    attempt: Attempt,
) -> RetryOutcome:
    """Run OK-Robot's retry loop on ``name`` with ``attempt`` as the per-image try.

    The first image is aimed at the object's anchor (or its expected position); when it detects
    the object the base is centred on the box and the views of :func:`view_schedule` follow from
    there, else the views follow from where the base stands (OK-Robot centres only on the first
    image). At most ``config.max_tries`` images; the last passes ``crop=True``. The base returns to
    where the step began when it has moved.
    """
    out = RetryOutcome(None)
    start = world.robot.pose()
    aim = world.target_xyz(name)
    if aim is None:
        return out
    views = view_schedule(config)
    origin = start
    k = 0
    while out.images < config.max_tries and k < len(views):
        view = views[k]
        entry: dict[str, object] = {"base_offset_m": view.base_offset_m, "tilt_rad": view.tilt_rad}
        goal_xy = origin.xy + view.base_offset_m * _left(origin)
        failed, moved = _move_base(
            world, Pose2(float(goal_xy[0]), float(goal_xy[1]), origin.theta), config, action
        )
        entry["base"] = moved
        if failed is not None:
            out.result = failed
            out.log.append(entry)
            return out
        entry["look"] = point_camera_at(
            world,
            _aim(world, aim, view.tilt_rad),
            ik_check,
            config.look_candidates,
            config.look_z_range_m,
        )
        out.images += 1
        anchor, segment = _detect(world, name, deadline)
        entry["detected"] = segment or False
        if anchor is None:
            out.log.append(entry)
            k += 1
            continue
        out.detections += 1
        aim = np.asarray(anchor.aabb.center, dtype=np.float64)
        if out.images == 1:
            # centre_robot: the box centre straight ahead of the arm base
            lateral = float(
                (aim[:2] - world.arm_base().translation[:2]) @ _left(world.robot.pose())
            )
            here = world.robot.pose()
            origin_xy = here.xy + lateral * _left(here)
            centred = Pose2(float(origin_xy[0]), float(origin_xy[1]), here.theta)
            # a centred pose the inflated map blocks is not taken: the tries start from here
            origin = centred if _standable(world, centred, config) else here
            entry["centre_shift_m"] = lateral if origin is centred else 0.0
            out.log.append(entry)
            continue
        result = attempt(anchor, out.images == config.max_tries)
        entry["outcome"] = "no pose" if result is None else ("ok" if result.ok else "failed")
        out.log.append(entry)
        if result is not None:
            out.result = result
            break
        k += 1
    if world.robot.pose().distance_to(start) >= 0.01:
        world.robot.home(timeout_s=world.config.arm_timeout_s)
        back = world.robot.navigate_to(start, timeout_s=world.config.nav_timeout_s)
        if not back.ok and (out.result is None or out.result.ok):
            out.result = PrimitiveResult.failed(
                motion_failure(back, action, arm=False, t=world.t_last)
            )
    return out
