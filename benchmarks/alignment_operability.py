"""Ground-truth checks of a base pose on the Go2/ARX in a benchmark scene (``alignment_scenes``).

A pose is *operable* when

* the Go2's footprint rectangle (FACTS §2: x -0.38 ... 0.34 m, y +-0.165 m, not grown) overlaps
  no scene box that reaches below the trunk top (0.39 m, FACTS §2: 0.33-0.39 m), and
* for at least one of six approach directions (level towards the target, pitched 30 and 60 deg
  down, straight down, level turned +-30 deg) the X5 arm model has a collision-checked IK
  solution (self, body and floor collisions; 4 restarts) with the TCP at the target, and the
  chain through its joints (sampled every 2 cm) keeps 4 cm from every scene box but the target.

Boxes, not the sampled cloud, decide: this is the scene's truth, independent of the refiner's
view of it.
"""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np

from anchor.geometry import Pose2, Pose3

TRUNK_TOP_M = 0.39
"""Highest trunk top of the standing Go2 [m] (FACTS §2, 0.33-0.39 m)."""
LINK_CLEARANCE_M = 0.04
"""Clearance of the arm's joint chain from scene boxes [m] (the agent's arm-clearance check)."""


@functools.lru_cache(maxsize=1)
def robot():
    """(arm model, T_base_armbase, FootprintBox) of the shipped Go2/ARX."""
    from anchor.robots.go2_arx import model

    return model.arm_model(), model.mount_pose(), model.robot_model().footprint_box


def _rect_corners(pose_xyt, box):
    x, y, t = pose_xyt
    c, s = math.cos(t), math.sin(t)
    local = np.array(
        [
            [box.x_min, box.y_min],
            [box.x_max, box.y_min],
            [box.x_max, box.y_max],
            [box.x_min, box.y_max],
        ]
    )
    return local @ np.array([[c, s], [-s, c]]) + np.array([x, y])


def _overlap(a, b):
    """Separating-axis test of two convex quadrilaterals ``(4, 2)`` (touching is no overlap)."""
    for poly in (a, b):
        for i in range(4):
            e = poly[(i + 1) % 4] - poly[i]
            n = np.array([-e[1], e[0]])
            pa, pb = a @ n, b @ n
            if pa.max() <= pb.min() or pb.max() <= pa.min():
                return False
    return True


def footprint_collides(scene, pose: Pose2) -> bool:
    """The footprint rectangle at ``pose`` (world) overlaps a box below the trunk top."""
    _, _, box = robot()
    c, s = math.cos(-scene.yaw), math.sin(-scene.yaw)
    x, y = pose.x * c - pose.y * s, pose.x * s + pose.y * c  # into the scene frame
    rect = _rect_corners((x, y, pose.theta - scene.yaw), box)
    for lo, hi in scene.boxes[:-1]:
        if lo[2] >= TRUNK_TOP_M:
            continue
        quad = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
        if _overlap(rect, quad):
            return True
    return False


def _tcp(position, approach):
    a = np.asarray(approach, float) / np.linalg.norm(approach)
    up = np.array([0.0, 0.0, 1.0]) if abs(a[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    y = np.cross(up, a)
    y /= np.linalg.norm(y)
    return Pose3(np.column_stack([a, y, np.cross(a, y)]), np.asarray(position, float))


def approaches(target_armbase):
    """The six approach directions (arm-base frame) for a target there."""
    h = np.array([target_armbase[0], target_armbase[1], 0.0])
    n = float(np.linalg.norm(h))
    h = h / n if n > 1e-6 else np.array([1.0, 0.0, 0.0])
    out = []
    for pitch in (0.0, 30.0, 60.0):
        p = math.radians(pitch)
        out.append(math.cos(p) * h + np.array([0.0, 0.0, -math.sin(p)]))
    out.append(np.array([0.0, 0.0, -1.0]))
    for yaw in (-30.0, 30.0):
        c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
        out.append(np.array([c * h[0] - s * h[1], s * h[0] + c * h[1], 0.0]))
    return out


def _chain_clear(scene, T_world_arm, arm, q):
    frames = list(arm.joint_names)
    placed = arm.frame_placements(q, frames)
    chain = np.array([placed[f].translation for f in frames])
    samples = [chain[:1]]
    for a, b in itertools.pairwise(chain):
        k = max(1, math.ceil(float(np.linalg.norm(b - a)) / 0.02))
        samples.append(a + np.linspace(0.0, 1.0, k + 1)[1:, None] * (b - a))
    world = T_world_arm.apply(np.concatenate(samples))
    c, s = math.cos(-scene.yaw), math.sin(-scene.yaw)
    local = world.copy()
    local[:, 0] = world[:, 0] * c - world[:, 1] * s
    local[:, 1] = world[:, 0] * s + world[:, 1] * c
    for lo, hi in scene.boxes[:-1]:
        inside = np.all((local > lo - LINK_CLEARANCE_M) & (local < hi + LINK_CLEARANCE_M), axis=1)
        if inside.any():
            return False
    return True


def operable(scene, pose: Pose2) -> tuple[bool, str]:
    """(operable, why not) for the chassis at ``pose`` (world frame)."""
    arm, mount, _ = robot()
    if footprint_collides(scene, pose):
        return False, "footprint"
    T_world_arm = pose.to_pose3() @ mount
    target_arm = T_world_arm.inverse().apply(scene.target[None])[0]
    tcps = [_tcp(target_arm, a) for a in approaches(target_arm)]
    results = arm.ik_many(tcps, restarts=4)
    solved = [r for r in results if r.status.value == "succeeded"]
    if not solved:
        return False, "ik"
    for r in solved:
        if _chain_clear(scene, T_world_arm, arm, r.q):
            return True, ""
    return False, "arm clearance"
