"""The small transport interfaces the Go2 / ARX X5 / D435i adapters are written over.

A transport is the thinnest layer above a vendor SDK (or the simulator): it sends one command and
reads one state, and knows nothing about goals, tolerances or timeouts. The adapters in
:mod:`anchor.robots.go2_arx.adapters` hold all of that logic once; the simulator
(:mod:`anchor.sim`) and the hardware transports (:mod:`anchor.robots.go2_arx.hardware`) implement
these ABCs.

Frames and units: the base state is the chassis pose in the world/odometry frame (z up) with body-
frame velocities (x forward); joint angles in rad, widths in m, currents in A, time in s. Depth
images are metres along the optical axis (+z of the camera frame, x right, y down), 0 = invalid.
"""

from __future__ import annotations

import abc
import math
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from anchor.errors import AnchorValueError
from anchor.geometry import FloatArray

__all__ = [
    "ArmTransport",
    "BaseState",
    "BaseTransport",
    "CameraIntrinsics",
    "CameraTransport",
    "Clock",
    "GripperState",
    "JointState",
    "LidarScan",
    "LidarTransport",
    "RGBDFrame",
    "WallClock",
]


class Clock(abc.ABC):
    """Time source of a control loop; the simulator's clock advances the simulated world."""

    @abc.abstractmethod
    def now(self) -> float:
        """Current time [s]."""

    @abc.abstractmethod
    def sleep(self, duration_s: float) -> None:
        """Wait ``duration_s`` [s] (in the simulator: step the world by that long)."""


class WallClock(Clock):
    """The host's monotonic clock (hardware)."""

    def now(self) -> float:
        """Monotonic time [s]."""
        return time.monotonic()

    def sleep(self, duration_s: float) -> None:
        """Sleep ``duration_s`` [s] (non-positive durations return at once)."""
        if duration_s > 0.0:
            time.sleep(duration_s)


@dataclass(frozen=True, slots=True)
class BaseState:
    """One odometry/state sample of the legged base."""

    x: float
    """Chassis x in the world (or odometry) frame [m]."""
    y: float
    """Chassis y in the world (or odometry) frame [m]."""
    yaw: float
    """Chassis heading [rad]."""
    vx: float = 0.0
    """Forward velocity in the body frame [m/s]."""
    vy: float = 0.0
    """Lateral (left) velocity in the body frame [m/s]."""
    wz: float = 0.0
    """Yaw rate [rad/s]."""
    timestamp: float = 0.0
    """Sample time [s]."""
    fault: str = ""
    """Non-empty when the base reports a fault (``"collision"``, an SDK error text)."""

    def __post_init__(self) -> None:
        values = (self.x, self.y, self.yaw, self.vx, self.vy, self.wz)
        if not all(math.isfinite(v) for v in values):
            raise AnchorValueError(f"BaseState needs finite values, got {values}")


@dataclass(frozen=True, slots=True, eq=False)
class JointState:
    """Joint positions and velocities of the arm."""

    q: FloatArray
    """Joint angles ``(n,)`` [rad]."""
    dq: FloatArray = field(default_factory=lambda: np.zeros(0))
    """Joint velocities ``(n,)`` [rad/s] (empty when unknown)."""
    timestamp: float = 0.0
    """Sample time [s]."""
    fault: str = ""
    """Non-empty when the arm reports a fault (``"collision"``, an SDK error text)."""

    def __post_init__(self) -> None:
        q = np.array(self.q, dtype=np.float64).reshape(-1)
        dq = np.array(self.dq, dtype=np.float64).reshape(-1)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))):
            raise AnchorValueError(f"JointState has non-finite entries: q={q}, dq={dq}")
        q.flags.writeable = False
        dq.flags.writeable = False
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "dq", dq)


@dataclass(frozen=True, slots=True)
class GripperState:
    """The parallel gripper's measured state."""

    width_m: float
    """Finger opening [m]."""
    current_a: float
    """Gripper motor current [A] (absolute value)."""
    timestamp: float = 0.0
    """Sample time [s]."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.width_m) and math.isfinite(self.current_a)):
            raise AnchorValueError(
                f"GripperState needs finite values, got {self.width_m}, {self.current_a}"
            )


@dataclass(frozen=True, slots=True)
class CameraIntrinsics:
    """Pinhole intrinsics of a depth image plus its valid range."""

    width: int
    """Image width [px]."""
    height: int
    """Image height [px]."""
    fx: float
    """Focal length along x [px]."""
    fy: float
    """Focal length along y [px]."""
    cx: float
    """Principal point x [px]."""
    cy: float
    """Principal point y [px]."""
    min_range_m: float
    """Closest valid depth [m]."""
    max_range_m: float
    """Farthest depth used [m]."""

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise AnchorValueError(f"image size must be positive, got {self.width}x{self.height}")
        vals = (self.fx, self.fy, self.cx, self.cy, self.min_range_m, self.max_range_m)
        if not all(math.isfinite(v) for v in vals) or self.fx <= 0 or self.fy <= 0:
            raise AnchorValueError(f"intrinsics must be finite with fx, fy > 0, got {vals}")
        if not 0.0 <= self.min_range_m < self.max_range_m:
            raise AnchorValueError(
                f"need 0 <= min_range_m < max_range_m, got {self.min_range_m}, {self.max_range_m}"
            )

    @classmethod
    def from_fov(
        cls,
        width: int,
        height: int,
        hfov_rad: float,
        vfov_rad: float,
        min_range_m: float,
        max_range_m: float,
    ) -> CameraIntrinsics:
        """Intrinsics of a ``width`` x ``height`` image with the given fields of view [rad]."""
        fx = 0.5 * width / math.tan(0.5 * hfov_rad)
        fy = 0.5 * height / math.tan(0.5 * vfov_rad)
        return cls(
            width, height, fx, fy, 0.5 * (width - 1), 0.5 * (height - 1), min_range_m, max_range_m
        )

    def ray_directions(self) -> FloatArray:
        """Unnormalised camera-frame rays ``(H*W, 3)`` with z = 1, row-major pixel order."""
        u = (np.arange(self.width, dtype=np.float64) - self.cx) / self.fx
        v = (np.arange(self.height, dtype=np.float64) - self.cy) / self.fy
        uu, vv = np.meshgrid(u, v)
        return np.stack([uu.ravel(), vv.ravel(), np.ones(uu.size)], axis=1)


@dataclass(frozen=True, slots=True, eq=False)
class RGBDFrame:
    """One depth frame (with optional colour) from the wrist camera."""

    depth_m: FloatArray
    """Depth along the optical axis ``(H, W)`` [m]; 0 where invalid."""
    timestamp: float
    """Capture time [s]."""
    frame_id: int = 0
    """Sequence number of the frame (increasing)."""
    rgb: NDArray[np.uint8] | None = None
    """Colour image ``(H, W, 3)`` registered to the depth image, or ``None``."""

    def __post_init__(self) -> None:
        depth = np.asarray(self.depth_m, dtype=np.float64)
        if depth.ndim != 2:
            raise AnchorValueError(f"RGBDFrame.depth_m must be (H, W), got {depth.shape}")
        if not np.all(np.isfinite(depth)):
            raise AnchorValueError("RGBDFrame.depth_m must be finite (use 0 for invalid pixels)")
        object.__setattr__(self, "depth_m", depth)

    @classmethod
    def _prechecked(cls, depth_m: FloatArray, timestamp: float, frame_id: int = 0) -> RGBDFrame:
        """The frame of a float64 ``(H, W)`` depth image its producer knows to be finite.

        For the simulator's renderer, which knows it from the values it wrote: the same frame
        without the per-pixel finiteness pass (transports of real sensors use the constructor).
        """
        if depth_m.ndim != 2 or depth_m.dtype != np.float64:
            return cls(depth_m, timestamp, frame_id)
        frame = object.__new__(cls)
        object.__setattr__(frame, "depth_m", depth_m)
        object.__setattr__(frame, "timestamp", timestamp)
        object.__setattr__(frame, "frame_id", frame_id)
        object.__setattr__(frame, "rgb", None)
        return frame


@dataclass(frozen=True, slots=True, eq=False)
class LidarScan:
    """One sweep of the 360-degree lidar."""

    points_sensor: FloatArray
    """Hits ``(N, 3)`` in the lidar frame [m]."""
    timestamp: float
    """Sweep time [s]."""


class BaseTransport(abc.ABC):
    """Velocity commands and state of a legged base (Unitree sport mode or the simulator)."""

    @abc.abstractmethod
    def send_velocity(self, vx: float, vy: float, wz: float) -> None:
        """Command body-frame velocities: forward [m/s], left [m/s], yaw rate [rad/s]."""

    @abc.abstractmethod
    def state(self) -> BaseState:
        """The latest state sample."""

    def stop(self) -> None:
        """Command zero velocity (override when the SDK has a dedicated stop call)."""
        self.send_velocity(0.0, 0.0, 0.0)


class ArmTransport(abc.ABC):
    """Joint commands, joint state and gripper I/O of the arm."""

    @abc.abstractmethod
    def joint_state(self) -> JointState:
        """The latest joint state."""

    @abc.abstractmethod
    def command_joints(self, q: FloatArray) -> None:
        """Command joint positions ``(n,)`` [rad] (the controller tracks them)."""

    @abc.abstractmethod
    def command_gripper(self, width_m: float) -> None:
        """Command the finger opening [m] (0 = close)."""

    @abc.abstractmethod
    def gripper_state(self) -> GripperState:
        """The latest gripper width and motor current."""


class CameraTransport(abc.ABC):
    """Depth (and colour) frames and the intrinsics of the wrist camera."""

    @abc.abstractmethod
    def intrinsics(self) -> CameraIntrinsics:
        """The depth stream's intrinsics."""

    @abc.abstractmethod
    def frame(self) -> RGBDFrame:
        """Capture (or return the latest) frame."""


class LidarTransport(abc.ABC):
    """Sweeps of the body-mounted 360-degree lidar."""

    @abc.abstractmethod
    def scan(self) -> LidarScan:
        """The latest sweep."""
