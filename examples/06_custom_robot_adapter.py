"""Example 06: adapters for your own robot, checked by anchor's conformance suite.

"Rover" is an imaginary wheeled robot with a 0.6 m arm and a parallel gripper; its vendor SDK is
played here by the small in-memory :class:`RoverSDK`. The four adapters translate between that
SDK and :mod:`anchor.interfaces`:

* :class:`RoverBase` (``BaseController``): ``pose()`` as ``Pose2`` in the world (map) frame,
  ``navigate_to`` returning a :class:`~anchor.types.MotionResult` status, never raising for an
  expected failure;
* :class:`RoverArm` (``ArmController``): TCP poses in the arm-base frame, ``UNREACHABLE`` for poses
  out of reach, gripper readings with width [m] and motor current [A];
* :class:`RoverPerception` (``Perception``): detections only for the queried phrases, world-frame
  points [m], monotonic timestamps [s];
* :class:`RoverGrasps` (``GraspProposer``): top-down grasps in the AnyGrasp layout (rotation
  columns: approach, closing, binormal).

:func:`make_robot` bundles them into an :class:`~anchor.interfaces.Robot`;
:func:`anchor.testing.run_conformance` checks every contract. The same checks run under pytest::

    ANCHOR_CONFORMANCE_FACTORY=my_module:make_robot pytest --pyargs anchor.testing.conformance

Run it with ``python examples/06_custom_robot_adapter.py``.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from anchor.geometry import FloatArray, Pose2, Pose3
from anchor.interfaces import ArmController, BaseController, GraspProposer, Perception, Robot
from anchor.testing import ConformanceReport, run_conformance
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

ARM_REACH_M = 0.6
"""Rover's arm reaches TCP poses up to this far from the arm base [m]."""
GRIPPER_STROKE_M = 0.08
"""Full gripper opening [m]."""
BASE_SPEED_MPS = 0.5
"""Rover's cruise speed [m/s]."""

URDF = """<?xml version="1.0"?>
<robot name="rover">
  <link name="base"/>
  <link name="arm_base"/>
  <link name="ee"/>
  <joint name="mount" type="fixed"><parent link="base"/><child link="arm_base"/>
    <origin xyz="0.2 0 0.4"/></joint>
  <joint name="reach" type="prismatic"><parent link="arm_base"/><child link="ee"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="0.6" effort="10" velocity="0.5"/></joint>
</robot>
"""
"""A minimal URDF of Rover (the arm frames the model names must exist)."""


@dataclass
class RoverSDK:
    """Stand-in for the vendor SDK: the robot's true state and a few scene objects."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    clock_s: float = 0.0
    gripper_width_m: float = GRIPPER_STROKE_M
    gripper_closed: bool = False
    objects: dict[str, FloatArray] = field(
        default_factory=lambda: {
            "orange": np.array([1.5, 0.2, 0.45]),
            "bowl": np.array([2.0, -0.5, 0.40]),
        }
    )

    def drive(self, x: float, y: float, yaw: float) -> float:
        """Drive to (x, y, yaw); returns the time taken [s]."""
        duration = math.hypot(x - self.x, y - self.y) / BASE_SPEED_MPS
        self.x, self.y, self.yaw = x, y, yaw
        self.clock_s += duration
        return duration


class RoverBase(BaseController):
    """The wheeled base. World frame = Rover's map frame; units m, rad, s."""

    def __init__(self, sdk: RoverSDK) -> None:
        self.sdk = sdk

    def pose(self) -> Pose2:
        """T_world_base from the SDK's odometry."""
        return Pose2(self.sdk.x, self.sdk.y, self.sdk.yaw)

    def navigate_to(
        self, goal: Pose2, *, via: Sequence[Pose2] = (), timeout_s: float = 60.0
    ) -> MotionResult:
        """Drive through ``via`` to ``goal``; ``TIMEOUT`` if that would take longer than allowed."""
        start = self.pose()
        distance = 0.0
        previous = start
        for waypoint in (*via, goal):
            distance += previous.distance_to(waypoint)
            previous = waypoint
        if distance / BASE_SPEED_MPS > timeout_s:
            return MotionResult(MotionStatus.TIMEOUT, "goal too far for the timeout")
        for waypoint in (*via, goal):
            self.sdk.drive(waypoint.x, waypoint.y, waypoint.theta)
        return MotionResult(
            MotionStatus.SUCCEEDED, duration_s=distance / BASE_SPEED_MPS, distance_m=distance
        )

    def stop(self) -> None:
        """Rover stops between SDK calls; nothing to do."""


class RoverArm(ArmController):
    """The arm and gripper. TCP poses are in the arm-base frame; +x of the TCP is the approach."""

    def __init__(self, sdk: RoverSDK) -> None:
        self.sdk = sdk
        self.T_armbase_ee = Pose3.from_translation([0.3, 0.0, 0.0])

    def move_to(self, T_armbase_ee: Pose3, *, timeout_s: float = 10.0) -> MotionResult:
        """Move the TCP; ``UNREACHABLE`` (and no motion) beyond the arm's reach."""
        reach = float(np.linalg.norm(T_armbase_ee.translation))
        if reach > ARM_REACH_M:
            return MotionResult(
                MotionStatus.UNREACHABLE, f"{reach:.2f} m is beyond {ARM_REACH_M} m"
            )
        step = float(np.linalg.norm(T_armbase_ee.translation - self.T_armbase_ee.translation))
        self.T_armbase_ee = T_armbase_ee
        return MotionResult(MotionStatus.SUCCEEDED, duration_s=step / 0.3, distance_m=step)

    def home(self, *, timeout_s: float = 10.0) -> MotionResult:
        """Stow the arm 0.3 m in front of its base."""
        return self.move_to(Pose3.from_translation([0.3, 0.0, 0.0]), timeout_s=timeout_s)

    def open_gripper(self, width_m: float | None = None) -> GripperReading:
        """Open to ``width_m`` [m] (full stroke by default)."""
        width = GRIPPER_STROKE_M if width_m is None else min(max(width_m, 0.0), GRIPPER_STROKE_M)
        self.sdk.gripper_width_m, self.sdk.gripper_closed = width, False
        return self.gripper()

    def close_gripper(self) -> GripperReading:
        """Close; with nothing between the fingers the width goes to 0 and the current stays low."""
        self.sdk.gripper_width_m, self.sdk.gripper_closed = 0.0, True
        return self.gripper()

    def gripper(self) -> GripperReading:
        """Width [m] and motor current [A] as the SDK reports them."""
        current = 0.05 if not self.sdk.gripper_closed else 0.15
        return GripperReading(self.sdk.gripper_width_m, current, self.sdk.gripper_closed)


class RoverPerception(Perception):
    """An ideal open-vocabulary detector over the SDK's objects (world-frame points, m)."""

    def __init__(self, sdk: RoverSDK, seed: int = 0) -> None:
        self.sdk = sdk
        self.rng = np.random.default_rng(seed)

    def observe(self, queries: Sequence[str]) -> Observation:
        """Detect each queried phrase that names a known object; advance the clock by 0.1 s."""
        self.sdk.clock_s += 0.1
        base = Pose2(self.sdk.x, self.sdk.y, self.sdk.yaw)
        detections = tuple(
            Detection(
                label=phrase,
                confidence=0.9,
                points_world=self.sdk.objects[phrase] + self.rng.normal(0.0, 0.01, (60, 3)),
            )
            for phrase in queries
            if phrase in self.sdk.objects
        )
        cloud = np.vstack([d.points_world for d in detections]) if detections else np.zeros((0, 3))
        return Observation(
            timestamp=self.sdk.clock_s,
            camera_pose=base.to_pose3(1.0),
            detections=detections,
            cloud_world=cloud,
        )


class RoverGrasps(GraspProposer):
    """One top-down grasp at the cloud's centroid, sized to its width along y."""

    def propose(
        self, points_world: FloatArray, colors: FloatArray | None = None
    ) -> GraspCandidates:
        """Empty for an empty cloud; otherwise one candidate (world frame)."""
        points = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        if len(points) == 0:
            return GraspCandidates.empty()
        width = float(np.ptp(points[:, 1])) + 0.01
        if width > GRIPPER_STROKE_M:
            return GraspCandidates.empty()
        # columns: approach (down), closing (along y), binormal = approach x closing
        rotation = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
        return GraspCandidates(
            scores=np.array([0.8]),
            widths=np.array([width]),
            heights=np.array([0.02]),
            depths=np.array([0.02]),
            rotations=rotation[None],
            translations=points.mean(axis=0)[None],
        )


def make_robot(sdk: RoverSDK | None = None, workdir: Path | None = None) -> Robot:
    """The Rover as anchor sees it (usable as ``ANCHOR_CONFORMANCE_FACTORY``)."""
    sdk = sdk or RoverSDK()
    folder = workdir or Path(tempfile.mkdtemp(prefix="rover-"))
    urdf = folder / "rover.urdf"
    urdf.write_text(URDF, encoding="utf-8")
    model = RobotModel(
        name="rover",
        urdf_path=urdf,
        arm_base_frame="arm_base",
        ee_frame="ee",
        T_base_armbase=Pose3.from_translation([0.2, 0.0, 0.4]),
        footprint_radius_m=0.35,
        camera=CameraSpec(math.radians(87), math.radians(58), 0.2, 3.0),
        gripper_max_width_m=GRIPPER_STROKE_M,
    )
    return Robot(RoverBase(sdk), RoverArm(sdk), RoverPerception(sdk), RoverGrasps(), model)


def main(fast: bool = False) -> ConformanceReport:
    """Build Rover's adapters and run the conformance suite; returns the report.

    Args:
        fast: Accepted for the test suite; the checks take well under a second.
    """
    with tempfile.TemporaryDirectory(prefix="rover-") as folder:
        report = run_conformance(make_robot(workdir=Path(folder)), queries=("orange", "bowl"))
    print(report.summary())
    print("conformance:", "PASSED" if report.passed else f"FAILED {len(report.failures)} check(s)")
    return report


if __name__ == "__main__":
    main()
