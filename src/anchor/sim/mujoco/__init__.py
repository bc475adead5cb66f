"""The MuJoCo physics backend of the household simulator (``anchor demo --backend mujoco``).

:class:`MujocoSim` takes the same scenario, settings, seed, disturbances and start pose as the
kinematic :class:`anchor.sim.HouseholdSim` and exposes the same robot and ground truth; contact,
friction and gravity decide grasps, slips, knocks and placements. ``mujoco`` is imported only here.
"""

from __future__ import annotations

from anchor.sim.mujoco.model import ITEM_PHYSICS as ITEM_PHYSICS
from anchor.sim.mujoco.model import MjScene as MjScene
from anchor.sim.mujoco.model import PhysicsParams as PhysicsParams
from anchor.sim.mujoco.model import build_scene as build_scene
from anchor.sim.mujoco.sim import AnchorSimulationError as AnchorSimulationError
from anchor.sim.mujoco.sim import MujocoSim as MujocoSim

__all__ = [
    "ITEM_PHYSICS",
    "AnchorSimulationError",
    "MjScene",
    "MujocoSim",
    "PhysicsParams",
    "build_scene",
]
