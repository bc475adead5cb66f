"""The household simulator: physics of record for the Go2 + ARX X5 reference robot.

:class:`HouseholdSim` steps a :class:`~anchor.sim.world.SimWorld` in simulated time and exposes the
robot through the same adapters a real robot uses (:meth:`HouseholdSim.robot`): the Go2 base
follows commanded body velocities with tracking noise and stops on contact with walls or
furniture (python-fcl); the arm tracks joint commands at a speed limit and stops when a link would
enter the scene (coal); closing the gripper grasps with a probability that depends on how well the
TCP matches the object (:func:`anchor.sim.grasping.assess_grasp`); a held object slips at a
configurable rate; released objects fall onto the surface below. Time advances only when an
adapter waits on :attr:`HouseholdSim.clock`. Everything random draws from generators seeded by
``seed``: the same seed and the same calls give the same episode, bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from anchor.errors import AnchorValueError
from anchor.geometry import FloatArray, Pose2, Pose3, rotation_about_z
from anchor.interfaces import Robot
from anchor.predicates.thresholds import Thresholds
from anchor.robots.go2_arx.adapters import (
    ArxArmController,
    Go2BaseController,
    Mask2D,
    SegmentingDetector,
    WristPerception,
)
from anchor.robots.go2_arx.constants import ARM
from anchor.robots.go2_arx.transports import (
    ArmTransport,
    BaseState,
    BaseTransport,
    CameraIntrinsics,
    CameraTransport,
    Clock,
    GripperState,
    JointState,
    LidarScan,
    LidarTransport,
    RGBDFrame,
)
from anchor.sim.disturbances import Disturbance
from anchor.sim.grasping import AntipodalGraspProposer, assess_grasp
from anchor.sim.scenario import Scenario
from anchor.sim.sensors import (
    DepthRender,
    head_lidar_directions,
    lidar_directions,
    render_depth,
    simulate_detections,
)
from anchor.sim.settings import SimSettings
from anchor.sim.spots import BODY_OFFSET_M as BODY_OFFSET_M
from anchor.sim.spots import BODY_SIZE_M as BODY_SIZE_M
from anchor.sim.spots import SurfaceSpots
from anchor.sim.world import SimWorld
from anchor.types import CameraSpec

__all__ = ["CONTACT_EVENTS", "HouseholdSim", "SimClock", "SimState", "StepRecord", "contacts"]

_OCCLUDER_OWNER_BASE = 20_000
CONTACT_EVENTS = ("collision", "arm_collision")
"""The :attr:`StepRecord.event` names of a contact of the base and of the arm with the scene;
the detail reads ``"<base|arm> <part> hit <element>[+<element>...]"``, e.g.
``"base chassis hit table_1"``, ``"arm link3 hit shelf_2"``."""


def _part_name(geometry_name: str) -> str:
    """``"arm_link3_0"`` -> ``"link3"``: the URDF link of a pinocchio collision geometry."""
    name = geometry_name.removeprefix("arm_")
    head, _, tail = name.rpartition("_")
    return head if tail.isdigit() and head else name


CONTACT_GAP_S = 0.5
"""Contact events of one part with one element at most this far apart [s] are one contact."""


def off_the_body(pose: Pose2, xy: FloatArray, radius_m: float) -> FloatArray | None:
    """Where an object falling at ``xy`` comes to rest when it lands on the chassis, else ``None``.

    The chassis box (:data:`BODY_SIZE_M` at :data:`BODY_OFFSET_M`, grown by the object's
    horizontal radius ``radius_m`` [m]) holds ``xy``: the object slides off over the nearest
    side and rests 1 cm beyond it (world frame). Outside the box it falls where it is (``None``).
    """
    local = pose.inverse().apply(np.asarray(xy, dtype=np.float64)[None, :2])[0]
    local -= BODY_OFFSET_M[:2]
    half = 0.5 * BODY_SIZE_M[:2] + radius_m
    gap = half - np.abs(local)
    if float(gap.min()) <= 0.0:
        return None
    axis = int(np.argmin(gap))
    side = 1.0 if local[axis] >= 0.0 else -1.0
    local[axis] = side * (half[axis] + 0.01)
    return np.asarray(pose.apply((local + BODY_OFFSET_M[:2])[None])[0], dtype=np.float64)


def contacts(step_log: Sequence[StepRecord]) -> list[dict[str, Any]]:
    """The ground-truth contacts of an episode: ``{"t", "part", "with", "until", "events"}``.

    ``t`` is the simulated time [s] of the first blocked step, ``part`` the body part
    (``"base chassis"``, ``"arm link3"``), ``with`` the scene element(s) hit (``"table_1"``;
    several joined by ``+``). A body sliding or pressing along furniture is blocked again and
    again: events of the same part and element no more than :data:`CONTACT_GAP_S` apart are one
    contact lasting from ``t`` to ``until``, made of ``events`` blocked steps.
    """
    out: list[dict[str, Any]] = []
    last: dict[tuple[str, str], dict[str, Any]] = {}
    for rec in step_log:
        if rec.event not in CONTACT_EVENTS:
            continue
        part, sep, element = rec.detail.partition(" hit ")
        key = (part if sep else rec.event, element)
        prev = last.get(key)
        if prev is not None and rec.t - prev["until"] <= CONTACT_GAP_S + 1e-9:
            prev["until"] = rec.t
            prev["events"] += 1
            continue
        entry = {"t": rec.t, "part": key[0], "with": element, "until": rec.t, "events": 1}
        last[key] = entry
        out.append(entry)
    return out


@dataclass(frozen=True)
class StepRecord:
    """One entry of :attr:`HouseholdSim.step_log` (sampled path points and events)."""

    t: float
    """Simulated time [s]."""
    x: float
    """True base x [m]."""
    y: float
    """True base y [m]."""
    theta: float
    """True base heading [rad]."""
    event: str = ""
    """What happened (empty for plain path samples): ``grasp``, ``slip``, ``disturbance`` ..."""
    detail: str = ""
    """Human-readable detail."""


@dataclass(frozen=True, eq=False)
class SimState:
    """Ground truth at one instant, for tests and metrics."""

    t: float
    """Simulated time [s]."""
    base_pose: Pose2
    """True chassis pose."""
    arm_q: FloatArray
    """True joint angles ``(6,)`` [rad]."""
    tcp_world: Pose3
    """True TCP pose in the world."""
    gripper_width_m: float
    """Finger opening [m]."""
    held: str | None
    """Id of the held object."""
    object_positions: Mapping[str, FloatArray]
    """Bottom-centre ``(3,)`` of every item and container [m]."""
    object_centers: Mapping[str, FloatArray]
    """Geometric centre ``(3,)`` of every item and container [m]."""
    container_of: Mapping[str, str | None]
    """For every item, the container it is in (``None`` when in none)."""
    support_of: Mapping[str, str | None]
    """For every item and container, the furniture/container under it (``None`` = floor/held)."""


class SimClock(Clock):
    """Simulated time: ``sleep`` steps the world."""

    def __init__(self, sim: HouseholdSim) -> None:
        """Bind to ``sim``."""
        self._sim = sim

    def now(self) -> float:
        """Simulated time [s]."""
        return self._sim.time_s

    def sleep(self, duration_s: float) -> None:
        """Advance the simulation by ``duration_s`` [s]."""
        self._sim.advance(duration_s)


class HouseholdSim(SurfaceSpots):
    """A household scenario with the Go2 + ARX X5 robot in it."""

    world: SimWorld
    """Geometry and object poses (the simulator's ground truth)."""

    def __init__(
        self,
        scenario: Scenario,
        settings: SimSettings | None = None,
        seed: int = 0,
        disturbances: Sequence[Disturbance] = (),
        *,
        start: Pose2 | None = None,
    ) -> None:
        """Build the world and place the robot at ``start`` (default: ``scenario.robot_start``).

        Raises:
            AnchorValueError: The start pose is in collision, or a disturbance names an unknown
                object.
        """
        from anchor.robots.go2_arx.model import arm_model, robot_model

        self.scenario = scenario
        self.settings = settings or SimSettings()
        self.seed = int(seed)
        streams = np.random.SeedSequence(self.seed).spawn(8)
        (
            self._rng_base,
            self._rng_depth,
            self._rng_detect,
            self._rng_grasp,
            self._rng_dist,
            self._rng_lidar,
            self._rng_arm,
            self._rng_head_lidar,
        ) = (np.random.default_rng(s) for s in streams)
        self.world = SimWorld(scenario)
        s = self.settings
        # the robot model describes the camera the simulator renders (the D435i's 87 x 58 degree
        # depth field of view), so frustum tests in the agent agree with what is seen
        self.model = dataclasses.replace(
            robot_model(),
            camera=CameraSpec(
                math.radians(s.depth_hfov_deg),
                math.radians(s.depth_vfov_deg),
                s.depth_min_m,
                s.depth_max_m,
            ),
        )
        self.arm_model = arm_model()
        self.time_s = 0.0
        self.true_base_pose: Pose2 = start if start is not None else scenario.robot_start
        if self.world.base_in_collision(self.true_base_pose, BODY_SIZE_M, BODY_OFFSET_M):
            raise AnchorValueError(
                f"start pose {self.true_base_pose} is in collision with the scene; pick a free one"
            )
        self._v_cmd = np.zeros(3)
        self._v_exec = np.zeros(3)
        self._base_fault = ""
        self._q = np.array(self.arm_model.home_q, dtype=np.float64)
        self._fk_cache: tuple[bytes, Pose3] | None = None
        self._q_cmd = self._q.copy()
        self._q_offset = self.settings.arm_joint_noise_rad * self._rng_arm.standard_normal(6)
        self._arm_fault = ""
        self._grip_width = ARM.gripper_stroke_m
        self._grip_cmd = ARM.gripper_stroke_m
        self._grip_stop = 0.0
        self.held_object: str | None = None
        self._T_ee_obj: Pose3 | None = None
        self.disturbances = tuple(disturbances)
        for d in self.disturbances:
            self.world.object(d.object_id)
        self._fired: set[int] = set()
        self._armed_at: dict[int, float] = {}
        self._occluders: list[tuple[int, float]] = []
        self._edges_cache: dict[tuple[str, float], tuple[tuple[int, float], ...]] = {}
        self.step_log: list[StepRecord] = []
        self.clock = SimClock(self)
        self._frame_id = 0
        self._renders: dict[int, DepthRender] = {}
        s = self.settings
        self.intrinsics = CameraIntrinsics.from_fov(
            s.depth_width_px,
            s.depth_height_px,
            math.radians(s.depth_hfov_deg),
            math.radians(s.depth_vfov_deg),
            s.depth_min_m,
            s.depth_max_m,
        )
        self._rays_cam = self.intrinsics.ray_directions()
        self._units_cam = self._rays_cam / np.linalg.norm(self._rays_cam, axis=1, keepdims=True)
        self._lidar_dirs = lidar_directions(s)
        self._head_lidar_dirs = head_lidar_directions(s)
        self._next_log = 0.0
        self._robot: Robot | None = None
        self._moving_geoms = self._arm_geometries()
        self._log("start")

    # ---------------------------------------------------------------------------- robot

    def robot(self) -> Robot:
        """The robot as anchor sees it: Go2/ARX adapters over this simulator's transports."""
        if self._robot is None:
            self._robot = sim_robot(self, SimBaseTransport(self), SimArmTransport(self))
        return self._robot

    # ---------------------------------------------------------------------------- truth

    @property
    def arm_q(self) -> FloatArray:
        """True joint angles ``(6,)`` [rad]."""
        return self._q.copy()

    def tcp_world(self, q: FloatArray | None = None) -> Pose3:
        """True T_world_ee (at ``q``, default the current joints)."""
        if q is None:
            key = self._q.tobytes()
            if self._fk_cache is None or self._fk_cache[0] != key:
                self._fk_cache = (key, self.arm_model.fk(self._q))
            T_armbase_ee = self._fk_cache[1]
        else:
            T_armbase_ee = self.arm_model.fk(q)
        return self.model.arm_base_in_world(self.true_base_pose) @ T_armbase_ee

    def camera_world(self) -> Pose3:
        """True T_world_camera."""
        T = self.arm_model.frame_placements(self._q, ["camera"])["camera"]
        return self.model.arm_base_in_world(self.true_base_pose) @ T

    def state(self) -> SimState:
        """Ground truth now."""
        positions: dict[str, FloatArray] = {}
        centers: dict[str, FloatArray] = {}
        container_of: dict[str, str | None] = {}
        support_of: dict[str, str | None] = {}
        for oid, obj in self.world.objects.items():
            positions[oid] = obj.position.copy()
            centers[oid] = obj.center
            if oid == self.held_object:
                support_of[oid] = None
            else:
                support_of[oid] = self.world.rest_height(
                    obj.position[:2], obj.position[2] + 0.005, ignore=oid
                )[1]
            if not obj.spec.is_container:
                container_of[oid] = (
                    None if oid == self.held_object else self.world.container_of(oid)
                )
        return SimState(
            self.time_s,
            self.true_base_pose,
            self._q.copy(),
            self.tcp_world(),
            self._grip_width,
            self.held_object,
            MappingProxyType(positions),
            MappingProxyType(centers),
            MappingProxyType(container_of),
            MappingProxyType(support_of),
        )

    # ---------------------------------------------------------------------------- stepping

    def advance(self, duration_s: float) -> None:
        """Step the world by ``duration_s`` [s] in increments of at most ``physics_dt_s``."""
        if not math.isfinite(duration_s) or duration_s < 0.0:
            raise AnchorValueError(f"advance() needs a finite duration >= 0, got {duration_s}")
        if duration_s == 0.0:
            return
        n = max(1, math.ceil(duration_s / self.settings.physics_dt_s - 1e-9))
        h = duration_s / n
        for _ in range(n):
            self._step(h)

    def _step(self, h: float) -> None:
        s = self.settings
        moving = self._step_base(h)
        arm_moving = self._step_arm(h)
        self._step_gripper(h)
        if self.held_object is not None and (moving or arm_moving):
            self._sync_held()
            p_slip = 1.0 - math.exp(-s.slip_rate_per_s * h)
            if s.slip_rate_per_s > 0.0 and self._rng_grasp.random() < p_slip:
                self.release_held(reason="slipped")
        self.time_s += h
        self._check_disturbances()
        if self._occluders:
            keep = []
            for owner, expires in self._occluders:
                if self.time_s >= expires:
                    self.world.shapes.remove_owner(owner)
                    self._log("occluder_removed")
                else:
                    keep.append((owner, expires))
            self._occluders = keep
        if self.time_s >= self._next_log:
            self._log()
            self._next_log = self.time_s + 0.2

    def _step_base(self, h: float) -> bool:
        s = self.settings
        # ndarray.any() is the same test as np.any(x != 0.0) (NaN counts as non-zero in both)
        commanded = bool(self._v_cmd.any())
        if not (commanded or self._v_exec.any()):
            return False
        noise = self._rng_base.standard_normal(3)
        target = self._v_cmd * (1.0 + s.base_speed_noise_frac * noise)
        if commanded:
            extra = self._rng_base.standard_normal(3)
            target[:2] += s.base_speed_noise_mps * extra[:2]
            target[2] += s.base_yaw_rate_noise_rps * extra[2]
        dv = target[:2] - self._v_exec[:2]
        limit = s.base_accel_mps2 * h
        # np.linalg.norm of a vector is sqrt(x.dot(x)): the same operations without the wrapper
        norm = math.sqrt(float(dv.dot(dv)))
        if norm > limit:
            dv *= limit / norm
        v = np.array([self._v_exec[0] + dv[0], self._v_exec[1] + dv[1], target[2]])
        if not commanded:
            vxy = v[:2]
            if math.sqrt(float(vxy.dot(vxy))) < 1e-3:
                v[:] = 0.0
        p = self.true_base_pose
        c, sn = math.cos(p.theta), math.sin(p.theta)
        new = Pose2(
            p.x + (c * v[0] - sn * v[1]) * h,
            p.y + (sn * v[0] + c * v[1]) * h,
            p.theta + v[2] * h,
        )
        static = self.world.base_in_collision(new, BODY_SIZE_M, BODY_OFFSET_M)
        floor = self.world.floor_object_contacts(
            new, BODY_SIZE_M, BODY_OFFSET_M, skip=self.held_object
        )
        if floor:  # an object the body already overlaps (dropped against it) does not block
            already = self.world.floor_object_contacts(
                p, BODY_SIZE_M, BODY_OFFSET_M, skip=self.held_object
            )
            floor = [o for o in floor if o not in already]
        if static or floor:
            self._v_exec = np.zeros(3)
            if not self._base_fault:
                hit = self.world.base_contacts(new, BODY_SIZE_M, BODY_OFFSET_M) if static else []
                self._log("collision", f"base chassis hit {'+'.join([*hit, *floor])}")
            self._base_fault = "collision"
            return False
        self._base_fault = ""
        self._v_exec = v
        self.true_base_pose = new
        return bool(v.any())

    def _step_arm(self, h: float) -> bool:
        # np.array_equal on the two (6,) joint vectors, without its wrapper
        if (self._q == self._q_cmd).all():
            return False
        step = np.clip(
            self._q_cmd - self._q,
            -self.settings.arm_max_joint_speed_rps * h,
            self.settings.arm_max_joint_speed_rps * h,
        )
        q_new = self._q + step
        contact = self._arm_contact(q_new)
        if contact is not None:
            self._q_cmd = self._q.copy()
            self._arm_fault = "collision"
            self._log("arm_collision", f"arm {contact[0]} hit {contact[1]}")
            return False
        self._arm_fault = ""
        self._q = q_new
        return True

    def _step_gripper(self, h: float) -> None:
        target = max(self._grip_cmd, self._grip_stop)
        speed = ARM.finger_velocity_m_s * h
        # min(max(d, -speed), speed) is float(np.clip(d, -speed, speed)) for a float d (ties
        # keep d, NaN stays NaN), without the array round trip: this runs every physics step
        self._grip_width += min(max(target - self._grip_width, -speed), speed)

    def _arm_geometries(self) -> list[tuple[int, Any]]:
        am = self.arm_model
        self._gdata = am.gmodel.createData()
        self._pdata = am.model.createData()
        return [
            (k, g.geometry)
            for k, g in enumerate(am.gmodel.geometryObjects)
            if g.parentJoint != 0 and g.name != "ground"
        ]

    def _arm_contact(self, q: FloatArray) -> tuple[str, str] | None:
        """(arm part, scene element) of a contact of the arm at ``q``, ``None`` without one."""
        import pinocchio as pin

        am = self.arm_model
        pin.updateGeometryPlacements(am.model, self._pdata, am.gmodel, self._gdata, q)
        T_world_univ = self.true_base_pose.to_pose3().as_matrix()
        shapes = []
        for k, geom in self._moving_geoms:
            T = T_world_univ @ self._gdata.oMg[k].homogeneous
            shapes.append((geom, T))
        hit = self.world.arm_scene_contact(shapes)
        if hit is None:
            return None
        k = self._moving_geoms[hit[0]][0]
        return _part_name(self.arm_model.gmodel.geometryObjects[k].name), hit[1]

    def _sync_held(self) -> None:
        if self.held_object is None or self._T_ee_obj is None:
            return
        center = (self.tcp_world() @ self._T_ee_obj).translation
        obj = self.world.object(self.held_object)
        self.world.set_object_pose(
            self.held_object, center - np.array([0.0, 0.0, 0.5 * obj.spec.size[2]])
        )

    def _check_disturbances(self) -> None:
        for k, d in enumerate(self.disturbances):
            if k in self._fired:
                continue
            if d.trigger.conditions_hold(self, d.object_id):
                first = self._armed_at.setdefault(k, self.time_s)
                if self.time_s - first >= d.trigger.delay_s - 1e-9:
                    self._fired.add(k)
                    detail = d.apply(self, self._rng_dist)
                    self._log("disturbance", detail)
            elif d.trigger.holding:
                self._armed_at.pop(k, None)

    def _log(self, event: str = "", detail: str = "") -> None:
        p = self.true_base_pose
        self.step_log.append(StepRecord(self.time_s, p.x, p.y, p.theta, event, detail))

    # ---------------------------------------------------------------------------- world edits

    def release_held(self, *, reason: str = "released") -> str | None:
        """Let go of the held object; it falls onto the surface below. Returns where it landed."""
        if self.held_object is None:
            return None
        oid = self.held_object
        self._sync_held()
        center = self.world.object(oid).center
        self.held_object = None
        self._T_ee_obj = None
        self._grip_stop = 0.0
        off_body = off_the_body(self.true_base_pose, center[:2], self.world.object(oid).radius_xy)
        if off_body is not None:
            # it falls onto the robot (a bottle held over the head) and slides off it: a
            # contact of the body, as the physics backend records it, and no object at rest
            # inside the chassis
            self._log("collision", f"base chassis hit {oid}")
            center = np.array([off_body[0], off_body[1], center[2]])
        landed = self.world.drop(oid, center)
        self._log(reason, f"{oid} {reason}; landed on {landed or 'the floor'}")
        return landed

    def add_occluder(self, object_id: str, duration_s: float) -> None:
        """Stand an opaque panel between the robot and ``object_id`` for ``duration_s`` [s]."""
        obj = self.world.object(object_id)
        d = self.true_base_pose.xy - obj.center[:2]
        n = float(np.linalg.norm(d))
        u = d / n if n > 1e-6 else np.array([1.0, 0.0])
        # a panel standing on the floor up to 0.25 m above the object (a person, a box in the
        # way); it is seen by the sensors but not a collision obstacle
        height = float(obj.position[2] + obj.spec.size[2] + 0.25)
        center = np.array([*(obj.center[:2] + (obj.radius_xy + 0.08) * u), height / 2])
        owner = _OCCLUDER_OWNER_BASE + len(self.step_log)
        self.world.shapes.add_box(
            owner, center, math.atan2(u[1], u[0]), np.array([0.03, 0.4, height])
        )
        self.world.owner_names[owner] = f"occluder_{object_id}"
        self._occluders.append((owner, self.time_s + duration_s))

    # ---------------------------------------------------------------------------- sensors

    def render(self) -> DepthRender:
        """Ray-cast a depth frame from the true camera pose (kept for the segmenter)."""
        self._frame_id += 1
        if self.held_object is not None:
            self._sync_held()
        r = render_depth(
            self.world,
            self.camera_world(),
            self.intrinsics,
            self.settings,
            self._rng_depth,
            self._frame_id,
            self._units_cam,
        )
        self._renders = {k: v for k, v in self._renders.items() if k > self._frame_id - 4}
        self._renders[self._frame_id] = r
        return r

    def lidar_scan(self) -> FloatArray:
        """One sweep: hits ``(K, 3)`` in the lidar frame (base heading, ``lidar_height_m`` up)."""
        s = self.settings
        p = self.true_base_pose
        origin = np.array([p.x, p.y, s.lidar_height_m])
        R = rotation_about_z(p.theta)
        dirs_world = self._lidar_dirs @ R.T
        hits = self.world.shapes.cast(origin, dirs_world, s.lidar_max_range_m)
        ok = np.isfinite(hits.distance_m) & (hits.distance_m >= s.lidar_min_range_m)
        rng_ = hits.distance_m[ok] + s.lidar_range_noise_m * self._rng_lidar.standard_normal(
            int(ok.sum())
        )
        return np.asarray(self._lidar_dirs[ok] * rng_[:, None], dtype=np.float64)

    def head_lidar_scan(self) -> FloatArray:
        """One head-lidar sweep: hits ``(K, 3)`` in its frame (base heading, at its mount)."""
        s = self.settings
        p = self.true_base_pose
        R = rotation_about_z(p.theta)
        origin = np.array([p.x, p.y, 0.0]) + R @ np.asarray(s.head_lidar_xyz_m, dtype=np.float64)
        dirs_world = self._head_lidar_dirs @ R.T
        hits = self.world.shapes.cast(origin, dirs_world, s.head_lidar_max_range_m)
        ok = np.isfinite(hits.distance_m) & (hits.distance_m >= s.head_lidar_min_range_m)
        noise = self._rng_head_lidar.standard_normal(int(ok.sum()))
        rng_ = hits.distance_m[ok] + s.lidar_range_noise_m * noise
        return np.asarray(self._head_lidar_dirs[ok] * rng_[:, None], dtype=np.float64)


def sim_robot(sim: HouseholdSim, base_t: BaseTransport, arm_t: ArmTransport) -> Robot:
    """The Go2/ARX robot of a simulator of either backend.

    The reference adapters over its base and arm transports and this module's camera, lidar and
    segmenter transports (they only call ``render()``, ``lidar_scan()`` and ``advance()`` and
    read the renders), with the lidar stop; every adapter is marked inline (each call steps
    simulated time and returns).
    """
    from anchor.primitives.guard import mark_inline

    lidar = SimLidarTransport(sim)
    lidar_in_base = Pose3.from_translation((0.0, 0.0, sim.settings.lidar_height_m))
    ground: tuple[LidarTransport, Pose3] | None = None
    if sim.settings.head_lidar:
        ground = (
            SimLidarTransport(sim, head=True),
            Pose3.from_translation(sim.settings.head_lidar_xyz_m),
        )
    perception = WristPerception(
        SimCameraTransport(sim),
        SimDetector(sim),
        base_t,
        arm_t,
        sim.arm_model,
        sim.model,
        lidar=lidar,
        lidar_in_base=lidar_in_base,
        ground_lidar=ground,
    )
    arm = ArxArmController(arm_t, sim.arm_model, sim.clock)
    thresholds = Thresholds()

    def payload() -> bool:
        return thresholds.loaded(arm.gripper())

    robot = Robot(
        base=Go2BaseController(
            base_t,
            sim.clock,
            lidar=lidar,
            lidar_in_base=lidar_in_base,
            footprint=sim.model.footprint_box,
            ground_lidar=ground,
            payload=payload,
        ),
        arm=arm,
        perception=perception,
        grasps=AntipodalGraspProposer(),
        model=sim.model,
    )
    mark_inline(robot.base, robot.arm, robot.perception, robot.grasps)
    return robot


class SimBaseTransport(BaseTransport):
    """The Go2 sport-mode transport, simulated: body velocities in, localised pose out."""

    def __init__(self, sim: HouseholdSim) -> None:
        """Bind to ``sim``."""
        self.sim = sim

    def send_velocity(self, vx: float, vy: float, wz: float) -> None:
        """Command body velocities [m/s, m/s, rad/s]."""
        v = np.array([vx, vy, wz], dtype=np.float64)
        if not np.isfinite(v).all():
            raise AnchorValueError(f"velocity command must be finite, got {v}")
        self.sim._v_cmd = v
        self.sim._base_fault = ""

    def state(self) -> BaseState:
        """The pose estimate (true pose + localisation noise) and executed velocities."""
        sim = self.sim
        s = sim.settings
        p = sim.true_base_pose
        n = sim._rng_base.standard_normal(3)
        return BaseState(
            p.x + s.localization_noise_m * n[0],
            p.y + s.localization_noise_m * n[1],
            p.theta + s.localization_noise_rad * n[2],
            float(sim._v_exec[0]),
            float(sim._v_exec[1]),
            float(sim._v_exec[2]),
            sim.time_s,
            sim._base_fault,
        )


class SimArmTransport(ArmTransport):
    """The ARX X5 joint controller and gripper, simulated."""

    def __init__(self, sim: HouseholdSim) -> None:
        """Bind to ``sim``."""
        self.sim = sim

    def joint_state(self) -> JointState:
        """Measured joints (true joints plus the per-episode calibration offset)."""
        sim = self.sim
        return JointState(sim._q + sim._q_offset, np.zeros(6), sim.time_s, sim._arm_fault)

    def command_joints(self, q: FloatArray) -> None:
        """Track ``q`` (measured frame)."""
        arr = np.asarray(q, dtype=np.float64).reshape(-1)
        if arr.shape != (6,) or not np.all(np.isfinite(arr)):
            raise AnchorValueError(f"joint command must be 6 finite angles, got {arr}")
        sim = self.sim
        sim._q_cmd = np.clip(arr - sim._q_offset, sim.arm_model.lower, sim.arm_model.upper)
        sim._arm_fault = ""

    def command_gripper(self, width_m: float) -> None:
        """Open/close the fingers; closing decides the grasp outcome, opening releases."""
        sim = self.sim
        w = float(np.clip(width_m, 0.0, ARM.gripper_stroke_m))
        if w < sim._grip_width - 1e-4 and sim.held_object is None:
            tcp = sim.tcp_world()
            best = None
            for obj in sim.world.items():
                a = assess_grasp(tcp, obj, sim._grip_width, sim.settings)
                if a.candidate and (best is None or a.offset_m < best.offset_m):
                    best = a
            if best is not None:
                ok = bool(sim._rng_grasp.random() < best.probability)
                sim._log(
                    "grasp",
                    f"{best.object_id}: p={best.probability:.2f} ({best.reason}) -> "
                    f"{'held' if ok else 'missed'}",
                )
                if ok:
                    sim.held_object = best.object_id
                    obj = sim.world.object(best.object_id)
                    sim._T_ee_obj = tcp.inverse() @ Pose3.from_translation(obj.center)
                    sim._grip_stop = max(0.0, best.object_width_m - 0.002)
            else:
                sim._log("grasp", "closed on nothing")
        elif w > sim._grip_width + 1e-4 and sim.held_object is not None:
            sim.release_held(reason="released")
        sim._grip_cmd = w

    def gripper_state(self) -> GripperState:
        """Width and motor current (high while squeezing a held object)."""
        sim = self.sim
        s = sim.settings
        squeezing = sim.held_object is not None and sim._grip_cmd < sim._grip_width
        base = s.gripper_hold_current_a if squeezing else s.gripper_free_current_a
        current = abs(base + s.gripper_current_noise_a * sim._rng_grasp.standard_normal())
        return GripperState(sim._grip_width, current, sim.time_s)


class SimCameraTransport(CameraTransport):
    """The wrist D435i, ray-cast."""

    def __init__(self, sim: HouseholdSim) -> None:
        """Bind to ``sim``."""
        self.sim = sim

    def intrinsics(self) -> CameraIntrinsics:
        """Intrinsics of the rendered depth image."""
        return self.sim.intrinsics

    def frame(self) -> RGBDFrame:
        """Wait ``perception_latency_s`` (capture + segmentation), then render a depth frame."""
        self.sim.advance(self.sim.settings.perception_latency_s)
        r = self.sim.render()
        if r.depth_finite:  # the renderer's own check of the values it wrote
            return RGBDFrame._prechecked(r.depth_m, self.sim.time_s, r.frame_id)
        return RGBDFrame(r.depth_m, self.sim.time_s, r.frame_id)


class SimLidarTransport(LidarTransport):
    """The Mid-360 on the body, or with ``head=True`` the Go2's head L1, ray-cast."""

    def __init__(self, sim: HouseholdSim, *, head: bool = False) -> None:
        """Bind to ``sim``."""
        self.sim = sim
        self.head = head

    def scan(self) -> LidarScan:
        """One sweep in the lidar frame."""
        points = self.sim.head_lidar_scan() if self.head else self.sim.lidar_scan()
        return LidarScan(points, self.sim.time_s)


class SimDetector(SegmentingDetector):
    """The simulated open-vocabulary segmenter (ground-truth owners + recall + confusion)."""

    def __init__(self, sim: HouseholdSim) -> None:
        """Bind to ``sim``."""
        self.sim = sim

    def detect(self, frame: RGBDFrame, queries: Sequence[str]) -> list[Mask2D]:
        """Masks for ``queries`` in a frame rendered by this simulator."""
        render = self.sim._renders.get(frame.frame_id)
        if render is None:
            raise AnchorValueError(
                f"frame {frame.frame_id} was not rendered by this simulator (or is too old)"
            )
        return simulate_detections(
            self.sim.world, render, queries, self.sim.settings, self.sim._rng_detect
        )
