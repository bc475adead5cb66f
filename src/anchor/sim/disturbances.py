"""Disturbances: the paper's two Level-3 perturbations and a scripted knock from the gripper.

The paper's Level 3 displaces the object after the robot arrives and occludes it during the
approach (§IV-A). The protocol (:mod:`anchor.sim.levels`) schedules only the paper's two; a knock is a physical
event that a physics backend produces by contact, so :class:`KnockFromGripper` is for scripted
tests and demos, never drawn at random.

Each disturbance fires once, when its :class:`Trigger` first holds (plus an optional delay):
at a simulated time, when the robot's base comes within a distance of the object, or while the
robot holds the object. The simulator checks triggers every physics step and logs what happened
in ``HouseholdSim.step_log``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from anchor.errors import AnchorValueError

if TYPE_CHECKING:
    from anchor.sim.core import HouseholdSim

__all__ = ["DisplaceObject", "Disturbance", "KnockFromGripper", "OccludeTarget", "Trigger"]


@dataclass(frozen=True)
class Trigger:
    """When a disturbance fires (all given conditions must hold, then ``delay_s`` passes)."""

    at_time_s: float | None = None
    """Fire at (or after) this simulated time [s]."""
    near_m: float | None = None
    """Fire once the base is within this planar distance of the object [m]."""
    holding: bool = False
    """Fire only while the robot holds the object."""
    delay_s: float = 0.0
    """Wait this long after the conditions first hold [s]."""

    def __post_init__(self) -> None:
        for name in ("at_time_s", "near_m"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v >= 0.0):
                raise AnchorValueError(f"Trigger.{name} must be >= 0, got {v}")
        if not (math.isfinite(self.delay_s) and self.delay_s >= 0.0):
            raise AnchorValueError(f"Trigger.delay_s must be >= 0, got {self.delay_s}")
        if self.at_time_s is None and self.near_m is None and not self.holding:
            raise AnchorValueError("a Trigger needs at_time_s, near_m or holding=True")

    def conditions_hold(self, sim: HouseholdSim, object_id: str) -> bool:
        """Whether the trigger's conditions hold now."""
        if self.at_time_s is not None and sim.time_s < self.at_time_s:
            return False
        if self.holding and sim.held_object != object_id:
            return False
        if self.near_m is not None:
            obj = sim.world.object(object_id)
            if float(np.hypot(*(obj.center[:2] - sim.true_base_pose.xy))) > self.near_m:
                return False
        return True


@dataclass(frozen=True)
class Disturbance:
    """Base class: a one-shot change to the world on a trigger."""

    object_id: str
    """The object it acts on."""
    trigger: Trigger
    """When it fires."""

    def apply(self, sim: HouseholdSim, rng: np.random.Generator) -> str:
        """Change the world; returns a one-line description for the log."""
        raise NotImplementedError


@dataclass(frozen=True)
class DisplaceObject(Disturbance):
    """Move the object to another spot on a support surface (not while it is held)."""

    trigger: Trigger = Trigger(near_m=1.2, delay_s=1.0)
    """Default: one second after the base arrives within 1.2 m (within reach of the target's
    surface: "after the robot arrives", §IV-A), about the time a person nearby needs to reach
    for an object and set it down elsewhere on the same surface."""
    distance_m: float | None = None
    """Displacement [m]; ``None`` draws from ``SimSettings.displace_distance_m``."""
    to_xy: tuple[float, float] | None = None
    """Exact destination (x, y) [m] on a surface, overriding ``distance_m``."""

    def apply(self, sim: HouseholdSim, rng: np.random.Generator) -> str:
        """Move the object; falls back to any free surface spot when none is at the distance."""
        if sim.held_object == self.object_id:
            return f"displace {self.object_id}: skipped (held)"
        obj = sim.world.object(self.object_id)
        old = obj.position.copy()
        if self.to_xy is not None:
            dest = np.array(self.to_xy, dtype=np.float64)
            z, owner = sim.world.rest_height(dest, 5.0, ignore=self.object_id)
            sim.world.set_object_pose(self.object_id, np.array([dest[0], dest[1], z]))
            return f"displaced {self.object_id} to ({dest[0]:.2f}, {dest[1]:.2f}) on {owner}"
        lo, hi = sim.settings.displace_distance_m
        d = float(self.distance_m) if self.distance_m is not None else float(rng.uniform(lo, hi))
        spot = sim.free_spot_near(self.object_id, d, rng)
        sim.world.set_object_pose(self.object_id, spot)
        moved = float(np.linalg.norm(spot[:2] - old[:2]))
        return f"displaced {self.object_id} by {moved:.2f} m to ({spot[0]:.2f}, {spot[1]:.2f})"


@dataclass(frozen=True)
class OccludeTarget(Disturbance):
    """Stand an opaque panel between the robot and the object for a while."""

    trigger: Trigger = Trigger(near_m=2.5)
    """Default: as the base approaches within 2.5 m ("during the approach", §IV-A: the target
    is then in the wrist camera's range, 0.3-3 m)."""
    duration_s: float | None = None
    """How long the panel stays [s]; ``None`` uses ``SimSettings.occlusion_duration_s``."""

    def apply(self, sim: HouseholdSim, rng: np.random.Generator) -> str:
        """Add the occluder (removed again by the simulator after the duration)."""
        duration = (
            self.duration_s if self.duration_s is not None else sim.settings.occlusion_duration_s
        )
        sim.add_occluder(self.object_id, float(duration))
        return f"occluded {self.object_id} for {duration:.1f} s"


@dataclass(frozen=True)
class KnockFromGripper(Disturbance):
    """Knock the held object out of the gripper (it falls to the surface below)."""

    trigger: Trigger = Trigger(holding=True, delay_s=2.0)
    """Default: two seconds after the grasp."""

    def apply(self, sim: HouseholdSim, rng: np.random.Generator) -> str:
        """Release the object where it is."""
        if sim.held_object != self.object_id:
            return f"knock {self.object_id}: skipped (not held)"
        landed = sim.release_held(reason="knocked")
        return f"knocked {self.object_id} from the gripper; landed on {landed or 'the floor'}"
