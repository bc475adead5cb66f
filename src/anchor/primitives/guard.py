"""Timeout, stop, retry and validation guards around user adapters.

Every call anchor makes into a user's adapter runs through :class:`GuardedRobot`:

* **Timeouts.** The call runs in a daemon worker thread, waited on for at most its host limit
  (:class:`AdapterTimeouts`). An exception escaping the adapter becomes an
  :class:`~anchor.errors.AnchorAdapterError` (the original is chained), a call that does not
  return in time an :class:`~anchor.errors.AnchorTimeoutError`; the caller (a primitive) turns
  both into typed :class:`~anchor.recovery.Failure` values, so an adapter can never crash or hang
  the loop. Python cannot kill threads: a hung worker is a daemon, so it never keeps the
  interpreter alive.
* **Stop on a motion timeout.** When ``navigate_to`` (base) or ``move_to``, ``home`` or a gripper
  command (arm) misses its limit, the guard commands ``stop()`` on that adapter at once, waits up
  to ``stop_grace_s`` for the motion call to return, and refuses every further motion command to
  that adapter (an :class:`~anchor.errors.AnchorAdapterError`, after waiting up to
  ``stop_grace_s`` again) until the old call has returned: two motions of one adapter never
  overlap. Reads (``pose``, ``gripper``, ``observe``) stay allowed.
* **Validation.** Results are checked against the interface's return types and their ranges:
  finite motion durations and distances, a gripper width within the stroke, a finite observation
  timestamp, detections within the camera's range. An invalid reading never reaches A_t.
* **Transient retries.** A call that raised, timed out, was refused or returned an invalid
  reading is retried up to ``AdapterTimeouts.retries`` times before the error reaches the
  primitive (and counts as an L1 failure). Every method of the interface is idempotent (motions
  take absolute goals), so a retry repeats the request, not its effect.

Adapters that cannot block — an in-process simulator, whose calls step simulated time and return
— can be declared with :func:`mark_inline`: :class:`GuardedRobot` then calls them in the calling
thread with no wall-clock limit (their exceptions are still wrapped, their results still checked
and their transient faults still retried). That saves a thread per call and keeps machine load
from ever turning a simulated call into a timeout. The inline attribute may also be a callable
``(method_name) -> bool`` asked before each call (``"navigate_to"``, ``"observe"``, ...): a fault
injector (:class:`anchor.testing.FaultInjector`) uses it to run an injected hang in a worker
thread while every other call of the simulator stays inline.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from anchor.errors import AnchorAdapterError, AnchorError, AnchorTimeoutError, AnchorValueError
from anchor.geometry import FloatArray, Pose2, Pose3
from anchor.interfaces import ArmController, Robot
from anchor.types import GraspCandidates, GripperReading, MotionResult, Observation, RobotModel

__all__ = [
    "INLINE_ATTRIBUTE",
    "AdapterTimeouts",
    "GuardedRobot",
    "call_with_timeout",
    "mark_inline",
]

T = TypeVar("T")

GRIPPER_WIDTH_TOLERANCE_M = 0.005
"""A gripper reading may exceed ``[0, gripper_max_width_m]`` by this much [m] (encoder noise)."""
DETECTION_RANGE_MARGIN_M = 1.0
"""A detection may lie this much beyond the camera's ``max_range_m`` [m] before it is rejected."""


class _Worker:
    """One adapter call running in a daemon thread."""

    def __init__(self, fn: Callable[..., Any], args: Any, kwargs: Any, label: str) -> None:
        self.label = label
        self.done = threading.Event()
        self._box: dict[str, Any] = {}

        def work() -> None:
            try:
                self._box["value"] = fn(*args, **kwargs)
            except BaseException as exc:
                self._box["error"] = exc
            finally:
                self.done.set()

        threading.Thread(target=work, name=f"anchor-guard:{label}", daemon=True).start()

    def result(self) -> Any:
        """What the call returned, or its exception wrapped (call after ``done``)."""
        if "error" in self._box:
            _reraise(self.label, self._box["error"])
        return self._box["value"]


def _reraise(label: str, err: BaseException) -> None:
    if isinstance(err, AnchorError):
        raise err
    raise AnchorAdapterError(f"{label} raised {type(err).__name__}: {err}") from err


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
        except Exception as exc:
            _reraise(label, exc)
            raise  # unreachable: _reraise always raises
    worker = _Worker(fn, args, kwargs, label)
    if not worker.done.wait(limit_s):
        raise AnchorTimeoutError(f"{label} did not return within {limit_s:g} s")
    value: T = worker.result()
    return value


INLINE_ATTRIBUTE = "anchor_guard_inline"
"""Attribute that, ``True`` on an adapter object (or a callable returning ``True`` for the method
about to be called), makes :class:`GuardedRobot` call it inline."""


def mark_inline(*adapters: object) -> None:
    """Declare adapters whose calls cannot block, so guards call them inline (no worker thread).

    For in-process simulators only: a hardware adapter must keep its timeouts.

    Args:
        *adapters: Adapter objects (a base controller, an arm controller, a perception adapter,
            a grasp proposer).
    """
    for adapter in adapters:
        setattr(adapter, INLINE_ATTRIBUTE, True)


def _runs_inline(adapter: object, method: str) -> bool:
    flag = getattr(adapter, INLINE_ATTRIBUTE, False)
    if callable(flag):
        return flag(method) is True
    return flag is True


def _check_type(label: str, value: Any, expected: type) -> Any:
    if not isinstance(value, expected):
        raise AnchorAdapterError(
            f"{label} returned {type(value).__name__}, expected {expected.__name__} "
            "(see anchor.interfaces for the contract)"
        )
    return value


def _invalid(label: str, what: str) -> AnchorAdapterError:
    return AnchorAdapterError(f"{label} returned an invalid reading: {what} (rejected, retried)")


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
    stop_grace_s: float = 2.0
    """After a timed-out motion's ``stop()``, how long the host waits for the call to return [s];
    also how long a new motion command to that adapter waits before it is refused."""
    motion_limit_s: float = math.inf
    """Cap on the host's wait for one motion call [s] (``inf``: ``timeout_s + motion_grace_s``)."""
    retries: int = 2
    """Extra attempts at an adapter call that failed transiently (raised, timed out, was refused
    or returned an invalid reading) before the error reaches the primitive (an L1 failure)."""

    def __post_init__(self) -> None:
        for name in (
            "query_s",
            "observe_s",
            "propose_s",
            "motion_grace_s",
            "stop_grace_s",
            "motion_limit_s",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value > 0):
                raise AnchorValueError(f"AdapterTimeouts.{name} must be > 0, got {value!r}")
        if not isinstance(self.retries, int) or isinstance(self.retries, bool) or self.retries < 0:
            raise AnchorValueError(
                f"AdapterTimeouts.retries must be an int >= 0, got {self.retries!r}"
            )


class GuardedRobot:
    """A :class:`~anchor.interfaces.Robot` whose adapter calls are guarded (see the module doc).

    Calls are timed out, motions stopped on a timeout, results validated and transient faults
    retried.

    Methods raise :class:`~anchor.errors.AnchorAdapterError` or
    :class:`~anchor.errors.AnchorTimeoutError` only (after the configured retries); results are
    checked against the interface's return types and ranges.

    Attributes:
        transient_faults: Per call label (``"base.navigate_to"``), how many attempts failed
            transiently (absorbed by a retry or not).
        stops: Labels of the motions the guard stopped after a timeout, in order.
    """

    def __init__(self, robot: Robot, timeouts: AdapterTimeouts | None = None) -> None:
        if not isinstance(robot, Robot):
            raise AnchorValueError(
                f"expected an anchor.interfaces.Robot, got {type(robot).__name__}"
            )
        self.robot = robot
        self.timeouts = AdapterTimeouts() if timeouts is None else timeouts
        self._adapters: dict[str, Any] = {
            "base": robot.base,
            "arm": robot.arm,
            "perception": robot.perception,
            "grasps": robot.grasps,
        }
        self._busy: dict[str, _Worker] = {}
        self.transient_faults: dict[str, int] = {}
        self.stops: list[str] = []

    @property
    def model(self) -> RobotModel:
        """The robot's static model."""
        return self.robot.model

    # -- the mechanism -------------------------------------------------------------------
    def _retrying(self, label: str, once: Callable[[], T]) -> T:
        """``once()``, retried on an anchor error up to ``timeouts.retries`` times.

        The error raised at the end is the first timeout among the attempts (a motion that
        hung and was stopped, then refused while it had not returned, is a timeout), else the
        last error; its message counts the attempts.
        """
        attempts = self.timeouts.retries + 1
        errors: list[AnchorError] = []
        for _ in range(attempts):
            try:
                return once()
            except AnchorError as exc:
                self.transient_faults[label] = self.transient_faults.get(label, 0) + 1
                errors.append(exc)
        final = next((e for e in errors if isinstance(e, AnchorTimeoutError)), errors[-1])
        if attempts == 1:
            raise final
        try:
            last = "" if final is errors[-1] else f"; last: {errors[-1]}"
            again = type(final)(f"{final} (failed {attempts} attempts{last})")
        except Exception:
            raise final from None
        raise again from final

    def _call(self, label: str, fn: Callable[..., Any], limit_s: float, *a: Any, **k: Any) -> Any:
        """One attempt at a non-motion call."""
        channel, _, method = label.partition(".")
        if _runs_inline(self._adapters[channel], method):
            limit_s = math.inf
        return call_with_timeout(fn, *a, limit_s=limit_s, name=label, **k)

    def _await_idle(self, channel: str, label: str) -> None:
        """Refuse a motion while an earlier, timed-out motion of ``channel`` is still running."""
        worker = self._busy.get(channel)
        if worker is None:
            return
        if worker.done.wait(self.timeouts.stop_grace_s):
            del self._busy[channel]
            return
        raise AnchorAdapterError(
            f"{label} refused: the earlier {worker.label}, which timed out and was stopped, has "
            f"still not returned ({self.timeouts.stop_grace_s:g} s wait); no two motions of one "
            "adapter overlap"
        )

    def _motion(self, label: str, fn: Callable[..., Any], limit_s: float, *a: Any, **k: Any) -> Any:
        """One attempt at a motion call: refused while busy, stopped on a timeout."""
        channel, _, method = label.partition(".")
        self._await_idle(channel, label)
        if _runs_inline(self._adapters[channel], method):
            return call_with_timeout(fn, *a, limit_s=math.inf, name=label, **k)
        limit_s = min(limit_s, self.timeouts.motion_limit_s)
        worker = _Worker(fn, a, k, label)
        if worker.done.wait(limit_s):
            return worker.result()
        note = self._halt(channel)
        self.stops.append(label)
        if worker.done.wait(self.timeouts.stop_grace_s):
            after = "the call returned after the stop"
        else:
            self._busy[channel] = worker
            after = (
                f"the call had not returned {self.timeouts.stop_grace_s:g} s later: further "
                f"{channel} motions are refused until it does"
            )
        raise AnchorTimeoutError(f"{label} did not return within {limit_s:g} s; {note}; {after}")

    def _halt(self, channel: str) -> str:
        """Command ``stop()`` on ``channel``'s adapter; returns what happened, for the message."""
        adapter = self._adapters[channel]
        if channel == "arm" and type(adapter).stop is ArmController.stop:
            return "arm.stop() commanded (the adapter keeps the interface's no-op default)"
        try:
            self._call(f"{channel}.stop", adapter.stop, self.timeouts.query_s)
        except AnchorError as exc:
            return f"{channel}.stop() commanded and failed: {exc}"
        return f"{channel}.stop() commanded"

    # -- validation ----------------------------------------------------------------------
    @staticmethod
    def _check_motion(label: str, value: Any) -> MotionResult:
        result: MotionResult = _check_type(label, value, MotionResult)
        for name in ("duration_s", "distance_m"):
            v = getattr(result, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0.0):
                raise _invalid(label, f"MotionResult.{name} = {v!r} (expected finite, >= 0)")
        return result

    def _check_gripper(self, label: str, value: Any) -> GripperReading:
        reading: GripperReading = _check_type(label, value, GripperReading)
        tol = GRIPPER_WIDTH_TOLERANCE_M
        hi = float(self.model.gripper_max_width_m) + tol
        if not (-tol <= reading.width_m <= hi):
            raise _invalid(
                label, f"gripper width {reading.width_m!r} m outside [0, {hi - tol:g}] m"
            )
        return reading

    def _check_observation(self, label: str, value: Any) -> Observation:
        obs: Observation = _check_type(label, value, Observation)
        if not (isinstance(obs.timestamp, int | float) and math.isfinite(obs.timestamp)):
            raise _invalid(label, f"timestamp {obs.timestamp!r}")
        reach = float(self.model.camera.max_range_m) + DETECTION_RANGE_MARGIN_M
        cam = obs.camera_pose.translation
        for det in obs.detections:
            if det.points_world.shape[0] == 0:
                continue
            far = float(np.max(np.linalg.norm(det.points_world - cam, axis=1)))
            if far > reach:
                raise _invalid(
                    label,
                    f"detection {det.label!r} has points {far:.2f} m from the camera "
                    f"(range {self.model.camera.max_range_m:g} m)",
                )
        return obs

    # -- the interface -------------------------------------------------------------------
    def pose(self) -> Pose2:
        """Guarded ``base.pose()``."""

        def once() -> Pose2:
            value = self._call("base.pose", self.robot.base.pose, self.timeouts.query_s)
            return _check_type("base.pose", value, Pose2)  # type: ignore[no-any-return]

        return self._retrying("base.pose", once)

    def navigate_to(
        self, goal: Pose2, *, via: Sequence[Pose2] = (), timeout_s: float = 60.0
    ) -> MotionResult:
        """Guarded ``base.navigate_to``."""
        label = "base.navigate_to"
        limit = timeout_s + self.timeouts.motion_grace_s
        fn = self.robot.base.navigate_to

        def once() -> MotionResult:
            value = self._motion(label, fn, limit, goal, via=tuple(via), timeout_s=timeout_s)
            return self._check_motion(label, value)

        return self._retrying(label, once)

    def stop(self) -> None:
        """Guarded ``base.stop()`` (retried on a transient fault)."""

        def once() -> None:
            self._call("base.stop", self.robot.base.stop, self.timeouts.query_s)

        self._retrying("base.stop", once)

    def arm_stop(self) -> None:
        """Guarded ``arm.stop()`` (retried on a transient fault)."""

        def once() -> None:
            self._call("arm.stop", self.robot.arm.stop, self.timeouts.query_s)

        self._retrying("arm.stop", once)

    def move_to(self, T_armbase_ee: Pose3, *, timeout_s: float = 10.0) -> MotionResult:
        """Guarded ``arm.move_to``."""
        label = "arm.move_to"
        limit = timeout_s + self.timeouts.motion_grace_s
        fn = self.robot.arm.move_to

        def once() -> MotionResult:
            return self._check_motion(
                label, self._motion(label, fn, limit, T_armbase_ee, timeout_s=timeout_s)
            )

        return self._retrying(label, once)

    def home(self, *, timeout_s: float = 10.0) -> MotionResult:
        """Guarded ``arm.home``."""
        label = "arm.home"
        limit = timeout_s + self.timeouts.motion_grace_s
        fn = self.robot.arm.home

        def once() -> MotionResult:
            return self._check_motion(label, self._motion(label, fn, limit, timeout_s=timeout_s))

        return self._retrying(label, once)

    def open_gripper(self, width_m: float | None = None) -> GripperReading:
        """Guarded ``arm.open_gripper`` (a motion: stopped on a timeout)."""
        label = "arm.open_gripper"
        fn = self.robot.arm.open_gripper

        def once() -> GripperReading:
            value = self._motion(label, fn, self.timeouts.query_s, width_m)
            return self._check_gripper(label, value)

        return self._retrying(label, once)

    def close_gripper(self) -> GripperReading:
        """Guarded ``arm.close_gripper`` (a motion: stopped on a timeout)."""
        label = "arm.close_gripper"
        fn = self.robot.arm.close_gripper

        def once() -> GripperReading:
            return self._check_gripper(label, self._motion(label, fn, self.timeouts.query_s))

        return self._retrying(label, once)

    def gripper(self) -> GripperReading:
        """Guarded ``arm.gripper``."""

        def once() -> GripperReading:
            value = self._call("arm.gripper", self.robot.arm.gripper, self.timeouts.query_s)
            return self._check_gripper("arm.gripper", value)

        return self._retrying("arm.gripper", once)

    def observe(self, queries: Sequence[str]) -> Observation:
        """Guarded ``perception.observe``."""
        label = "perception.observe"
        fn = self.robot.perception.observe
        phrases = tuple(queries)

        def once() -> Observation:
            value = self._call(label, fn, self.timeouts.observe_s, phrases)
            return self._check_observation(label, value)

        return self._retrying(label, once)

    def propose(
        self, points_world: FloatArray, colors: FloatArray | None = None
    ) -> GraspCandidates:
        """Guarded ``grasps.propose``."""
        label = "grasps.propose"
        fn = self.robot.grasps.propose

        def once() -> GraspCandidates:
            value = self._call(label, fn, self.timeouts.propose_s, points_world, colors)
            return _check_type(label, value, GraspCandidates)  # type: ignore[no-any-return]

        return self._retrying(label, once)
