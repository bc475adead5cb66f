"""The Go2 + ARX X5 + wrist D435i adapters: anchor's interfaces over small transports.

All robot-side logic lives here once and runs unchanged on the simulator's transports
(:mod:`anchor.sim`) and on the hardware transports (:mod:`anchor.robots.go2_arx.hardware`):

* :class:`Go2BaseController` follows a waypoint path by body-frame velocity commands (the Go2 is
  holonomic), with the tolerances, speed limits, stall detection and timeout of
  :class:`BaseControllerConfig`; a transport fault becomes a ``COLLISION``/``ERROR`` result.
* :class:`ArxArmController` solves IK with pinocchio (:class:`~anchor.reachability.kinematics.ArmModel`),
  returns ``UNREACHABLE`` when no collision-free solution exists (nothing moves), streams a
  joint-space trajectory within the velocity limit and reads the gripper width and motor current.
* :class:`WristPerception` turns a depth frame plus an open-vocabulary segmenter
  (:class:`SegmentingDetector`) into world-frame detections, using the base pose, the mount
  transform and the arm's forward kinematics to place the camera; a lidar sweep becomes
  ``Observation.scan_world``.

Transport exceptions never escape: they become ``MotionStatus.ERROR`` results (motions) or
:class:`~anchor.errors.AnchorAdapterError` (perception).
"""

from __future__ import annotations

import abc
import contextlib
import dataclasses
import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from anchor.errors import AnchorAdapterError, AnchorTypeError, AnchorValueError
from anchor.geometry import (
    FloatArray,
    Pose2,
    Pose3,
    points_in_box,
    voxel_downsample,
    wrap_angle,
)
from anchor.interfaces import ArmController, BaseController, Perception
from anchor.robots.go2_arx.transports import (
    ArmTransport,
    BaseState,
    BaseTransport,
    CameraTransport,
    Clock,
    LidarTransport,
    RGBDFrame,
)
from anchor.types import (
    Detection,
    FootprintBox,
    GripperReading,
    MotionResult,
    MotionStatus,
    Observation,
    RobotModel,
)

if TYPE_CHECKING:
    from anchor.reachability.kinematics import ArmModel

__all__ = [
    "ArmControllerConfig",
    "ArxArmController",
    "BaseControllerConfig",
    "Go2BaseController",
    "Mask2D",
    "PerceptionConfig",
    "SegmentingDetector",
    "WristPerception",
]


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise AnchorValueError(f"{name} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class BaseControllerConfig:
    """Path following of :class:`Go2BaseController`."""

    control_period_s: float = 0.1
    """Period of the velocity command loop [s]."""
    max_linear_mps: float = 0.6
    """Commanded speed limit [m/s]."""
    max_angular_rps: float = 1.2
    """Commanded yaw-rate limit [rad/s]."""
    carry_max_angular_rps: float = 0.6
    """Yaw-rate limit while the gripper holds a load (the controller's ``payload``) [rad/s].
    Turning sweeps the stowed hand round the body; in the MuJoCo backend a held item creeps
    along the fingers while the base turns, 15.8 mm over two turns at 1.2 rad/s and 1.6 mm at
    0.6 rad/s for every item alike (``benchmarks/bench_grip_creep.py``), enough at full rate for
    a long carry to drop it. A gentler turn with a load is also what a real carry wants (less
    swing of the arm and its load); set it to ``max_angular_rps`` to turn it off."""
    gain_linear: float = 1.5
    """Proportional gain from position error to velocity [1/s]."""
    gain_angular: float = 2.0
    """Proportional gain from heading error to yaw rate [1/s]."""
    position_tolerance_m: float = 0.03
    """Goal reached when within this distance [m] ..."""
    yaw_tolerance_rad: float = 0.04
    """... and this heading error [rad]."""
    waypoint_tolerance_m: float = 0.05
    """Intermediate waypoints count as passed within this distance [m]. The base turns towards the
    next one from there, cutting a path's corner by up to this x sin(half the turn): 3.5 cm at a
    right angle (0.15 m cut 10.6 cm, more than the 5 cm clearance paths keep)."""
    face_travel_beyond_m: float = 0.6
    """Farther than this from the goal the base faces its direction of travel [m]."""
    stall_window_s: float = 3.0
    """Give up (``ABORTED``) when the remaining distance shrank by less than ..."""
    stall_progress_m: float = 0.02
    """... this much [m] over ``stall_window_s``."""

    obstacle_stop_decel_mps2: float = 1.5
    """Lidar stop: the deceleration the stopping distance assumes [m/s^2] (the base's
    acceleration limit; the simulator's ``base_accel_mps2``)."""
    obstacle_stop_latency_s: float = 0.2
    """Lidar stop: sweep age plus command latency added to the stopping distance [s] (two
    control periods)."""
    obstacle_stop_points: int = 3
    """Lidar stop: this many returns inside the swept rectangle stop the base (fewer are noise)."""
    obstacle_z_band_m: tuple[float, float] = (0.05, 0.45)
    """Lidar stop: returns in this height band above the floor are obstacles [m] (the body's
    height, FACTS section 2, and a few centimetres)."""

    def __post_init__(self) -> None:
        for name in (
            "control_period_s",
            "max_linear_mps",
            "max_angular_rps",
            "carry_max_angular_rps",
            "gain_linear",
            "gain_angular",
            "position_tolerance_m",
            "yaw_tolerance_rad",
            "waypoint_tolerance_m",
            "stall_window_s",
            "obstacle_stop_decel_mps2",
            "obstacle_stop_latency_s",
        ):
            _positive(f"BaseControllerConfig.{name}", getattr(self, name))
        if not (isinstance(self.obstacle_stop_points, int) and self.obstacle_stop_points >= 1):
            raise AnchorValueError(
                "BaseControllerConfig.obstacle_stop_points must be an int >= 1, got "
                f"{self.obstacle_stop_points!r}"
            )


class Go2BaseController(BaseController):
    """Holonomic path following for the Go2 over a :class:`BaseTransport`.

    With a ``lidar`` and the body's ``footprint`` the base stops short (``ABORTED``, "obstacle
    ahead") when a sweep shows ``obstacle_stop_points`` returns in the body's height band inside
    the footprint rectangle swept over the stopping distance of the commanded motion
    (v^2 / 2a + v * latency along the velocity, the yaw rate's turn over the same time): an
    obstacle the map did not have, or a path that passes closer than planned. Returns inside the
    rectangle where it stands are the robot's own arm and load, not obstacles.
    """

    def __init__(
        self,
        transport: BaseTransport,
        clock: Clock,
        config: BaseControllerConfig | None = None,
        *,
        lidar: LidarTransport | None = None,
        lidar_in_base: Pose3 | None = None,
        footprint: FootprintBox | None = None,
        ground_lidar: tuple[LidarTransport, Pose3] | None = None,
        payload: Callable[[], bool] | None = None,
    ) -> None:
        """Wrap ``transport``; ``clock`` paces the loop (the simulator's clock steps the world).

        ``lidar`` (mounted at ``lidar_in_base``, default the base origin) and ``footprint``
        enable the lidar stop; either ``None`` disables it. ``payload`` tells whether the
        gripper holds a load (read once per ``navigate_to``): while it does, the yaw rate is
        limited to ``carry_max_angular_rps`` (a reading that fails counts as loaded).
        """
        self.payload = payload
        self.transport = transport
        self.clock = clock
        self.config = config or BaseControllerConfig()
        self._halt = threading.Event()
        self.lidar = lidar
        self.lidar_in_base = lidar_in_base if lidar_in_base is not None else Pose3.identity()
        self.footprint = footprint
        self.ground_lidar = ground_lidar
        """A downward-looking lidar and its mount (the Go2's head L1): its returns stop the
        base too (low obstacles the body lidar's rays pass over)."""

    def _obstacle_ahead(self, vx: float, vy: float, wz: float) -> bool:
        """Whether the latest sweep has an obstacle inside the stopping sweep of (vx, vy, wz)."""
        if self.lidar is None or self.footprint is None:
            return False
        cfg = self.config
        pts = self.lidar_in_base.apply(np.asarray(self.lidar.scan().points_sensor))
        if self.ground_lidar is not None:
            transport, mount = self.ground_lidar
            low = np.asarray(transport.scan().points_sensor)
            if low.shape[0]:
                pts = np.vstack([pts, mount.apply(low)])
        if pts.shape[0] == 0:
            return False
        z_lo, z_hi = cfg.obstacle_z_band_m
        pts = pts[(pts[:, 2] >= z_lo) & (pts[:, 2] <= z_hi)]
        box = self.footprint
        # returns above the body's own rectangle are the robot itself (the arm, a carried load
        # over the body): an obstacle cannot be there without a contact, which the transport's
        # fault reports
        pts = pts[~box.contains_uv(pts[:, 0], pts[:, 1])]
        v = math.hypot(vx, vy)
        t_stop = v / cfg.obstacle_stop_decel_mps2 / 2.0 + cfg.obstacle_stop_latency_s
        hit = np.zeros(pts.shape[0], dtype=bool)
        # the rectangle now, and advanced along the motion in steps no longer than 5 cm / 0.1 rad
        steps = max(1, math.ceil(max(v * t_stop / 0.05, abs(wz) * t_stop / 0.1)))
        for k in range(steps + 1):
            t = t_stop * k / steps
            yaw = wz * t
            c, sn = math.cos(yaw), math.sin(yaw)
            dx, dy = pts[:, 0] - vx * t, pts[:, 1] - vy * t
            hit |= box.contains_uv(c * dx + sn * dy, -sn * dx + c * dy)
        return int(np.count_nonzero(hit)) >= cfg.obstacle_stop_points

    def _state(self) -> BaseState:
        return self.transport.state()

    def pose(self) -> Pose2:
        """The chassis pose reported by the transport (world frame)."""
        try:
            s = self._state()
        except Exception as exc:
            raise AnchorAdapterError(f"Go2 base transport failed to report a state: {exc}") from exc
        return Pose2(s.x, s.y, s.yaw)

    def stop(self) -> None:
        """Zero velocity; a running ``navigate_to`` returns ``ABORTED`` at its next control step."""
        self._halt.set()
        try:
            self.transport.stop()
        except Exception as exc:
            raise AnchorAdapterError(f"Go2 base transport failed to stop: {exc}") from exc

    def navigate_to(
        self, goal: Pose2, *, via: Sequence[Pose2] = (), timeout_s: float = 60.0
    ) -> MotionResult:
        """Follow ``via`` then stop at ``goal`` (world frame) within the configured tolerances."""
        if not isinstance(goal, Pose2) or not all(isinstance(w, Pose2) for w in via):
            raise AnchorTypeError("navigate_to expects Pose2 goal and Pose2 waypoints")
        _positive("timeout_s", timeout_s)
        cfg = self.config
        if self.payload is not None and cfg.carry_max_angular_rps < cfg.max_angular_rps:
            try:
                loaded = bool(self.payload())
            except Exception:
                loaded = True
            if loaded:
                cfg = dataclasses.replace(cfg, max_angular_rps=cfg.carry_max_angular_rps)
        waypoints = [*via, goal]
        self._halt.clear()
        try:
            return self._follow(waypoints, timeout_s, cfg)
        except Exception as exc:  # the SDK's errors become results
            with contextlib.suppress(Exception):
                self.transport.stop()
            return MotionResult(MotionStatus.ERROR, f"base transport error: {exc}")

    def _follow(
        self, waypoints: list[Pose2], timeout_s: float, cfg: BaseControllerConfig
    ) -> MotionResult:
        t0 = self.clock.now()
        s = self._state()
        travelled = 0.0
        last_xy = np.array([s.x, s.y])
        k = 0
        window_t, window_d = t0, math.inf
        commanded = False
        while True:
            now = self.clock.now()
            if self._halt.is_set():
                self.transport.stop()
                return MotionResult(MotionStatus.ABORTED, "stopped by stop()", now - t0, travelled)
            if s.fault and commanded:
                self.transport.stop()
                status = MotionStatus.COLLISION if "collision" in s.fault else MotionStatus.ERROR
                return MotionResult(status, f"base fault: {s.fault}", now - t0, travelled)
            target = waypoints[k]
            dx, dy = target.x - s.x, target.y - s.y
            dist = math.hypot(dx, dy)
            final = k == len(waypoints) - 1
            if not final and dist < cfg.waypoint_tolerance_m:
                k += 1
                continue
            remaining = dist + sum(
                waypoints[i].distance_to(waypoints[i + 1]) for i in range(k, len(waypoints) - 1)
            )
            yaw_err = wrap_angle(target.theta - s.yaw)
            if final and dist < cfg.position_tolerance_m and abs(yaw_err) < cfg.yaw_tolerance_rad:
                self.transport.stop()
                return MotionResult(MotionStatus.SUCCEEDED, "", now - t0, travelled)
            if now - t0 > timeout_s:
                self.transport.stop()
                return MotionResult(
                    MotionStatus.TIMEOUT,
                    f"goal not reached in {timeout_s:.1f} s ({remaining:.2f} m left)",
                    now - t0,
                    travelled,
                )
            if now - window_t >= cfg.stall_window_s:
                if (
                    window_d - remaining < cfg.stall_progress_m
                    and remaining > cfg.position_tolerance_m
                ):
                    self.transport.stop()
                    return MotionResult(
                        MotionStatus.ABORTED,
                        f"stalled: {remaining:.2f} m left, no progress in {cfg.stall_window_s} s",
                        now - t0,
                        travelled,
                    )
                window_t, window_d = now, remaining
            elif not math.isfinite(window_d):
                window_d = remaining
            # heading: face the travel direction when far, the goal heading when close
            if remaining > cfg.face_travel_beyond_m and dist > 1e-6:
                heading_err = wrap_angle(math.atan2(dy, dx) - s.yaw)
            else:
                heading_err = yaw_err
            c, sn = math.cos(s.yaw), math.sin(s.yaw)
            ex, ey = c * dx + sn * dy, -sn * dx + c * dy
            speed = min(cfg.max_linear_mps, cfg.gain_linear * remaining)
            if not final:
                speed = cfg.max_linear_mps if remaining > cfg.face_travel_beyond_m else speed
            norm = math.hypot(ex, ey)
            vx, vy = (speed * ex / norm, speed * ey / norm) if norm > 1e-9 else (0.0, 0.0)
            # slow down while turning hard so the path stays close to the line
            turn = min(1.0, abs(heading_err) / 1.0)
            vx, vy = vx * (1.0 - 0.7 * turn), vy * (1.0 - 0.7 * turn)
            wz = max(-cfg.max_angular_rps, min(cfg.max_angular_rps, cfg.gain_angular * heading_err))
            if self._obstacle_ahead(vx, vy, wz):
                self.transport.stop()
                return MotionResult(
                    MotionStatus.ABORTED,
                    f"obstacle ahead: stopped short with {remaining:.2f} m left",
                    now - t0,
                    travelled,
                )
            self.transport.send_velocity(vx, vy, wz)
            commanded = True
            self.clock.sleep(cfg.control_period_s)
            s = self._state()
            xy = np.array([s.x, s.y])
            travelled += float(np.linalg.norm(xy - last_xy))
            last_xy = xy


@dataclass(frozen=True)
class ArmControllerConfig:
    """Joint-space motion and gripper thresholds of :class:`ArxArmController`."""

    control_period_s: float = 0.1
    """Period of the joint command stream [s]."""
    max_joint_speed_rps: float = 1.2
    """Joint speed of the streamed trajectory [rad/s] (SDK limit: 5 rad/s)."""
    joint_tolerance_rad: float = 0.01
    """A motion has arrived when every joint is this close [rad]."""
    settle_timeout_s: float = 1.0
    """Extra time allowed after the last command for the joints to arrive [s]."""
    gripper_settle_s: float = 0.5
    """Time allowed for the gripper to open or close [s]."""
    ik_restarts: int = 8
    """IK seeds (the current configuration plus random restarts)."""
    ik_seed: int = 0
    """Seed of the IK restarts (deterministic)."""

    def __post_init__(self) -> None:
        for name in (
            "control_period_s",
            "max_joint_speed_rps",
            "joint_tolerance_rad",
            "settle_timeout_s",
            "gripper_settle_s",
        ):
            _positive(f"ArmControllerConfig.{name}", getattr(self, name))
        if self.ik_restarts < 1:
            raise AnchorValueError(
                f"ArmControllerConfig.ik_restarts must be >= 1, got {self.ik_restarts}"
            )


class ArxArmController(ArmController):
    """The ARX X5 and its gripper over an :class:`ArmTransport`, with pinocchio IK."""

    def __init__(
        self,
        transport: ArmTransport,
        kinematics: ArmModel,
        clock: Clock,
        config: ArmControllerConfig | None = None,
    ) -> None:
        """Wrap ``transport``; IK and collision checks come from ``kinematics``."""
        self.transport = transport
        self.kinematics = kinematics
        self.clock = clock
        self.config = config or ArmControllerConfig()
        self._closed = False
        self._halt = threading.Event()

    def joint_positions(self) -> FloatArray:
        """The measured joint angles ``(nq,)`` [rad]."""
        try:
            return np.array(self.transport.joint_state().q)
        except Exception as exc:
            raise AnchorAdapterError(f"ARX transport failed to report joints: {exc}") from exc

    def tcp_pose(self) -> Pose3:
        """T_armbase_ee from the measured joints."""
        return self.kinematics.fk(self.joint_positions())

    def move_to(self, T_armbase_ee: Pose3, *, timeout_s: float = 10.0) -> MotionResult:
        """IK then a joint-space motion; ``UNREACHABLE`` (nothing moves) without a solution."""
        if not isinstance(T_armbase_ee, Pose3):
            raise AnchorTypeError(f"move_to expects a Pose3, got {type(T_armbase_ee).__name__}")
        _positive("timeout_s", timeout_s)
        self._halt.clear()
        try:
            q0 = np.array(self.transport.joint_state().q)
        except Exception as exc:
            return MotionResult(MotionStatus.ERROR, f"arm transport error: {exc}")
        # the current configuration first (continuity, cheap), then random restarts
        result = self.kinematics.ik(T_armbase_ee, q0=q0, rng=self.config.ik_seed, restarts=1)
        if not result.success and self.config.ik_restarts > 1:
            result = self.kinematics.ik(
                T_armbase_ee, q0=q0, rng=self.config.ik_seed, restarts=self.config.ik_restarts
            )
        if not result.success:
            return MotionResult(
                MotionStatus.UNREACHABLE,
                f"no collision-free IK solution ({result.status.value}, position error "
                f"{result.position_error_m:.3f} m, rotation error {result.rotation_error_rad:.3f} rad)",
            )
        return self._move_joints(q0, result.q, timeout_s)

    def home(self, *, timeout_s: float = 10.0) -> MotionResult:
        """Move to the stowed configuration ``kinematics.home_q``."""
        _positive("timeout_s", timeout_s)
        self._halt.clear()
        try:
            q0 = np.array(self.transport.joint_state().q)
        except Exception as exc:
            return MotionResult(MotionStatus.ERROR, f"arm transport error: {exc}")
        return self._move_joints(q0, np.array(self.kinematics.home_q), timeout_s)

    def _move_joints(self, q0: FloatArray, q1: FloatArray, timeout_s: float) -> MotionResult:
        cfg = self.config
        t0 = self.clock.now()
        p0 = self.kinematics.fk(q0).translation
        span = float(np.max(np.abs(q1 - q0)))
        n = max(1, math.ceil(span / (cfg.max_joint_speed_rps * cfg.control_period_s)))
        try:
            for i in range(1, n + 1):
                if self._halt.is_set():
                    return self._halted(t0)
                self.transport.command_joints(q0 + (q1 - q0) * (i / n))
                self.clock.sleep(cfg.control_period_s)
                js = self.transport.joint_state()
                if js.fault:
                    self.transport.command_joints(np.array(js.q))
                    status = (
                        MotionStatus.COLLISION if "collision" in js.fault else MotionStatus.ERROR
                    )
                    return MotionResult(status, f"arm fault: {js.fault}", self.clock.now() - t0)
                if self.clock.now() - t0 > timeout_s:
                    self.transport.command_joints(np.array(js.q))
                    return MotionResult(
                        MotionStatus.TIMEOUT,
                        f"arm motion exceeded {timeout_s} s",
                        self.clock.now() - t0,
                    )
            deadline = self.clock.now() + cfg.settle_timeout_s
            while True:
                js = self.transport.joint_state()
                if float(np.max(np.abs(js.q - q1))) <= cfg.joint_tolerance_rad:
                    p1 = self.kinematics.fk(js.q).translation
                    return MotionResult(
                        MotionStatus.SUCCEEDED,
                        "",
                        self.clock.now() - t0,
                        float(np.linalg.norm(p1 - p0)),
                    )
                if self._halt.is_set():
                    return self._halted(t0)
                if js.fault or self.clock.now() > deadline:
                    status = (
                        MotionStatus.COLLISION if "collision" in js.fault else MotionStatus.TIMEOUT
                    )
                    return MotionResult(
                        status,
                        js.fault or "joints did not settle on the target",
                        self.clock.now() - t0,
                    )
                self.clock.sleep(cfg.control_period_s)
        except Exception as exc:
            return MotionResult(
                MotionStatus.ERROR, f"arm transport error: {exc}", self.clock.now() - t0
            )

    def _halted(self, t0: float) -> MotionResult:
        return MotionResult(MotionStatus.ABORTED, "stopped by stop()", self.clock.now() - t0)

    def stop(self) -> None:
        """Hold the measured joints (command them as the target).

        A running motion returns ``ABORTED`` at its next control step.
        """
        self._halt.set()
        try:
            q = np.array(self.transport.joint_state().q)
            self.transport.command_joints(q)
        except Exception as exc:
            raise AnchorAdapterError(f"ARX transport failed to stop the arm: {exc}") from exc

    def _reading(self) -> GripperReading:
        try:
            g = self.transport.gripper_state()
        except Exception as exc:
            raise AnchorAdapterError(f"ARX transport failed to report the gripper: {exc}") from exc
        return GripperReading(float(g.width_m), float(g.current_a), self._closed)

    def _gripper_to(self, width_m: float) -> GripperReading:
        try:
            self.transport.command_gripper(width_m)
        except Exception as exc:
            raise AnchorAdapterError(f"ARX transport failed to command the gripper: {exc}") from exc
        self.clock.sleep(self.config.gripper_settle_s)
        return self._reading()

    def open_gripper(self, width_m: float | None = None) -> GripperReading:
        """Open to ``width_m`` [m] (the full stroke when ``None``)."""
        stroke = 0.088
        w = stroke if width_m is None else float(width_m)
        if not (math.isfinite(w) and 0.0 <= w <= stroke + 1e-9):
            raise AnchorValueError(f"gripper width must be in [0, {stroke}] m, got {width_m!r}")
        self._closed = False
        return self._gripper_to(w)

    def close_gripper(self) -> GripperReading:
        """Close; the reading's width and current tell whether something is held."""
        self._closed = True
        return self._gripper_to(0.0)

    def gripper(self) -> GripperReading:
        """The current gripper state."""
        return self._reading()


@dataclass(frozen=True, slots=True, eq=False)
class Mask2D:
    """One instance mask from an open-vocabulary segmenter."""

    label: str
    """The query phrase it answers."""
    confidence: float
    """Detector confidence in [0, 1]."""
    mask: NDArray[np.bool_]
    """Pixel mask ``(H, W)`` registered to the depth image."""
    mask_id: int = -1
    """Instance id within the frame."""


class SegmentingDetector(abc.ABC):
    """Open-vocabulary detection + segmentation on one RGB-D frame (e.g. Grounding DINO + SAM)."""

    @abc.abstractmethod
    def detect(self, frame: RGBDFrame, queries: Sequence[str]) -> list[Mask2D]:
        """Masks answering ``queries`` in ``frame`` (empty when nothing matches)."""


@dataclass(frozen=True)
class PerceptionConfig:
    """Back-projection and region-of-interest settings of :class:`WristPerception`."""

    camera_frame: str = "camera"
    """URDF frame of the depth optical frame (+z optical axis)."""
    cloud_min_range_m: float = 0.28
    """Depth below this is not used for the cloud or detections (D435i min-Z) [m]."""
    cloud_stride: int = 1
    """Keep every n-th valid pixel in ``cloud_world`` (detections use every pixel)."""
    cloud_voxel_m: float = 0.03
    """Voxel size of the ``cloud_world`` downsampling [m] (0: keep every point)."""
    min_mask_points: int = 3
    """Detections with fewer valid depth points are dropped."""
    roi_lo_ee: tuple[float, float, float] = (-0.05, -0.055, -0.045)
    """Lower corner of the gripper ROI box in the TCP frame [m] (+x approach, +y closing)."""
    roi_hi_ee: tuple[float, float, float] = (0.045, 0.055, 0.045)
    """Upper corner of the gripper ROI box in the TCP frame [m]."""

    def __post_init__(self) -> None:
        if self.cloud_stride < 1 or self.min_mask_points < 1:
            raise AnchorValueError("PerceptionConfig.cloud_stride and min_mask_points must be >= 1")
        if not (math.isfinite(self.cloud_voxel_m) and self.cloud_voxel_m >= 0.0):
            raise AnchorValueError(
                f"PerceptionConfig.cloud_voxel_m must be >= 0, got {self.cloud_voxel_m}"
            )


@dataclass
class _FrameCache:
    rays_cam: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    key: tuple[int, int, float, float, float, float] = (0, 0, 0.0, 0.0, 0.0, 0.0)


class WristPerception(Perception):
    """Wrist D435i + open-vocabulary segmenter + body lidar, everything in the world frame."""

    def __init__(
        self,
        camera: CameraTransport,
        detector: SegmentingDetector,
        base: BaseTransport,
        arm: ArmTransport,
        kinematics: ArmModel,
        model: RobotModel,
        *,
        lidar: LidarTransport | None = None,
        lidar_in_base: Pose3 | None = None,
        ground_lidar: tuple[LidarTransport, Pose3] | None = None,
        config: PerceptionConfig | None = None,
    ) -> None:
        """Combine the camera, the segmenter, the base odometry and the arm state.

        ``ground_lidar`` is a downward-looking lidar and its mount in the base frame (the Go2's
        head L1): its sweep becomes ``Observation.ground_scan_world``.
        """
        self.camera = camera
        self.detector = detector
        self.base = base
        self.arm = arm
        self.kinematics = kinematics
        self.model = model
        self.lidar = lidar
        self.lidar_in_base = lidar_in_base or Pose3.identity()
        self.ground_lidar = ground_lidar
        self.config = config or PerceptionConfig()
        self._cache = _FrameCache()

    def camera_pose(self) -> tuple[Pose3, Pose3, Pose3]:
        """(T_world_camera, T_world_ee, T_world_base) from the base pose and the joint state."""
        s = self.base.state()
        T_world_base = Pose2(s.x, s.y, s.yaw).to_pose3()
        q = self.arm.joint_state().q
        frames = self.kinematics.frame_placements(
            q, [self.config.camera_frame, self.kinematics.ee_frame]
        )
        T_world_arm = T_world_base @ self.model.T_base_armbase
        return (
            T_world_arm @ frames[self.config.camera_frame],
            T_world_arm @ frames[self.kinematics.ee_frame],
            T_world_base,
        )

    def observe(self, queries: Sequence[str]) -> Observation:
        """Capture, segment the phrases in ``queries`` and back-project to the world frame."""
        if isinstance(queries, str) or not all(isinstance(q, str) and q.strip() for q in queries):
            raise AnchorValueError(
                f"queries must be a sequence of non-empty phrases, got {queries!r}"
            )
        try:
            frame = self.camera.frame()
            intr = self.camera.intrinsics()
            T_wc, T_we, T_wb = self.camera_pose()
            masks = self.detector.detect(frame, list(queries))
            scan = self.lidar.scan() if self.lidar is not None else None
            ground = self.ground_lidar[0].scan() if self.ground_lidar is not None else None
        except AnchorValueError:
            raise
        except Exception as exc:
            raise AnchorAdapterError(f"wrist perception failed: {exc}") from exc
        key = (intr.width, intr.height, intr.fx, intr.fy, intr.cx, intr.cy)
        if self._cache.key != key:
            self._cache = _FrameCache(intr.ray_directions(), key)
        depth_all = frame.depth_m.reshape(-1)
        if depth_all.shape[0] != intr.width * intr.height:
            raise AnchorAdapterError(
                f"depth image has {depth_all.shape[0]} pixels, intrinsics say "
                f"{intr.width}x{intr.height}"
            )
        # back-project only the valid pixels
        pix = np.flatnonzero(depth_all > 0.0)
        depth = depth_all[pix]
        # np.take / np.compress: the rows [pix] / [mask] selects, without fancy indexing's cost
        pts_world = T_wc.apply(np.take(self._cache.rays_cam, pix, axis=0) * depth[:, None])
        valid = (depth >= self.config.cloud_min_range_m) & (depth <= intr.max_range_m)
        detections = []
        for m in masks:
            if m.mask.size != depth_all.shape[0]:
                raise AnchorAdapterError(
                    f"mask {m.label!r} has {m.mask.size} pixels, the depth image {depth_all.shape[0]}"
                )
            sel = m.mask.reshape(-1)[pix] & valid
            if int(np.count_nonzero(sel)) < self.config.min_mask_points:
                continue
            detections.append(
                Detection(
                    m.label,
                    float(np.clip(m.confidence, 0.0, 1.0)),
                    np.compress(sel, pts_world, axis=0),
                    m.mask_id,
                )
            )
        idx = np.flatnonzero(valid)[:: self.config.cloud_stride]
        cloud = np.take(pts_world, idx, axis=0)
        if self.config.cloud_voxel_m > 0.0 and cloud.shape[0]:
            cloud = voxel_downsample(cloud, self.config.cloud_voxel_m)
        near = pts_world
        local = T_we.inverse().apply(near) if near.shape[0] else near
        lo, hi = np.array(self.config.roi_lo_ee), np.array(self.config.roi_hi_ee)
        roi = np.compress(points_in_box(local, lo, hi), near, axis=0) if near.shape[0] else near
        if scan is not None:
            T_wl = T_wb @ self.lidar_in_base
            scan_world = (
                T_wl.apply(scan.points_sensor) if scan.points_sensor.shape[0] else np.zeros((0, 3))
            )
            origin = T_wl.translation
        else:
            scan_world, origin = np.zeros((0, 3)), T_wb.translation
        ground_world, ground_origin = np.zeros((0, 3)), T_wb.translation
        if ground is not None and self.ground_lidar is not None:
            T_wg = T_wb @ self.ground_lidar[1]
            if ground.points_sensor.shape[0]:
                ground_world = T_wg.apply(ground.points_sensor)
            ground_origin = T_wg.translation
        return Observation(
            timestamp=float(frame.timestamp),
            camera_pose=T_wc,
            base_pose=T_wb.to_pose2(),
            detections=tuple(detections),
            cloud_world=cloud,
            wrist_roi_points=roi,
            scan_world=scan_world,
            scan_origin_world=origin,
            ground_scan_world=ground_world,
            ground_scan_origin_world=ground_origin,
        )
