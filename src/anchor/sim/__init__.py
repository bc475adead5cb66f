"""The built-in household simulator: scenarios, the Go2 + ARX X5 robot, sensors, disturbances.

``HouseholdSim(load_scenario("home_office"), SimSettings(), seed=0).robot()`` is an
:class:`anchor.interfaces.Robot` driven through the same adapters as the real robot
(:mod:`anchor.robots.go2_arx.adapters`); :func:`episode` sets up the paper's Levels 1-3.
"""

from __future__ import annotations

from anchor.sim.core import HouseholdSim as HouseholdSim
from anchor.sim.core import SimClock as SimClock
from anchor.sim.core import SimState as SimState
from anchor.sim.core import StepRecord as StepRecord
from anchor.sim.core import contacts as contacts
from anchor.sim.disturbances import DisplaceObject as DisplaceObject
from anchor.sim.disturbances import Disturbance as Disturbance
from anchor.sim.disturbances import KnockFromGripper as KnockFromGripper
from anchor.sim.disturbances import OccludeTarget as OccludeTarget
from anchor.sim.disturbances import Trigger as Trigger
from anchor.sim.grasping import AntipodalGraspProposer as AntipodalGraspProposer
from anchor.sim.scenario import CATEGORIES as CATEGORIES
from anchor.sim.scenario import Scenario as Scenario
from anchor.sim.scenario import SceneObject as SceneObject
from anchor.sim.scenario import generate_scenario as generate_scenario
from anchor.sim.scenario import load_scenario as load_scenario
from anchor.sim.settings import SimSettings as SimSettings

__all__ = [
    "CATEGORIES",
    "AntipodalGraspProposer",
    "DisplaceObject",
    "Disturbance",
    "HouseholdSim",
    "KnockFromGripper",
    "OccludeTarget",
    "Scenario",
    "SceneObject",
    "SimClock",
    "SimSettings",
    "SimState",
    "StepRecord",
    "Trigger",
    "contacts",
    "generate_scenario",
    "load_scenario",
]
