"""Where a person can put an object back down: free spots on support surfaces a robot can reach.

:class:`SurfaceSpots` is shared by both simulator backends (the kinematic
:class:`~anchor.sim.core.HouseholdSim` and the MuJoCo :class:`~anchor.sim.mujoco.MujocoSim`): the
Level-3 "displace the object" disturbance asks it for a free spot near the object, on a surface
edge the robot can stand at. It needs ``self.world`` (objects, surfaces, ``base_in_collision``),
``self.scenario``, ``self.settings`` and an ``_edges_cache`` dict.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from anchor.geometry import FloatArray, Pose2, rotation_about_z
from anchor.sim.world import Surface

__all__ = ["BODY_OFFSET_M", "BODY_SIZE_M", "SurfaceSpots"]

BODY_SIZE_M = np.array([0.72, 0.33, 0.34])
"""Chassis collision box (x, y, z) [m]: the Go2 envelope x -0.38 ... +0.34, y +-0.165 (FACTS §2)."""
BODY_OFFSET_M = np.array([-0.02, 0.0, 0.25])
"""Centre of the chassis collision box in the base frame [m]."""


class SurfaceSpots:
    """Free-spot queries on support surfaces (a mixin of the simulators)."""

    world: Any
    scenario: Any
    settings: Any
    _edges_cache: dict[tuple[str, float], tuple[tuple[int, float], ...]]

    def free_spot_near(
        self, object_id: str, distance_m: float, rng: np.random.Generator
    ) -> FloatArray:
        """A free bottom-centre ``(3,)`` on a support surface about ``distance_m`` from the object."""
        obj = self.world.object(object_id)
        r = obj.radius_xy
        others = [o for o in self.world.objects.values() if o.id != object_id]

        def free(xy: FloatArray, z: float) -> bool:
            for o in others:
                if (
                    abs(o.position[2] - z) < 0.3
                    and np.hypot(*(o.position[:2] - xy)) < r + o.radius_xy + 0.03
                ):
                    return False
            return True

        base = obj.position
        max_depth = self.settings.displace_max_depth_m
        for scale in (1.0, 0.7, 1.4, 0.4):
            angles = rng.uniform(-math.pi, math.pi, 24)
            for a in angles:
                xy = base[:2] + scale * distance_m * np.array([math.cos(a), math.sin(a)])
                for surf in self.world.surfaces:
                    if (
                        abs(surf.z - base[2]) < 0.02
                        and surf.contains(xy, margin=r + 0.02)
                        and self.edge_depth(surf, xy) <= max_depth
                        and free(xy, surf.z)
                    ):
                        return np.array([xy[0], xy[1], surf.z])
        surfaces = [s for s in self.world.surfaces if self._accessible_edges(s)]
        for _ in range(200 if surfaces else 0):
            surf = surfaces[int(rng.integers(len(surfaces)))]
            local = rng.uniform(-1.0, 1.0, 2) * np.maximum(surf.half - r - 0.02, 0.0)
            xy = surf.center + rotation_about_z(surf.yaw)[:2, :2] @ local
            if (
                surf.contains(xy, margin=r)
                and self.edge_depth(surf, xy) <= max_depth
                and free(xy, surf.z)
            ):
                return np.array([xy[0], xy[1], surf.z])
        return np.array(base, dtype=np.float64)

    def edge_depth(self, surface: Surface, xy: FloatArray) -> float:
        """Distance [m] from ``xy`` in to the nearest edge of ``surface`` a robot can stand at.

        An edge is accessible when the robot's body fits on the floor 0.45 m out from it (at its
        middle or a quarter from either end, facing it) inside a room; ``inf`` when no edge is.
        """
        c, s = math.cos(surface.yaw), math.sin(surface.yaw)
        d = np.asarray(xy, dtype=np.float64)[:2] - surface.center
        local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
        depths = [
            float(surface.half[axis] - sign * local[axis])
            for axis, sign in self._accessible_edges(surface)
        ]
        return min(depths) if depths else math.inf

    def _accessible_edges(self, surface: Surface) -> tuple[tuple[int, float], ...]:
        key = (surface.owner, float(surface.z))
        cached = self._edges_cache.get(key)
        if cached is not None:
            return cached
        R = rotation_about_z(surface.yaw)[:2, :2]
        edges = []
        for axis in (0, 1):
            for sign in (1.0, -1.0):
                normal = np.zeros(2)
                normal[axis] = sign
                along = np.array([-normal[1], normal[0]])
                half_along = float(surface.half[1 - axis])
                for frac in (0.0, 0.5, -0.5):
                    local = normal * (surface.half[axis] + 0.45) + along * frac * half_along
                    xy = surface.center + R @ local
                    n_world = R @ normal
                    heading = math.atan2(-float(n_world[1]), -float(n_world[0]))
                    pose = Pose2(float(xy[0]), float(xy[1]), heading)
                    if self.scenario.room_of(xy) is not None and not self.world.base_in_collision(
                        pose, BODY_SIZE_M, BODY_OFFSET_M
                    ):
                        edges.append((axis, sign))
                        break
        result = tuple(edges)
        self._edges_cache[key] = result
        return result
