"""The paper's difficulty levels (§IV-A) as seeded episode setups.

* **Level 1 (Direct)**: "the target is within the initial field of view and reachable without
  navigation" (§IV-A). The robot starts facing the target's furniture with the target visible in
  the initial wrist-camera frame (checked by rendering it from the start pose with the arm at
  home) and the target's centre inside the arm's reachability shell (the shipped
  :class:`~anchor.reachability.DualEllipsoidShell` at the start pose) and reachable by the arm
  model (an inverse-kinematics solution to a pre-grasp above it): a correct method needs no base
  motion to pick it.
* **Level 2 (Navigation)**: the robot starts at least 2.5 m from the target (in another room when
  the scenario has several) and the target is not in the initial frame: the robot must explore
  and navigate.
* **Level 3 (Disturbed)**: Level 2 plus unannounced disturbances drawn per seed with the
  probabilities in :class:`~anchor.sim.SimSettings` (at least one): the paper's two
  perturbations, the target displaced after the robot arrives and occluded during the approach.
  A knock from the gripper is not scheduled: it is a physical event, which a physics backend
  produces by contact (the kinematic simulator models transport losses by its slip rate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from anchor.errors import AnchorValueError
from anchor.geometry import FloatArray, Pose2, Pose3
from anchor.sim.disturbances import DisplaceObject, Disturbance, OccludeTarget
from anchor.sim.scenario import Scenario, SceneObject
from anchor.sim.settings import SimSettings

if TYPE_CHECKING:
    from anchor.sim.core import HouseholdSim

__all__ = ["BACKENDS", "EpisodeSetup", "episode", "target_pixels_from"]

BACKENDS: tuple[str, ...] = ("mujoco", "kinematic")
"""Simulator backends: MuJoCo physics (the default of ``anchor demo`` and ``anchor bench``) and
the kinematic simulator (rule-based outcomes; fast, for unit tests and sweeps)."""


@dataclass(frozen=True, eq=False)
class EpisodeSetup:
    """Everything needed to run one trial."""

    scenario: Scenario
    """The scenario, with ``robot_start`` set to :attr:`start`."""
    level: int
    """Difficulty level 1, 2 or 3."""
    seed: int
    """Seed of the setup and of the simulator."""
    instruction: str
    """Natural-language instruction, e.g. ``"put the orange in the bowl"``."""
    target_id: str
    """Scenario id of the item to move."""
    container_id: str
    """Scenario id of the receptacle."""
    target_query: str
    """Open-vocabulary phrase for the target (its category)."""
    container_query: str
    """Open-vocabulary phrase for the container (its category)."""
    start: Pose2
    """Robot start pose, world frame."""
    disturbances: tuple[Disturbance, ...] = ()
    """Disturbances of a Level-3 episode."""

    def make_sim(
        self, settings: SimSettings | None = None, backend: str = "kinematic"
    ) -> HouseholdSim:
        """The simulator for this episode (seeded with :attr:`seed`).

        Args:
            settings: Sensor, noise and disturbance settings (defaults: :class:`SimSettings`).
            backend: ``"kinematic"`` (:class:`~anchor.sim.HouseholdSim`) or ``"mujoco"``
                (:class:`~anchor.sim.mujoco.MujocoSim`: physics decides every outcome). Both
                expose the same robot, ground truth and event log.

        Raises:
            AnchorValueError: An unknown backend.
        """
        if backend == "kinematic":
            from anchor.sim.core import HouseholdSim

            return HouseholdSim(
                self.scenario,
                settings,
                seed=self.seed,
                disturbances=self.disturbances,
                start=self.start,
            )
        if backend == "mujoco":
            from anchor.sim.mujoco import MujocoSim

            sim: Any = MujocoSim(
                self.scenario,
                settings,
                seed=self.seed,
                disturbances=self.disturbances,
                start=self.start,
            )
            return cast("HouseholdSim", sim)
        raise AnchorValueError(f"unknown simulator backend {backend!r}; choose from {BACKENDS}")


LEVEL1_DISTANCE_M = (0.35, 0.8)
"""Range of Level-1 start distances from the target along its furniture's front normal [m]
(candidates are kept only if the target is in view and within reach; the Go2's body reaches
0.34 m forward of the base origin and the X5 about 0.6 m, FACTS §1-2)."""


_TURN_STEP_RAD = math.radians(5.0)


class _Probe:
    """One simulator reused to test candidate start poses (collision and visibility)."""

    def __init__(self, scenario: Scenario, settings: SimSettings | None = None) -> None:
        from anchor.robots.go2_arx.model import load_shell
        from anchor.sim.core import HouseholdSim

        self.scenario = scenario
        self.sim = HouseholdSim(scenario, settings or SimSettings(depth_dropout_prob=0.0), seed=0)
        self.shell = load_shell()

    def free(self, pose: Pose2) -> bool:
        from anchor.sim.core import BODY_OFFSET_M, BODY_SIZE_M

        if self.scenario.room_of(pose.xy) is None:
            return False
        # clear of objects standing on the floor (a box, a basket) at every heading: the body's
        # corners reach 0.414 m from its centre; 5 cm to spare
        reach = float(np.hypot(*(0.5 * BODY_SIZE_M[:2] + np.abs(BODY_OFFSET_M[:2]))))
        for obj in (*self.scenario.objects, *self.scenario.containers):
            if obj.support is None:
                gap = float(np.hypot(*(obj.position[:2] - pose.xy)))
                if gap < reach + 0.5 * float(max(obj.size[:2])) + 0.05:
                    return False
        # free at every 5 degrees of heading: the robot can turn in place where it starts (the
        # body's far corners move 3.6 cm between two checked headings; eight headings, 45 deg
        # apart, let a turn from a start close to furniture sweep a corner into it)
        return not any(
            self.sim.world.base_in_collision(
                Pose2(pose.x, pose.y, pose.theta + k * _TURN_STEP_RAD), BODY_SIZE_M, BODY_OFFSET_M
            )
            for k in range(round(2 * math.pi / _TURN_STEP_RAD))
        )

    def reachable(self, pose: Pose2, point_world: FloatArray) -> bool:
        """Whether the arm reaches ``point_world`` ``(3,)`` from the base at ``pose``.

        Inside the robot's reachability shell and solved by the arm model's inverse kinematics
        (position only, collision-free arm configuration), the base standing still.
        """
        T_world_armbase = self.sim.model.arm_base_in_world(pose)
        local = T_world_armbase.inverse().apply(np.asarray(point_world, dtype=np.float64)[None, :])[
            0
        ]
        if not bool(self.shell.contains(local[None, :])[0]):
            return False
        ik = self.sim.arm_model.ik(
            Pose3.from_translation(local), position_only=True, restarts=8, rng=0
        )
        return ik.success

    def pixels(self, pose: Pose2, target_id: str) -> tuple[int, float]:
        self.sim.true_base_pose = pose
        render = self.sim.render()
        i = self.sim.world.owner_of(target_id)
        seen = render.visible_samples.get(i, 0)
        free = max(render.unoccluded_samples.get(i, 0), seen, 1)
        return int(np.count_nonzero(render.owner == i)), seen / free


def target_pixels_from(
    scenario: Scenario, start: Pose2, target_id: str, settings: SimSettings | None = None
) -> tuple[int, float]:
    """(visible pixels, unoccluded fraction) of ``target_id`` in the wrist frame from ``start``.

    The camera is where the wrist camera is with the arm at its home configuration.
    """
    return _Probe(scenario, settings).pixels(start, target_id)


def _front_normal(scenario: Scenario, obj: SceneObject) -> FloatArray:
    if obj.support is None:
        return np.array([1.0, 0.0])
    f = scenario.furniture_by_id(obj.support)
    # furniture faces its local -y
    return np.array([math.sin(f.yaw), -math.cos(f.yaw)])


def _level1_start(probe: _Probe, target: SceneObject, rng: np.random.Generator) -> Pose2 | None:
    normal = _front_normal(probe.scenario, target)
    lateral = np.array([-normal[1], normal[0]])
    center = probe.sim.world.object(target.id).center
    for _ in range(80):
        d = float(rng.uniform(*LEVEL1_DISTANCE_M))
        off = float(rng.uniform(-0.2, 0.2))
        xy = target.position[:2] + d * normal + off * lateral
        to_target = target.position[:2] - xy
        heading = math.atan2(to_target[1], to_target[0]) + float(rng.normal(0.0, 0.08))
        pose = Pose2(float(xy[0]), float(xy[1]), heading)
        if not probe.reachable(pose, center) or not probe.free(pose):
            continue
        vis, fraction = probe.pixels(pose, target.id)
        if vis >= 40 and fraction >= 0.5:
            return pose
    return None


def _level2_start(probe: _Probe, target: SceneObject, rng: np.random.Generator) -> Pose2 | None:
    scenario = probe.scenario
    target_room = scenario.room_of(target.position[:2])
    rooms = [r for r in scenario.rooms if r.id != target_room] or list(scenario.rooms)
    for _ in range(120):
        room = rooms[int(rng.integers(len(rooms)))]
        lo, hi = room.box.lo + 0.6, room.box.hi - 0.6
        if np.any(hi <= lo):
            continue
        xy = rng.uniform(lo, hi)
        if float(np.linalg.norm(xy - target.position[:2])) < 2.5:
            continue
        pose = Pose2(float(xy[0]), float(xy[1]), float(rng.uniform(-math.pi, math.pi)))
        if not probe.free(pose):
            continue
        vis, _free = probe.pixels(pose, target.id)
        if vis == 0:
            return pose
    return None


def episode(
    scenario: Scenario,
    level: int,
    seed: int,
    category: str | None = None,
    *,
    container_category: str | None = None,
    settings: SimSettings | None = None,
) -> EpisodeSetup:
    """A seeded trial at ``level`` (1, 2 or 3) in ``scenario``.

    Args:
        scenario: The layout.
        level: 1 (target in view, no navigation), 2 (out of sight) or 3 (2 + disturbances).
        seed: Selects the target, the container, the start pose and the disturbances.
        category: Restrict the target to this item category (e.g. ``"orange"``).
        container_category: Restrict the receptacle to this category (e.g. ``"bowl"``).
        settings: Disturbance probabilities for Level 3 (defaults: :class:`SimSettings`).

    Raises:
        AnchorValueError: Bad level, unknown category, or no start pose satisfies the level.
    """
    if level not in (1, 2, 3):
        raise AnchorValueError(f"level must be 1, 2 or 3, got {level!r}")
    settings = settings or SimSettings()
    rng = np.random.default_rng([seed, level])
    items = [o for o in scenario.objects if category is None or o.category == category]
    if not items:
        raise AnchorValueError(
            f"scenario {scenario.name!r} has no item of category {category!r}; categories: "
            f"{sorted({o.category for o in scenario.objects})}"
        )
    probe = _Probe(scenario)
    order = rng.permutation(len(items))
    for k in order:
        target = items[int(k)]
        start = (
            _level1_start(probe, target, rng) if level == 1 else _level2_start(probe, target, rng)
        )
        if start is not None:
            break
    else:
        raise AnchorValueError(
            f"no start pose satisfies level {level} for {[o.id for o in items]} in {scenario.name!r}"
        )
    containers = [
        c
        for c in scenario.containers
        if container_category is None or c.category == container_category
    ]
    if not containers:
        raise AnchorValueError(
            f"scenario {scenario.name!r} has no container of category {container_category!r}; "
            f"categories: {sorted({c.category for c in scenario.containers})}"
        )
    container = containers[int(rng.integers(len(containers)))]
    disturbances: list[Disturbance] = []
    if level == 3:
        if rng.random() < settings.displace_prob:
            disturbances.append(DisplaceObject(target.id))
        if rng.random() < settings.occlude_prob:
            disturbances.append(OccludeTarget(target.id))
        if not disturbances:
            kind = DisplaceObject if rng.random() < 0.5 else OccludeTarget
            disturbances.append(kind(target.id))
    instruction = f"put the {target.category} in the {container.category}"
    return EpisodeSetup(
        scenario.with_start(start),
        level,
        seed,
        instruction,
        target.id,
        container.id,
        target.category,
        container.category,
        start,
        tuple(disturbances),
    )
