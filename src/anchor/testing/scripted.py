"""Scripted test doubles of every interface, in the style of py_trees' ``StatusQueue``.

Each double answers its calls from a queue of outcomes, in order, then from ``eventually``
forever. An outcome may be a value (a :class:`~anchor.types.MotionStatus`, a reading, an
observation, ...), an exception instance (raised by the call), :class:`Hang` (the call blocks
until released or for ``seconds``, then the next outcome is used) or :data:`AUTO` (the double
answers from a small kinematic world, :class:`ScriptedScene`, shared by the doubles of one robot).

The scene is deliberately simple but physical: boxes for objects, walls and furniture in the
world frame; the base teleports to successful goals; the TCP follows ``move_to`` commands within
a spherical reach; closing the gripper holds the object whose box is within a few centimetres of
the TCP; releasing drops it straight down (into a container when above one); the camera sees
objects within range and field of view of the base heading and not behind a wall; a 2-D lidar ray
casts against walls and furniture. Every double records its calls (``calls``) so tests can assert
what was commanded (e.g. "no navigation command was issued during the L1 retry").

Example:
    >>> from anchor.testing import ScriptedScene, EMPTY
    >>> scene = ScriptedScene()
    >>> scene.add_object("orange", "orange", (1.0, 0.0, 0.45), (0.07, 0.07, 0.07))
    >>> scene.arm.close.extend([EMPTY])     # the first grasp closes on nothing
    >>> robot = scene.robot()
"""

from __future__ import annotations

import itertools
import math
import threading
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Generic, TypeVar

import numpy as np

from anchor.errors import AnchorValueError
from anchor.geometry import AABB, Box2, FloatArray, Pose2, Pose3, as_points, wrap_angle
from anchor.interfaces import (
    ArmController,
    BaseController,
    GraspProposer,
    LanguageModel,
    Perception,
    Robot,
)
from anchor.reachability.shell import DualEllipsoidShell, Ellipsoid
from anchor.types import (
    CameraSpec,
    Detection,
    GraspCandidates,
    GripperReading,
    MotionResult,
    MotionStatus,
    Observation,
    RobotModel,
)

__all__ = [
    "AUTO",
    "EMPTY",
    "MISS",
    "STOPPED",
    "Hang",
    "OutcomeQueue",
    "ScriptExhaustedError",
    "ScriptedArm",
    "ScriptedBase",
    "ScriptedGraspProposer",
    "ScriptedLanguageModel",
    "ScriptedPerception",
    "ScriptedScene",
    "scripted_model",
    "scripted_shell",
]

T = TypeVar("T")


class _Token:
    def __init__(self, name: str) -> None:
        self._name = name

    def __repr__(self) -> str:
        return self._name


AUTO: Any = _Token("AUTO")
"""Outcome: let the scene decide (the physical answer)."""
EMPTY: Any = _Token("EMPTY")
"""Outcome for ``close_gripper`` (closes on nothing) and ``propose`` (no candidates)."""
MISS: Any = _Token("MISS")
"""Outcome for ``observe``: a frame with no detections (occlusion, detector miss)."""


class ScriptExhaustedError(AnchorValueError):
    """A queue ran out and has no ``eventually`` outcome."""


class Hang:
    """Outcome: the call blocks until :meth:`release` or for ``seconds``, then continues.

    Args:
        seconds: Longest block [s].
        stoppable: Whether the double's ``stop()`` ends the block (a controller that still
            honours stop: the motion then returns ``ABORTED`` without moving); ``False`` is a
            dead controller that ignores it.
    """

    def __init__(self, seconds: float = 3600.0, *, stoppable: bool = False) -> None:
        self.seconds = float(seconds)
        self.stoppable = bool(stoppable)
        self.stopped = False
        """Whether a ``stop()`` ended the block."""
        self._event = threading.Event()

    def wait(self) -> None:
        """Block (called by the double)."""
        self._event.wait(self.seconds)

    def release(self) -> None:
        """Unblock every call waiting on this hang."""
        self._event.set()

    def stop(self) -> None:
        """The double's ``stop()`` was commanded: unblock if :attr:`stoppable`."""
        if self.stoppable:
            self.stopped = True
            self._event.set()


STOPPED: Any = _Token("STOPPED")
"""What :meth:`OutcomeQueue.next` returns when a stoppable :class:`Hang` was ended by stop."""


_NOTHING: Any = _Token("NOTHING")


class OutcomeQueue(Generic[T]):
    """Outcomes in order, then ``eventually`` forever (py_trees ``StatusQueue`` semantics).

    Args:
        outcomes: The scripted outcomes (values, exception instances, :class:`Hang`, tokens).
        eventually: Answer once the queue is empty; omitted -> :class:`ScriptExhaustedError`.
        name: Label for messages.
    """

    def __init__(
        self, outcomes: Iterable[Any] = (), eventually: Any = _NOTHING, name: str = "queue"
    ) -> None:
        self._items: deque[Any] = deque(outcomes)
        self.eventually = eventually
        self.name = name
        self.consumed = 0
        self._lock = threading.Lock()
        self._waiting: Hang | None = None

    def extend(self, outcomes: Iterable[Any]) -> None:
        """Append outcomes."""
        with self._lock:
            self._items.extend(outcomes)

    def __len__(self) -> int:
        return len(self._items)

    def interrupt(self) -> None:
        """Pass a ``stop()`` to the :class:`Hang` a call is blocked on (if any)."""
        hang = self._waiting
        if hang is not None:
            hang.stop()

    def next(self) -> Any:
        """The next outcome: raises scripted exceptions, blocks on hangs.

        Returns :data:`STOPPED` when the call blocked on a stoppable hang that a stop ended.

        Raises:
            ScriptExhaustedError: Empty queue and no ``eventually``.
        """
        while True:
            with self._lock:
                if self._items:
                    item = self._items.popleft()
                    self.consumed += 1
                elif self.eventually is not _NOTHING:
                    item = self.eventually
                else:
                    raise ScriptExhaustedError(
                        f"{self.name}: script exhausted after {self.consumed} outcomes; "
                        "add outcomes or pass eventually="
                    )
            if isinstance(item, Hang):
                self._waiting = item
                item.wait()
                self._waiting = None
                if item.stopped:
                    return STOPPED
                continue
            if isinstance(item, BaseException):
                raise item
            return item


@dataclass
class _Thing:
    name: str
    label: str
    center: FloatArray
    size: FloatArray
    container: bool = False

    def aabb(self) -> AABB:
        return AABB(self.center - self.size / 2, self.center + self.size / 2)

    def points(self, spacing: float = 0.015) -> FloatArray:
        return _box_surface(self.center, self.size, spacing)


def _box_surface(center: FloatArray, size: FloatArray, spacing: float) -> FloatArray:
    """Points on the surface of an axis-aligned box ``(N, 3)`` (deterministic grid)."""
    lo, hi = center - size / 2, center + size / 2
    axes = [np.linspace(lo[i], hi[i], max(2, math.ceil(size[i] / spacing) + 1)) for i in range(3)]
    faces = []
    for i in range(3):
        j, k = [a for a in range(3) if a != i]
        gj, gk = np.meshgrid(axes[j], axes[k], indexing="ij")
        for value in (lo[i], hi[i]):
            face = np.empty((gj.size, 3))
            face[:, i] = value
            face[:, j] = gj.ravel()
            face[:, k] = gk.ravel()
            faces.append(face)
    return np.unique(np.round(np.concatenate(faces), 9), axis=0)


def scripted_shell() -> DualEllipsoidShell:
    """The scripted robot's shell in the arm-base frame.

    A 0.35 m sphere 0.35 m ahead of the shoulder minus a 0.2 m core about the shoulder: a
    conservative front part of the scripted arm's 0.7 m reach.
    """
    shoulder = np.array([0.0, 0.0, 0.1])
    return DualEllipsoidShell(
        Ellipsoid.sphere(shoulder + np.array([0.35, 0.0, 0.0]), 0.35),
        Ellipsoid.sphere(shoulder, 0.2),
        0.5,
        "scripted",
    )


def _shell_path() -> Path:
    return Path(str(resources.files("anchor.testing").joinpath("data/scripted_shell.json")))


def scripted_model() -> RobotModel:
    """The static model of the scripted robot (arm mounted 0.3 m above the base origin)."""
    return RobotModel(
        name="scripted",
        urdf_path=Path("scripted.urdf"),
        arm_base_frame="arm_base",
        ee_frame="ee",
        T_base_armbase=Pose3.from_translation((0.0, 0.0, 0.3)),
        footprint_radius_m=0.3,
        camera=CameraSpec(math.radians(87), math.radians(58), 0.2, 3.0),
        gripper_max_width_m=0.088,
        shell_path=_shell_path(),
    )


def _ray_boxes(
    origin_xy: FloatArray, dirs: FloatArray, boxes: Sequence[Box2], max_range: float
) -> FloatArray:
    """Distance along each ray ``(R, 2)`` to the nearest box (slab test), ``inf`` if none."""
    if not boxes:
        return np.full(dirs.shape[0], np.inf)
    lo = np.array([b.lo for b in boxes])  # (B, 2)
    hi = np.array([b.hi for b in boxes])
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dirs[:, None, :]  # (R, 1, 2)
        t1 = (lo[None] - origin_xy) * inv
        t2 = (hi[None] - origin_xy) * inv
    tmin = np.nanmax(np.minimum(t1, t2), axis=2)
    tmax = np.nanmin(np.maximum(t1, t2), axis=2)
    hit = (tmax >= np.maximum(tmin, 0.0)) & (tmin <= max_range)
    t = np.where(hit, np.maximum(tmin, 0.0), np.inf)
    return np.asarray(t.min(axis=1), dtype=np.float64)


class ScriptedScene:
    """A small kinematic world the scripted doubles answer :data:`AUTO` from.

    Args:
        base_pose: Initial chassis pose (world frame).
        model: The robot model (default :func:`scripted_model`).
        view_range_m: Camera detection range [m].
        reach_m: Arm reach about the shoulder (0.1 m above the arm base) [m].
        lidar_rays: Rays per scan over 360 degrees.
        lidar_range_m: Lidar range [m].
        point_noise_m: Std of Gaussian noise on detected points [m].
        seed: Seed of the noise generator.
    """

    def __init__(
        self,
        *,
        base_pose: Pose2 | None = None,
        model: RobotModel | None = None,
        view_range_m: float = 2.5,
        reach_m: float = 0.7,
        lidar_rays: int = 180,
        lidar_range_m: float = 8.0,
        point_noise_m: float = 0.0,
        seed: int = 0,
    ) -> None:
        self.base_pose = Pose2(0.0, 0.0, 0.0) if base_pose is None else base_pose
        self.model = scripted_model() if model is None else model
        self.view_range_m = float(view_range_m)
        self.reach_m = float(reach_m)
        self.lidar_rays = int(lidar_rays)
        self.lidar_range_m = float(lidar_range_m)
        self.point_noise_m = float(point_noise_m)
        self.rng = np.random.default_rng(seed)
        self.time = 0.0
        self.objects: dict[str, _Thing] = {}
        self.walls: list[Box2] = []
        self.furniture: list[_Thing] = []
        self.held: str | None = None
        self.T_armbase_ee = Pose3.from_translation((0.25, 0.0, 0.2))
        self.events: list[tuple[str, int, Callable[[ScriptedScene], None]]] = []
        self.counts: dict[str, int] = {}
        self.base = ScriptedBase(self)
        self.arm = ScriptedArm(self)
        self.perception = ScriptedPerception(self)
        self.grasps = ScriptedGraspProposer(self)

    # -- building ---------------------------------------------------------------------------
    def add_object(
        self,
        name: str,
        label: str,
        center_xyz: Sequence[float],
        size_xyz: Sequence[float],
        *,
        container: bool = False,
    ) -> None:
        """Add a graspable object (or a container) as an axis-aligned box [m]."""
        c = np.asarray(center_xyz, dtype=np.float64).reshape(3)
        s = np.asarray(size_xyz, dtype=np.float64).reshape(3)
        if not (np.all(np.isfinite(c)) and np.all(s > 0)):
            raise AnchorValueError(f"object {name!r}: bad centre {c} or size {s}")
        self.objects[name] = _Thing(name, label, c, s, container)

    def add_wall(self, lo_xy: Sequence[float], hi_xy: Sequence[float]) -> None:
        """Add a wall: blocks the lidar, the camera and the base."""
        self.walls.append(Box2(np.asarray(lo_xy, float), np.asarray(hi_xy, float)))

    def add_furniture(self, lo_xyz: Sequence[float], hi_xyz: Sequence[float]) -> None:
        """Add furniture (a table): seen by the lidar and the depth cloud, not blocking the view."""
        lo, hi = np.asarray(lo_xyz, float), np.asarray(hi_xyz, float)
        self.furniture.append(_Thing(f"furniture{len(self.furniture)}", "", (lo + hi) / 2, hi - lo))

    def move_object(self, name: str, center_xyz: Sequence[float]) -> None:
        """Teleport an object (a disturbance); a held object is dropped first."""
        if self.held == name:
            self.held = None
        self.objects[name].center = np.asarray(center_xyz, dtype=np.float64).reshape(3)

    def remove_object(self, name: str) -> None:
        """Remove an object from the scene."""
        if self.held == name:
            self.held = None
        del self.objects[name]

    def drop_held(self) -> None:
        """The held object slips and falls to the floor below the gripper."""
        if self.held is not None:
            obj = self.objects[self.held]
            self.held = None
            obj.center = np.array([obj.center[0], obj.center[1], obj.size[2] / 2])

    def schedule(self, after: str, call: int, fn: Callable[[ScriptedScene], None]) -> None:
        """Run ``fn(scene)`` right after the ``call``-th (1-based) call of method ``after``.

        ``after`` is one of ``navigate_to``, ``move_to``, ``close_gripper``, ``open_gripper``,
        ``observe``, ``propose``.
        """
        self.events.append((after, int(call), fn))

    def _tick(self, method: str) -> None:
        self.counts[method] = self.counts.get(method, 0) + 1
        for after, call, fn in list(self.events):
            if after == method and call == self.counts[method]:
                fn(self)

    def robot(self) -> Robot:
        """The :class:`~anchor.interfaces.Robot` made of this scene's doubles."""
        return Robot(self.base, self.arm, self.perception, self.grasps, self.model)

    # -- kinematics ---------------------------------------------------------------------------
    def tcp_world(self) -> Pose3:
        """T_world_ee for the current base pose and TCP command."""
        return self.model.arm_base_in_world(self.base_pose) @ self.T_armbase_ee

    def ik_check(self, T_armbase_ee: Pose3) -> bool:
        """Alias of :meth:`reachable`, the scripted arm's exact IK answer."""
        return self.reachable(T_armbase_ee)

    def reachable(self, T_armbase_ee: Pose3) -> bool:
        """Whether the scripted arm reaches ``T_armbase_ee`` (sphere about the shoulder)."""
        p = T_armbase_ee.translation - np.array([0.0, 0.0, 0.1])
        return bool(0.15 <= float(np.linalg.norm(p)) <= self.reach_m)

    def carry(self) -> None:
        """Move the held object with the TCP."""
        if self.held is not None:
            self.objects[self.held].center = self.tcp_world().translation.copy()

    def near_tcp(self, tolerance_m: float = 0.03) -> str | None:
        """The graspable object whose box is within ``tolerance_m`` of the TCP, if any."""
        tcp = self.tcp_world().translation
        best: tuple[float, str] | None = None
        for obj in self.objects.values():
            if obj.container:
                continue
            box = obj.aabb()
            gap = float(np.linalg.norm(np.maximum(0.0, np.maximum(box.lo - tcp, tcp - box.hi))))
            if gap <= tolerance_m and (best is None or gap < best[0]):
                best = (gap, obj.name)
        return None if best is None else best[1]

    def visible(self, obj: _Thing) -> bool:
        """Whether the camera (on the base, facing its heading) sees ``obj``."""
        if obj.name == self.held:
            return True
        d = obj.center[:2] - self.base_pose.xy
        dist = float(np.linalg.norm(d))
        if dist > self.view_range_m:
            return False
        if dist > 1e-6:
            bearing = wrap_angle(math.atan2(d[1], d[0]) - self.base_pose.theta)
            if abs(bearing) > self.model.camera.hfov_rad / 2:
                return False
            block = _ray_boxes(self.base_pose.xy, (d / dist)[None], self.walls, dist)
            if float(block[0]) < dist - 1e-6:
                return False
        return True

    def scan(self) -> FloatArray:
        """Lidar points ``(K, 3)`` at 0.3 m height, world frame.

        Rays without a return end 0.5 m beyond ``lidar_range_m``; consumers cut rays at the range,
        so they count as free space without an obstacle.
        """
        angles = np.linspace(-math.pi, math.pi, self.lidar_rays, endpoint=False)
        dirs = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        boxes = self.walls + [f.aabb().xy() for f in self.furniture]
        t = _ray_boxes(self.base_pose.xy, dirs, boxes, self.lidar_range_m)
        # rays without a return are reported just beyond the range (free space up to it)
        t = np.where(np.isfinite(t), t, self.lidar_range_m + 0.5)
        hits = self.base_pose.xy + dirs * t[:, None]
        return np.column_stack([hits, np.full(hits.shape[0], 0.3)])

    def observation(self, queries: Sequence[str], *, miss: bool = False) -> Observation:
        """The frame the camera and lidar would produce now."""
        detections: list[Detection] = []
        clouds = []
        for obj in sorted(self.objects.values(), key=lambda o: o.name):
            if not self.visible(obj):
                continue
            pts = obj.points()
            if self.point_noise_m > 0:
                pts = pts + self.rng.normal(0.0, self.point_noise_m, pts.shape)
            clouds.append(pts)
            if obj.label in queries and not miss:
                detections.append(Detection(obj.label, 0.9, pts, len(detections)))
        for f in self.furniture:
            pts = f.points(0.05)
            near = np.linalg.norm(pts[:, :2] - self.base_pose.xy, axis=1) <= self.view_range_m
            clouds.append(pts[near])
        roi = self.objects[self.held].points() if self.held is not None else np.zeros((0, 3))
        cam = self.base_pose.to_pose3(0.5) @ Pose3.from_rpy(-math.pi / 2, 0.0, -math.pi / 2)
        return Observation(
            timestamp=self.time,
            camera_pose=cam,
            detections=tuple(detections),
            cloud_world=np.concatenate(clouds) if clouds else np.zeros((0, 3)),
            wrist_roi_points=roi,
            scan_world=self.scan(),
            scan_origin_world=np.array([self.base_pose.x, self.base_pose.y, 0.3]),
        )


def _motion(outcome: Any, duration: float = 0.0, distance: float = 0.0) -> MotionResult:
    if isinstance(outcome, MotionResult):
        return outcome
    if isinstance(outcome, MotionStatus):
        return MotionResult(outcome, f"scripted {outcome.value}", duration, distance)
    raise AnchorValueError(f"not a motion outcome: {outcome!r} (use MotionStatus, MotionResult)")


class ScriptedBase(BaseController):
    """Base double: ``navigate`` outcomes (default :data:`AUTO`: arrive at the goal).

    Outcomes: :data:`AUTO`, a :class:`~anchor.types.MotionStatus` / ``MotionResult`` (a
    non-success leaves the pose unchanged), a :class:`~anchor.geometry.Pose2` (arrive there
    instead, e.g. drift), an exception or :class:`Hang`.
    """

    def __init__(
        self,
        scene: ScriptedScene | None = None,
        navigate: Iterable[Any] = (),
        *,
        speed_mps: float = 0.5,
    ) -> None:
        self.scene = ScriptedScene() if scene is None else scene
        self.navigate: OutcomeQueue[Any] = OutcomeQueue(navigate, AUTO, "ScriptedBase.navigate")
        self.speed_mps = speed_mps
        self.calls: list[tuple[str, Any]] = []
        self.pose_errors: OutcomeQueue[Any] = OutcomeQueue((), AUTO, "ScriptedBase.pose")

    @property
    def navigation_commands(self) -> list[Pose2]:
        """Goals of every ``navigate_to`` call so far."""
        return [arg for name, arg in self.calls if name == "navigate_to"]

    def pose(self) -> Pose2:
        """Current pose."""
        outcome = self.pose_errors.next()
        return self.scene.base_pose if outcome is AUTO else Pose2(*outcome)

    def navigate_to(
        self, goal: Pose2, *, via: Sequence[Pose2] = (), timeout_s: float = 60.0
    ) -> MotionResult:
        """Drive to ``goal`` per the script."""
        self.calls.append(("navigate_to", goal))
        outcome = self.navigate.next()
        scene = self.scene
        start = scene.base_pose
        if outcome is STOPPED:
            return MotionResult(MotionStatus.ABORTED, "stopped by stop()")
        target = goal if outcome is AUTO else outcome if isinstance(outcome, Pose2) else None
        if target is not None:
            legs = (start, *via, target)
            dist = sum(a.distance_to(b) for a, b in itertools.pairwise(legs))
            duration = dist / self.speed_mps + abs(wrap_angle(target.theta - start.theta)) / 1.0
            scene.base_pose = target
            scene.time += duration
            scene.carry()
            result = MotionResult(MotionStatus.SUCCEEDED, "", duration, dist)
        else:
            scene.time += 1.0
            result = _motion(outcome, 1.0)
        scene._tick("navigate_to")
        return result

    def stop(self) -> None:
        """Record a stop; it ends a stoppable :class:`Hang` a ``navigate_to`` is blocked on."""
        self.calls.append(("stop", None))
        self.navigate.interrupt()


class ScriptedArm(ArmController):
    """Arm double with ``move`` and ``close`` outcome queues.

    ``move`` defaults to :data:`AUTO` (reach within the scene's sphere); ``close`` to :data:`AUTO`
    (hold the object at the TCP); :data:`EMPTY` closes on nothing; a ``GripperReading`` is
    returned as is.
    """

    def __init__(
        self,
        scene: ScriptedScene | None = None,
        move: Iterable[Any] = (),
        close: Iterable[Any] = (),
    ) -> None:
        self.scene = ScriptedScene() if scene is None else scene
        self.move: OutcomeQueue[Any] = OutcomeQueue(move, AUTO, "ScriptedArm.move")
        self.close: OutcomeQueue[Any] = OutcomeQueue(close, AUTO, "ScriptedArm.close")
        self.calls: list[tuple[str, Any]] = []
        self._reading = GripperReading(self.scene.model.gripper_max_width_m, 0.0, False)

    def move_to(self, T_armbase_ee: Pose3, *, timeout_s: float = 10.0) -> MotionResult:
        """Move the TCP per the script."""
        self.calls.append(("move_to", T_armbase_ee))
        outcome = self.move.next()
        if outcome is STOPPED:
            return MotionResult(MotionStatus.ABORTED, "stopped by stop()")
        scene = self.scene
        scene.time += 1.5
        if outcome is AUTO:
            if scene.reachable(T_armbase_ee):
                scene.T_armbase_ee = T_armbase_ee
                scene.carry()
                result = MotionResult(MotionStatus.SUCCEEDED, "", 1.5)
            else:
                result = MotionResult(MotionStatus.UNREACHABLE, "outside the scripted reach")
        else:
            result = _motion(outcome, 1.5)
            if result.ok:
                scene.T_armbase_ee = T_armbase_ee
                scene.carry()
        scene._tick("move_to")
        return result

    def home(self, *, timeout_s: float = 10.0) -> MotionResult:
        """Return the TCP to its stowed pose."""
        self.calls.append(("home", None))
        self.scene.T_armbase_ee = Pose3.from_translation((0.25, 0.0, 0.2))
        self.scene.carry()
        self.scene.time += 1.0
        return MotionResult(MotionStatus.SUCCEEDED, "", 1.0)

    def open_gripper(self, width_m: float | None = None) -> GripperReading:
        """Open; a held object drops straight down (into a container below it)."""
        self.calls.append(("open_gripper", width_m))
        scene = self.scene
        scene.time += 0.5
        if scene.held is not None:
            obj = scene.objects[scene.held]
            scene.held = None
            z = obj.size[2] / 2
            for c in scene.objects.values():
                box = c.aabb()
                inside = np.all((obj.center[:2] >= box.lo[:2]) & (obj.center[:2] <= box.hi[:2]))
                if c.container and inside:
                    z = max(z, box.lo[2] + obj.size[2] / 2 + 0.01)
            for f in scene.furniture:
                box = f.aabb()
                inside = np.all((obj.center[:2] >= box.lo[:2]) & (obj.center[:2] <= box.hi[:2]))
                if inside and box.hi[2] <= obj.center[2]:
                    z = max(z, box.hi[2] + obj.size[2] / 2)
            obj.center = np.array([obj.center[0], obj.center[1], z])
        width = scene.model.gripper_max_width_m if width_m is None else float(width_m)
        self._reading = GripperReading(width, 0.0, False)
        scene._tick("open_gripper")
        return self._reading

    def close_gripper(self) -> GripperReading:
        """Close per the script."""
        self.calls.append(("close_gripper", None))
        outcome = self.close.next()
        scene = self.scene
        scene.time += 0.5
        if isinstance(outcome, GripperReading):
            self._reading = outcome
        else:
            name = scene.near_tcp() if outcome is AUTO else None
            if outcome is not AUTO and outcome is not EMPTY:
                raise AnchorValueError(f"not a close_gripper outcome: {outcome!r}")
            if name is not None:
                scene.held = name
                width = float(min(scene.objects[name].size[:2].min(), 0.088))
                self._reading = GripperReading(width, 0.9, True)
            else:
                self._reading = GripperReading(0.0, 0.05, True)
        scene._tick("close_gripper")
        return self._reading

    def stop(self) -> None:
        """Record a stop; it ends a stoppable :class:`Hang` a ``move_to`` is blocked on."""
        self.calls.append(("stop", None))
        self.move.interrupt()

    def gripper(self) -> GripperReading:
        """The gripper state (empty after a slip)."""
        if self._reading.current_a > 0.3 and self.scene.held is None:
            self._reading = GripperReading(0.0, 0.05, True)
        return self._reading


class ScriptedPerception(Perception):
    """Perception double with a ``frames`` outcome queue.

    :data:`AUTO` (default) is what the scene shows, :data:`MISS` a frame without detections; an
    ``Observation`` is returned as is.
    """

    def __init__(self, scene: ScriptedScene | None = None, frames: Iterable[Any] = ()) -> None:
        self.scene = ScriptedScene() if scene is None else scene
        self.frames: OutcomeQueue[Any] = OutcomeQueue(frames, AUTO, "ScriptedPerception.frames")
        self.calls: list[tuple[str, Any]] = []

    def observe(self, queries: Sequence[str]) -> Observation:
        """One frame per the script."""
        self.calls.append(("observe", tuple(queries)))
        outcome = self.frames.next()
        self.scene.time += 0.1
        if isinstance(outcome, Observation):
            obs = outcome
        elif outcome is AUTO or outcome is MISS:
            obs = self.scene.observation(queries, miss=outcome is MISS)
        else:
            raise AnchorValueError(f"not an observe outcome: {outcome!r}")
        self.scene._tick("observe")
        return obs


def _top_down(yaw: float) -> FloatArray:
    a = np.array([0.0, 0.0, -1.0])
    c = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    return np.column_stack([a, c, np.cross(a, c)])


class ScriptedGraspProposer(GraspProposer):
    """Grasp double with a ``proposals`` outcome queue.

    :data:`AUTO` (default) gives four top-down grasps at the cloud's centroid plus one steeply
    tilted side grasp with the highest raw score; :data:`EMPTY` gives none.
    """

    def __init__(self, scene: ScriptedScene | None = None, proposals: Iterable[Any] = ()) -> None:
        self.scene = ScriptedScene() if scene is None else scene
        self.proposals: OutcomeQueue[Any] = OutcomeQueue(
            proposals, AUTO, "ScriptedGraspProposer.proposals"
        )
        self.calls: list[tuple[str, Any]] = []

    def propose(
        self, points_world: FloatArray, colors: FloatArray | None = None
    ) -> GraspCandidates:
        """Candidates per the script."""
        pts = as_points(points_world, "ScriptedGraspProposer.points_world")
        self.calls.append(("propose", pts.shape[0]))
        outcome = self.proposals.next()
        self.scene._tick("propose")
        if isinstance(outcome, GraspCandidates):
            return outcome
        if outcome is EMPTY or pts.shape[0] == 0:
            return GraspCandidates.empty()
        if outcome is not AUTO:
            raise AnchorValueError(f"not a propose outcome: {outcome!r}")
        c = pts.mean(axis=0)
        jitter = self.scene.rng.normal(0.0, 0.002, (4, 3))
        yaws = [0.0, math.pi / 4, math.pi / 2, 3 * math.pi / 4]
        rots = [_top_down(y) for y in yaws]
        trans = [c + jitter[i] for i in range(4)]
        tilted = np.array([math.sin(math.radians(60.0)), 0.0, -math.cos(math.radians(60.0))])
        closing = np.array([0.0, 1.0, 0.0])
        rots.append(np.column_stack([tilted, closing, np.cross(tilted, closing)]))
        trans.append(c)
        scores = np.array([0.8, 0.75, 0.7, 0.65, 0.95])
        k = len(rots)
        return GraspCandidates(
            scores,
            np.full(k, 0.06),
            np.full(k, 0.02),
            np.full(k, 0.02),
            np.array(rots),
            np.array(trans),
        )


class ScriptedLanguageModel(LanguageModel):
    """Language-model double: ``replies`` in order, then ``eventually`` (raises when omitted)."""

    def __init__(self, replies: Iterable[Any] = (), eventually: Any = _NOTHING) -> None:
        self.replies: OutcomeQueue[Any] = OutcomeQueue(
            replies, eventually, "ScriptedLanguageModel.replies"
        )
        self.prompts: list[str] = []

    def complete(self, prompt: str) -> str:
        """The next scripted reply."""
        self.prompts.append(prompt)
        reply = self.replies.next()
        if not isinstance(reply, str):
            raise AnchorValueError(f"ScriptedLanguageModel reply must be str, got {reply!r}")
        return reply
