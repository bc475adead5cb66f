"""The abstract interfaces a user implements for their robot.

Each is a small ABC. Frames: ``world`` = map frame (z up), ``base`` = floor-level chassis frame
(x forward), ``arm_base`` = the arm's mount frame, ``ee`` = the TCP with +x the approach axis.
Units: metres, radians, amperes, seconds. Expected failures (unreachable goal, timeout, collision)
are reported through :class:`~anchor.types.MotionResult`, never by raising; an exception escaping
an adapter is wrapped by anchor into :class:`~anchor.errors.AnchorAdapterError`.
"""

from __future__ import annotations

import abc
from collections.abc import Sequence
from dataclasses import dataclass

from anchor.geometry import FloatArray, Pose2, Pose3
from anchor.types import GraspCandidates, GripperReading, MotionResult, Observation, RobotModel

__all__ = [
    "ArmController",
    "BaseController",
    "GraspProposer",
    "LanguageModel",
    "Perception",
    "Robot",
]


class BaseController(abc.ABC):
    """The mobile base: where it is, and moving it on the floor."""

    @abc.abstractmethod
    def pose(self) -> Pose2:
        """Current chassis pose T_world_base as (x [m], y [m], theta [rad])."""

    @abc.abstractmethod
    def navigate_to(
        self, goal: Pose2, *, via: Sequence[Pose2] = (), timeout_s: float = 60.0
    ) -> MotionResult:
        """Drive to ``goal`` (world frame), passing the waypoints ``via`` in order.

        Args:
            goal: Final chassis pose in the world frame.
            via: Optional collision-free waypoints (e.g. from an occupancy-grid path).
            timeout_s: Give up after this long [s] and return ``MotionStatus.TIMEOUT``.

        Returns:
            The outcome; ``COLLISION`` if the base was stopped by contact.
        """

    @abc.abstractmethod
    def stop(self) -> None:
        """Stop the base immediately (zero velocity); end a running ``navigate_to``.

        anchor calls it from another thread when ``navigate_to`` misses its host timeout, while
        that call may still be running: it must return promptly and make the call end
        (``MotionStatus.ABORTED``).
        """


class ArmController(abc.ABC):
    """The arm and its parallel gripper."""

    @abc.abstractmethod
    def move_to(self, T_armbase_ee: Pose3, *, timeout_s: float = 10.0) -> MotionResult:
        """Move the TCP to ``T_armbase_ee`` (pose of the TCP in the arm-base frame).

        Returns:
            ``UNREACHABLE`` when no collision-free IK solution exists (nothing moves),
            ``COLLISION`` or ``TIMEOUT`` when the motion stops short.
        """

    @abc.abstractmethod
    def home(self, *, timeout_s: float = 10.0) -> MotionResult:
        """Move to the stowed home configuration."""

    @abc.abstractmethod
    def open_gripper(self, width_m: float | None = None) -> GripperReading:
        """Open the gripper to ``width_m`` [m] (full stroke when ``None``); returns the new state."""

    @abc.abstractmethod
    def close_gripper(self) -> GripperReading:
        """Close the gripper; the reading's width and current tell whether it holds something."""

    @abc.abstractmethod
    def gripper(self) -> GripperReading:
        """The gripper's current state, without commanding it."""

    def stop(self) -> None:
        """Halt the arm where it is now (hold the measured joints); end a running ``move_to``.

        anchor calls it from another thread when a motion misses its host timeout, while the
        motion call may still be running: it must return promptly and make that call end
        (``MotionStatus.ABORTED``). The default does nothing, so adapters written before it
        existed keep working; an adapter whose motions can outlive the host timeout should
        override it (the guard's timeout message says when it was left at the default).
        """
        return None


class Perception(abc.ABC):
    """RGB-D capture with open-vocabulary detection and segmentation behind one call."""

    @abc.abstractmethod
    def observe(self, queries: Sequence[str]) -> Observation:
        """Capture a frame and detect every phrase in ``queries``.

        Args:
            queries: Open-vocabulary phrases (``"orange"``, ``"red mug"``); detections carry the
                phrase they answer as their ``label``.

        Returns:
            The observation: camera pose, detections with world-frame points, the depth cloud,
            wrist-ROI points and range scan, all in the world frame.
        """


class GraspProposer(abc.ABC):
    """6-DoF grasp proposals on a segmented cloud (AnyGrasp-compatible output)."""

    @abc.abstractmethod
    def propose(
        self, points_world: FloatArray, colors: FloatArray | None = None
    ) -> GraspCandidates:
        """Propose grasps on ``points_world`` ``(N, 3)`` [m] (optional ``colors`` ``(N, 3)`` in [0, 1]).

        Returns:
            Candidates in the world frame; empty when none is found (not an exception).
        """


class LanguageModel(abc.ABC):
    """A text-completion model used to write ``problem.pddl`` from an instruction."""

    @abc.abstractmethod
    def complete(self, prompt: str) -> str:
        """Return the model's reply to ``prompt`` (untrusted text: anchor parses it strictly)."""


@dataclass(frozen=True)
class Robot:
    """A robot as anchor sees it: the adapters plus the static model."""

    base: BaseController
    """The mobile base."""
    arm: ArmController
    """The arm and gripper."""
    perception: Perception
    """RGB-D perception with open-vocabulary detection."""
    grasps: GraspProposer
    """The grasp proposer."""
    model: RobotModel
    """Static facts: URDF, frames, mount, footprint, camera, shell."""
