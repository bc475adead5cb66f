"""A scripted pick-and-place driver for the simulator (benchmarks and end-to-end tests).

It is deliberately not ANCHOR: it knows where the target and the container are from the
:class:`~anchor.sim.levels.EpisodeSetup` (ground truth) and plans no tasks. Everything else goes
through the robot interfaces exactly like an agent: it builds an occupancy grid from the lidar
scans, drives along grid paths with ``navigate_to``, segments the target with ``observe``, runs the
grasp proposer, tries candidates with ``move_to`` (IK decides), closes the gripper and reads the
current, then drives to the container and releases above it. It exercises every part of the
simulator the way the agent does, so its wall time is the simulator's cost per episode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from anchor.geometry import FloatArray, Pose2, Pose3
from anchor.interfaces import Robot
from anchor.sim.core import HouseholdSim
from anchor.sim.levels import EpisodeSetup
from anchor.types import Observation
from anchor.world.occupancy import OccupancyGrid

__all__ = ["ScriptedOutcome", "run_scripted_episode"]

_LOOK_POSES = ((0.2, 0.45, 0.5), (0.25, 0.35, 0.3), (0.25, 0.4, 0.0), (0.25, 0.45, -0.25))
"""Arm look poses: TCP (x, z) [m] in the arm-base frame and pitch [rad] (camera tilts 0.25 more)."""

_RAISED = Pose3.from_rpy(0.0, 0.3, 0.0, (0.22, 0.0, 0.5))
"""A TCP pose above table height (arm-base frame) passed between home and tabletop poses."""


@dataclass
class ScriptedOutcome:
    """What the scripted driver did."""

    success: bool = False
    """Whether the target ended in the container (ground truth)."""
    steps: list[str] = field(default_factory=list)
    """One line per step."""
    observations: int = 0
    """``observe`` calls made."""
    grasp_attempts: int = 0
    """Gripper closes."""
    sim_time_s: float = 0.0
    """Simulated time at the end [s]."""


def _standoff(sim: HouseholdSim, object_id: str, distance_m: float | None) -> Pose2:
    """Facing the object from its furniture's front; ``None``: chassis front at the edge."""
    obj = sim.world.object(object_id)
    support = obj.spec.support
    if support is not None:
        f = sim.scenario.furniture_by_id(support)
        normal = np.array([math.sin(f.yaw), -math.cos(f.yaw)])
        edge = 0.5 * float(f.size[1]) - float((obj.center[:2] - f.center) @ normal)
    else:  # on the floor: approach from where the robot is
        away = sim.true_base_pose.xy - obj.center[:2]
        norm = float(np.linalg.norm(away))
        normal = away / norm if norm > 1e-6 else np.array([1.0, 0.0])
        edge = obj.radius_xy
    if distance_m is None:
        distance_m = edge + 0.40
    xy = obj.center[:2] + distance_m * normal
    return Pose2(float(xy[0]), float(xy[1]), math.atan2(-normal[1], -normal[0]))


class _Driver:
    def __init__(self, sim: HouseholdSim, setup: EpisodeSetup) -> None:
        self.sim = sim
        self.setup = setup
        self.robot: Robot = sim.robot()
        b = sim.scenario.bounds
        self.grid = OccupancyGrid(
            0.1, b.lo - 1.0, (int((b.hi - b.lo)[1] / 0.1) + 21, int((b.hi - b.lo)[0] / 0.1) + 21)
        )
        self.out = ScriptedOutcome()

    def observe(self, queries: list[str]) -> Observation:
        obs = self.robot.perception.observe(queries)
        self.out.observations += 1
        if obs.scan_world.shape[0]:
            self.grid.update(obs.scan_origin_world, obs.scan_world, obstacle_z_range_m=(0.08, 1.6))
        return obs

    def look_around(self, queries: list[str]) -> None:
        p = self.robot.base.pose()
        for k in range(4):
            self.robot.base.navigate_to(Pose2(p.x, p.y, p.theta + k * math.pi / 2), timeout_s=10.0)
            self.observe(queries)

    def go(self, goal: Pose2) -> bool:
        start = self.robot.base.pose()
        path = self.grid.shortest_path(start.xy, goal.xy, inflate_m=0.38, allow_unknown=True)
        via: list[Pose2] = []
        if path.ok and path.waypoints_xy.shape[0] > 2:
            pts = path.waypoints_xy[1:-1:4]
            via = [Pose2(float(x), float(y), 0.0) for x, y in pts]
        res = self.robot.base.navigate_to(goal, via=via, timeout_s=90.0)
        self.out.steps.append(f"navigate -> {res.status.value} ({res.duration_s:.1f} s)")
        return res.ok

    def points_of(self, query: str, frames: int = 3) -> FloatArray:
        best = np.zeros((0, 3))
        for _ in range(frames):
            obs = self.observe([query])
            for d in obs.detections:
                if d.label == query and d.points_world.shape[0] > best.shape[0]:
                    best = d.points_world
        return best

    def look_at(self, query: str) -> FloatArray:
        """Points of ``query`` seen from the home pose or one of the look poses (TCP pitches)."""
        pts = self.points_of(query, frames=2)
        for x, z, pitch in _LOOK_POSES:
            if pts.shape[0] >= 20:
                break
            if not self.robot.arm.move_to(Pose3.from_rpy(0.0, pitch, 0.0, (x, 0.0, z))).ok:
                continue
            more = self.points_of(query, frames=2)
            if more.shape[0] > pts.shape[0]:
                pts = more
        self.robot.arm.home()
        return pts

    def grasp(self, points_world: FloatArray) -> bool:
        robot = self.robot
        cands = robot.grasps.propose(points_world)
        base = robot.base.pose()
        T_world_arm = robot.model.arm_base_in_world(base)
        to_obj = points_world.mean(axis=0)[:2] - base.xy
        # prefer slightly downward approaches (table-height objects; the wrist stays above)
        down = -cands.approach_axes[:, 2]
        pref = cands.scores * (1.0 + 0.5 * np.exp(-(((down - 0.34) / 0.2) ** 2)))
        order = np.argsort(-pref, kind="stable")
        tried = 0
        for k in order:
            a = cands.approach_axes[k]
            u = cands.rotations[k][:, 1]
            if float(a[:2] @ to_obj) <= 0.0 or a[2] > 0.2 or abs(float(u[2])) > 0.1:
                continue
            T_world_g = cands.pose(int(k))
            tried += 1
            if tried > 8:
                break
            # from the folded home pose, rise above the furniture before reaching out
            robot.arm.move_to(_RAISED)
            # a parallel gripper is symmetric: the grasp rolled by pi about the approach is the same
            for flip in (Pose3.identity(), Pose3.from_rpy(math.pi, 0.0, 0.0)):
                T_arm_g = T_world_arm.inverse() @ T_world_g @ flip
                pre = T_arm_g @ Pose3.from_translation((-0.08, 0.0, 0.0))
                if robot.arm.move_to(pre).ok:
                    break
            else:
                continue
            robot.arm.open_gripper()
            if not robot.arm.move_to(T_arm_g).ok:
                robot.arm.home()
                continue
            reading = robot.arm.close_gripper()
            self.out.grasp_attempts += 1
            held = reading.current_a > 0.5 and reading.width_m > 0.005
            self.out.steps.append(
                f"grasp -> {'held' if held else 'empty'} ({reading.current_a:.2f} A)"
            )
            lift = Pose3.from_translation((0.0, 0.0, 0.08)) @ T_arm_g
            robot.arm.move_to(lift)
            robot.arm.move_to(_RAISED)
            robot.arm.home()
            if held:
                return True
            robot.arm.open_gripper()
        return False

    def place(self, container_query: str) -> None:
        robot = self.robot
        pts = self.look_at(container_query)
        if pts.shape[0] == 0:
            self.out.steps.append("place -> container not seen")
            return
        base = robot.base.pose()
        c = pts.mean(axis=0)
        top = float(pts[:, 2].max())
        to_c = c[:2] - base.xy
        yaw = math.atan2(to_c[1], to_c[0])
        drop_world = Pose3.from_rpy(0.0, 0.5, yaw, (c[0], c[1], top + 0.12))
        T_arm = robot.model.arm_base_in_world(base).inverse() @ drop_world
        robot.arm.move_to(_RAISED)
        res = robot.arm.move_to(T_arm)
        self.out.steps.append(f"place move -> {res.status.value}")
        robot.arm.open_gripper()
        robot.arm.move_to(_RAISED)
        robot.arm.home()


def run_scripted_episode(sim: HouseholdSim, setup: EpisodeSetup) -> ScriptedOutcome:
    """Drive one pick-and-place episode with ground-truth goals (see the module docstring)."""
    d = _Driver(sim, setup)
    queries = [setup.target_query, setup.container_query]
    d.look_around(queries)
    for attempt in range(3):
        approach = _standoff(sim, setup.target_id, 1.0)
        if not d.go(approach):
            d.look_around(queries)
            continue
        pts = d.look_at(setup.target_query)
        if pts.shape[0] == 0:
            d.out.steps.append("target not seen")
            d.look_around(queries)
            continue
        close = _standoff(sim, setup.target_id, None)
        d.go(close)
        near_pts = d.look_at(setup.target_query)
        if d.grasp(near_pts if near_pts.shape[0] >= 10 else pts):
            break
        d.out.steps.append(f"grasp round {attempt} failed")
    if sim.held_object == setup.target_id:
        d.go(_standoff(sim, setup.container_id, 1.0))
        d.go(_standoff(sim, setup.container_id, None))
        d.place(setup.container_query)
    st = sim.state()
    d.out.success = st.container_of.get(setup.target_id) == setup.container_id
    d.out.sim_time_s = sim.time_s
    return d.out
