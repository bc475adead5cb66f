"""Timeout and exception guards around user adapters.

Every call anchor makes into a user's adapter runs through :func:`call_with_timeout`: in a daemon
worker thread, waited on for at most ``timeout_s``. An exception escaping the adapter becomes an
:class:`~anchor.errors.AnchorAdapterError` (the original is chained), a call that does not return in
time an :class:`~anchor.errors.AnchorTimeoutError`; the caller (a primitive) turns both into typed
:class:`~anchor.recovery.Failure` values, so an adapter can never crash or hang the loop. A hung
worker thread is abandoned (Python cannot kill threads); it is a daemon, so it never keeps the
interpreter alive. :class:`GuardedRobot` applies the guard to every method of a
:class:`~anchor.interfaces.Robot`.

Adapters that cannot block — an in-process simulator, whose calls step simulated time and return
— can be declared with :func:`mark_inline`: :class:`GuardedRobot` then calls them in the calling
thread with no wall-clock limit (their exceptions are still wrapped and their return types still
checked). That saves a thread per call and keeps machine load from ever turning a simulated call
into a timeout.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from anchor.errors import AnchorAdapterError, AnchorError, AnchorTimeoutError, AnchorValueError
from anchor.geometry import FloatArray, Pose2, Pose3
from anchor.interfaces import Robot
from anchor.types import GraspCandidates, GripperReading, MotionResult, Observation, RobotModel

__all__ = [
    "INLINE_ATTRIBUTE",
    "AdapterTimeouts",
    "GuardedRobot",
    "call_with_timeout",
    "mark_inline",
]

T = TypeVar("T")


def call_with_timeout(
    fn: Callable[..., T], *args: Any, limit_s: float, name: str = "", **kwargs: Any
) -> T:
    """Run ``fn(*args, **kwargs)`` with a timeout, wrapping whatever it raises.

    Args:
        fn: The adapter method.
        *args: Positional arguments for ``fn``.
        limit_s: Longest wait [s]; ``inf`` waits forever (no worker thread is used).
        name: Label for messages, e.g. ``"base.navigate_to"``.
        **kwargs: Keyword arguments for ``fn`` (may include the adapter's own ``timeout_s``).

    Returns:
        What ``fn`` returned.

    Raises:
        AnchorTimeoutError: ``fn`` did not return within ``timeout_s``.
        AnchorAdapterError: ``fn`` raised a non-anchor exception (chained as ``__cause__``).
        AnchorError: ``fn`` raised an anchor error; it is re-raised unchanged.
    """
    label = name or getattr(fn, "__qualname__", repr(fn))
    if not (limit_s > 0.0):
        raise AnchorValueError(f"{label}: limit_s must be > 0, got {limit_s}")
    if math.isinf(limit_s):
        try:
            return fn(*args, **kwargs)
        except AnchorError:
            raise
        except Exception as exc:
            raise AnchorAdapterError(f"{label} raised {type(exc).__name__}: {exc}") from exc
    box: dict[str, Any] = {}
    done = threading.Event()

    def work() -> None:
        try:
            box["value"] = fn(*args, **kwargs)
        except BaseException as exc:
            box["error"] = exc
        finally:
            done.set()

    worker = threading.Thread(target=work, name=f"anchor-guard:{label}", daemon=True)
    worker.start()
    if not done.wait(limit_s):
        raise AnchorTimeoutError(f"{label} did not return within {limit_s:g} s")
    if "error" in box:
        err: BaseException = box["error"]
        if isinstance(err, AnchorError):
            raise err
        raise AnchorAdapterError(f"{label} raised {type(err).__name__}: {err}") from err
    value: T = box["value"]
    return value


INLINE_ATTRIBUTE = "anchor_guard_inline"
"""Attribute that, set to ``True`` on an adapter object, makes :class:`GuardedRobot` call it inline."""


def mark_inline(*adapters: object) -> None:
    """Declare adapters whose calls cannot block, so guards call them inline (no worker thread).

    For in-process simulators only: a hardware adapter must keep its timeouts.

    Args:
        *adapters: Adapter objects (a base controller, an arm controller, a perception adapter,
            a grasp proposer).
    """
    for adapter in adapters:
        setattr(adapter, INLINE_ATTRIBUTE, True)


def _runs_inline(adapter: object) -> bool:
    return getattr(adapter, INLINE_ATTRIBUTE, False) is True


def _check_type(label: str, value: Any, expected: type) -> Any:
    if not isinstance(value, expected):
        raise AnchorAdapterError(
            f"{label} returned {type(value).__name__}, expected {expected.__name__} "
            "(see anchor.interfaces for the contract)"
        )
    return value


@dataclass(frozen=True, slots=True)
class AdapterTimeouts:
    """Host-side timeouts of the guarded adapter calls [s] (beyond the motion's own timeout)."""

    query_s: float = 5.0
    """``pose()``, ``gripper()``, ``stop()`` and gripper commands."""
    observe_s: float = 10.0
    """``Perception.observe``."""
    propose_s: float = 20.0
    """``GraspProposer.propose``."""
    motion_grace_s: float = 5.0
    """Added to a motion's ``timeout_s`` before the host gives up on the controller."""

    def __post_init__(self) -> None:
        for name in ("query_s", "observe_s", "propose_s", "motion_grace_s"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value > 0):
                raise AnchorValueError(f"AdapterTimeouts.{name} must be > 0, got {value!r}")


class GuardedRobot:
    """A :class:`~anchor.interfaces.Robot` whose adapter calls are timed out and type-checked.

    Methods raise :class:`~anchor.errors.AnchorAdapterError` or
    :class:`~anchor.errors.AnchorTimeoutError` only; results are checked against the interface's
    return types.
    """

    def __init__(self, robot: Robot, timeouts: AdapterTimeouts | None = None) -> None:
        if not isinstance(robot, Robot):
            raise AnchorValueError(
                f"expected an anchor.interfaces.Robot, got {type(robot).__name__}"
            )
        self.robot = robot
        self.timeouts = AdapterTimeouts() if timeouts is None else timeouts
        self._inline = {
            "base": _runs_inline(robot.base),
            "arm": _runs_inline(robot.arm),
            "perception": _runs_inline(robot.perception),
            "grasps": _runs_inline(robot.grasps),
        }

    @property
    def model(self) -> RobotModel:
        """The robot's static model."""
        return self.robot.model

    def _call(self, label: str, fn: Callable[..., Any], limit_s: float, *a: Any, **k: Any) -> Any:
        if self._inline[label.partition(".")[0]]:
            limit_s = math.inf
        return call_with_timeout(fn, *a, limit_s=limit_s, name=label, **k)

    def pose(self) -> Pose2:
        """Guarded ``base.pose()``."""
        value = self._call("base.pose", self.robot.base.pose, self.timeouts.query_s)
        return _check_type("base.pose", value, Pose2)  # type: ignore[no-any-return]

    def navigate_to(
        self, goal: Pose2, *, via: Sequence[Pose2] = (), timeout_s: float = 60.0
    ) -> MotionResult:
        """Guarded ``base.navigate_to``."""
        value = self._call(
            "base.navigate_to",
            self.robot.base.navigate_to,
            timeout_s + self.timeouts.motion_grace_s,
            goal,
            via=tuple(via),
            timeout_s=timeout_s,
        )
        return _check_type("base.navigate_to", value, MotionResult)  # type: ignore[no-any-return]

    def stop(self) -> None:
        """Guarded ``base.stop()``."""
        self._call("base.stop", self.robot.base.stop, self.timeouts.query_s)

    def move_to(self, T_armbase_ee: Pose3, *, timeout_s: float = 10.0) -> MotionResult:
        """Guarded ``arm.move_to``."""
        value = self._call(
            "arm.move_to",
            self.robot.arm.move_to,
            timeout_s + self.timeouts.motion_grace_s,
            T_armbase_ee,
            timeout_s=timeout_s,
        )
        return _check_type("arm.move_to", value, MotionResult)  # type: ignore[no-any-return]

    def home(self, *, timeout_s: float = 10.0) -> MotionResult:
        """Guarded ``arm.home``."""
        value = self._call(
            "arm.home",
            self.robot.arm.home,
            timeout_s + self.timeouts.motion_grace_s,
            timeout_s=timeout_s,
        )
        return _check_type("arm.home", value, MotionResult)  # type: ignore[no-any-return]

    def open_gripper(self, width_m: float | None = None) -> GripperReading:
        """Guarded ``arm.open_gripper``."""
        value = self._call(
            "arm.open_gripper", self.robot.arm.open_gripper, self.timeouts.query_s, width_m
        )
        return _check_type("arm.open_gripper", value, GripperReading)  # type: ignore[no-any-return]

    def close_gripper(self) -> GripperReading:
        """Guarded ``arm.close_gripper``."""
        value = self._call("arm.close_gripper", self.robot.arm.close_gripper, self.timeouts.query_s)
        return _check_type("arm.close_gripper", value, GripperReading)  # type: ignore[no-any-return]

    def gripper(self) -> GripperReading:
        """Guarded ``arm.gripper``."""
        value = self._call("arm.gripper", self.robot.arm.gripper, self.timeouts.query_s)
        return _check_type("arm.gripper", value, GripperReading)  # type: ignore[no-any-return]

    def observe(self, queries: Sequence[str]) -> Observation:
        """Guarded ``perception.observe``."""
        value = self._call(
            "perception.observe",
            self.robot.perception.observe,
            self.timeouts.observe_s,
            tuple(queries),
        )
        return _check_type("perception.observe", value, Observation)  # type: ignore[no-any-return]

    def propose(
        self, points_world: FloatArray, colors: FloatArray | None = None
    ) -> GraspCandidates:
        """Guarded ``grasps.propose``."""
        value = self._call(
            "grasps.propose",
            self.robot.grasps.propose,
            self.timeouts.propose_s,
            points_world,
            colors,
        )
        return _check_type("grasps.propose", value, GraspCandidates)  # type: ignore[no-any-return]
