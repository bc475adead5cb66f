"""A seeded fault injector over any :class:`~anchor.interfaces.Robot`.

:class:`FaultInjector` wraps the four adapters of a robot (the simulator's, the scripted doubles',
or a user's own) so that each adapter call fails at a seeded rate, per method, with one of three
kinds (:class:`FaultKind`):

* ``RAISE``: the call raises :class:`InjectedFaultError` (a ``RuntimeError``, as an SDK's would)
  before reaching the wrapped adapter;
* ``HANG``: the call blocks for ``hang_s`` (longer than the host timeout) and then raises, never
  reaching the wrapped adapter. A hung motion (``navigate_to``, ``move_to``, ``home``, a gripper
  command) ends early when ``stop()`` is commanded on its adapter, unless
  ``stoppable_hangs=False`` (a dead controller);
* ``CORRUPT``: the wrapped adapter is called and its reading corrupted: a NaN where the reading's
  type can hold one (a motion's ``duration_s``, an observation's ``timestamp``), else an
  out-of-range value (a gripper width 1 m wider than read, a detection moved 100 m away). Where
  the type refuses a NaN (``Pose2``, ``GraspCandidates``), building it raises the type's own
  ``AnchorValueError``, as it would inside an adapter whose SDK returned one.

Example:
    >>> from anchor.testing import FaultInjector, ScriptedScene
    >>> injector = FaultInjector(ScriptedScene().robot(), rate=0.05, seed=3)
    >>> robot = injector.robot()          # use it wherever the original robot was used

Determinism: every decision is drawn from one generator seeded by ``seed``, in call order, two
draws per call whatever the rates (so the faults at a lower rate are a subset of those at a higher
one with the same seed). Calls of an adapter marked inline (:func:`anchor.primitives.mark_inline`,
the simulator's) stay inline except an injected hang, which the guard runs in a worker thread (the
injector tells it per call), so such an episode is deterministic per seed: the hung worker never
touches the wrapped adapter. What is not deterministic is wall time and, with
``stoppable_hangs=False``, whether a hung worker has returned when the next motion is commanded
(the guard refuses it until then).
"""

from __future__ import annotations

import dataclasses
import enum
import math
import threading
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from anchor.errors import AnchorValueError
from anchor.geometry import FloatArray, Pose2, Pose3
from anchor.interfaces import ArmController, BaseController, GraspProposer, Perception, Robot
from anchor.primitives.guard import INLINE_ATTRIBUTE
from anchor.types import (
    Detection,
    GraspCandidates,
    GripperReading,
    MotionResult,
    Observation,
)

__all__ = ["METHODS", "FaultInjector", "FaultKind", "InjectedFaultError", "InjectedFaultRecord"]

T = TypeVar("T")

METHODS: tuple[str, ...] = (
    "base.pose",
    "base.navigate_to",
    "base.stop",
    "arm.move_to",
    "arm.home",
    "arm.open_gripper",
    "arm.close_gripper",
    "arm.gripper",
    "arm.stop",
    "perception.observe",
    "grasps.propose",
)
"""Every adapter method the injector can fault, as ``adapter.method``."""

_MOTIONS = frozenset(
    {"base.navigate_to", "arm.move_to", "arm.home", "arm.open_gripper", "arm.close_gripper"}
)


class FaultKind(enum.Enum):
    """What an injected fault does."""

    RAISE = "raise"
    """The call raises :class:`InjectedFaultError` without reaching the adapter."""
    HANG = "hang"
    """The call blocks for ``hang_s`` (a motion: or until stopped), then raises."""
    CORRUPT = "corrupt"
    """The adapter is called and its reading corrupted (NaN or out of range)."""


class InjectedFaultError(RuntimeError):
    """The exception an injected ``RAISE`` or ``HANG`` fault raises (as an SDK error would)."""


@dataclass(frozen=True, slots=True)
class InjectedFaultRecord:
    """One injected fault."""

    call: int
    """Index of the adapter call among all the wrapped robot's calls (0-based)."""
    method: str
    """``adapter.method``, e.g. ``"base.navigate_to"``."""
    kind: FaultKind
    """What the fault did."""


class FaultInjector:
    """Wrap a robot so its adapter calls fail at seeded, per-method rates.

    Args:
        robot: The robot to wrap (not modified).
        rate: Fault probability of every method in :data:`METHODS`, in [0, 1].
        rates: Per-method overrides (``{"base.navigate_to": 0.1}``), in [0, 1].
        kinds: The fault kinds to draw from, uniformly.
        seed: Seed of the fault draws.
        hang_s: How long an injected hang blocks [s]; make it longer than the host timeout of
            the hung call (``AdapterTimeouts``).
        stoppable_hangs: Whether ``stop()`` on the adapter ends a hung motion early.

    Raises:
        AnchorValueError: A rate outside [0, 1], an unknown method name, no kinds, or
            ``hang_s <= 0``.
    """

    def __init__(
        self,
        robot: Robot,
        rate: float = 0.0,
        *,
        rates: Mapping[str, float] | None = None,
        kinds: Iterable[FaultKind | str] = tuple(FaultKind),
        seed: int = 0,
        hang_s: float = 30.0,
        stoppable_hangs: bool = True,
    ) -> None:
        if not isinstance(robot, Robot):
            raise AnchorValueError(
                f"FaultInjector wraps an anchor Robot, got {type(robot).__name__}"
            )
        self.rates = {m: _rate(m, rate) for m in METHODS}
        for method, value in (rates or {}).items():
            if method not in self.rates:
                raise AnchorValueError(
                    f"unknown method {method!r} in rates; valid: {list(METHODS)}"
                )
            self.rates[method] = _rate(method, value)
        try:
            self.kinds = tuple(FaultKind(k) for k in kinds)
        except ValueError as exc:
            valid = [k.value for k in FaultKind]
            raise AnchorValueError(f"unknown fault kind in {kinds!r}; valid: {valid}") from exc
        if not self.kinds:
            raise AnchorValueError("FaultInjector needs at least one fault kind")
        if not (math.isfinite(hang_s) and hang_s > 0):
            raise AnchorValueError(f"hang_s must be a finite number > 0 [s], got {hang_s!r}")
        self.hang_s = float(hang_s)
        self.stoppable_hangs = bool(stoppable_hangs)
        self.seed = seed
        self.calls = 0
        """Adapter calls made through the wrapped robot so far."""
        self.faults: list[InjectedFaultRecord] = []
        """Every injected fault, in order."""
        self._rng = np.random.default_rng(seed)
        self._lock = threading.Lock()
        self._pending: dict[str, FaultKind | None] = {}
        self._stops = {"base": threading.Event(), "arm": threading.Event()}
        self._source = robot
        self._robot = Robot(
            _FaultyBase(robot.base, self),
            _FaultyArm(robot.arm, self),
            _FaultyPerception(robot.perception, self),
            _FaultyGrasps(robot.grasps, self),
            robot.model,
        )
        for adapter in (self._robot.base, self._robot.arm, self._robot.perception):
            self._mark(adapter)  # type: ignore[arg-type]
        self._mark(self._robot.grasps)  # type: ignore[arg-type]

    def robot(self) -> Robot:
        """The wrapped robot (same model; adapters that inject the faults)."""
        return self._robot

    def counts(self) -> dict[str, int]:
        """Injected faults per kind value (``{"raise": 3, "hang": 1, "corrupt": 2}``)."""
        out = {k.value: 0 for k in FaultKind}
        for f in self.faults:
            out[f.kind.value] += 1
        return out

    # -- drawing ---------------------------------------------------------------------------
    def _mark(self, adapter: _Wrapped) -> None:
        """Inline adapters stay inline, except the call about to hang (run in a worker)."""
        if getattr(adapter.inner, INLINE_ATTRIBUTE, False) is not True:
            return
        prefix = adapter.prefix

        def inline_for(method: str) -> bool:
            kind = self._draw(f"{prefix}.{method}")
            self._pending[f"{prefix}.{method}"] = kind
            return kind is not FaultKind.HANG

        setattr(adapter, INLINE_ATTRIBUTE, inline_for)

    def _draw(self, method: str) -> FaultKind | None:
        with self._lock:
            u, k = self._rng.random(2)
        if u >= self.rates[method]:
            return None
        return self.kinds[min(int(k * len(self.kinds)), len(self.kinds) - 1)]

    def _take(self, method: str) -> FaultKind | None:
        if method in self._pending:
            return self._pending.pop(method)
        return self._draw(method)

    def invoke(self, method: str, call: Callable[[], T], corrupt: Callable[[T], T] | None) -> T:
        """Make one adapter call through the injector (used by the wrappers)."""
        kind = self._take(method)
        with self._lock:
            index = self.calls
            self.calls += 1
            if kind is not None:
                self.faults.append(InjectedFaultRecord(index, method, kind))
        if kind is None:
            return call()
        if kind is FaultKind.CORRUPT and corrupt is not None:
            return corrupt(call())
        if kind is FaultKind.HANG:
            stop = self._stops[method.partition(".")[0]] if method in _MOTIONS else None
            if stop is not None and self.stoppable_hangs:
                stop.clear()
                stopped = stop.wait(self.hang_s)
            else:
                threading.Event().wait(self.hang_s)
                stopped = False
            why = "was stopped" if stopped else f"returned after {self.hang_s:g} s"
            raise InjectedFaultError(f"injected fault: {method} (call {index}) hung and {why}")
        raise InjectedFaultError(f"injected fault: {method} (call {index}) raised")

    def _stopped(self, adapter: str) -> None:
        self._stops[adapter].set()


def _rate(method: str, value: float) -> float:
    if not (isinstance(value, int | float) and 0.0 <= value <= 1.0):
        raise AnchorValueError(f"fault rate of {method} must be in [0, 1], got {value!r}")
    return float(value)


# -- corruption ----------------------------------------------------------------------------
def _nan_motion(result: MotionResult) -> MotionResult:
    return dataclasses.replace(result, duration_s=math.nan)


def _nan_pose(pose: Pose2) -> Pose2:
    return Pose2(math.nan, pose.y, pose.theta)  # raises: Pose2 refuses a NaN


def _wide_gripper(reading: GripperReading) -> GripperReading:
    return dataclasses.replace(reading, width_m=reading.width_m + 1.0)


def _corrupt_observation(obs: Observation) -> Observation:
    if not obs.detections:
        return dataclasses.replace(obs, timestamp=math.nan)
    first = obs.detections[0]
    moved = Detection(
        first.label,
        first.confidence,
        first.points_world + np.array([100.0, 0.0, 0.0]),
        first.mask_id,
    )
    return dataclasses.replace(obs, detections=(moved, *obs.detections[1:]))


def _nan_grasps(grasps: GraspCandidates) -> GraspCandidates:
    # a proposer whose network returned a NaN score: building the candidates raises
    return GraspCandidates(
        np.append(grasps.scores, math.nan),
        np.append(grasps.widths, 0.05),
        np.append(grasps.heights, 0.02),
        np.append(grasps.depths, 0.02),
        np.concatenate([grasps.rotations, np.eye(3)[None]]),
        np.concatenate([grasps.translations, np.zeros((1, 3))]),
    )


# -- the wrappers --------------------------------------------------------------------------
class _Wrapped:
    prefix = ""

    def __init__(self, inner: Any, injector: FaultInjector) -> None:
        self.inner = inner
        self.injector = injector


class _FaultyBase(_Wrapped, BaseController):
    prefix = "base"

    def pose(self) -> Pose2:
        return self.injector.invoke("base.pose", self.inner.pose, _nan_pose)

    def navigate_to(
        self, goal: Pose2, *, via: Sequence[Pose2] = (), timeout_s: float = 60.0
    ) -> MotionResult:
        def call() -> MotionResult:
            result: MotionResult = self.inner.navigate_to(goal, via=via, timeout_s=timeout_s)
            return result

        return self.injector.invoke("base.navigate_to", call, _nan_motion)

    def stop(self) -> None:
        def call() -> None:
            self.inner.stop()
            self.injector._stopped("base")  # the stop got through: a stoppable hang ends

        self.injector.invoke("base.stop", call, None)


class _FaultyArm(_Wrapped, ArmController):
    prefix = "arm"

    def move_to(self, T_armbase_ee: Pose3, *, timeout_s: float = 10.0) -> MotionResult:
        def call() -> MotionResult:
            result: MotionResult = self.inner.move_to(T_armbase_ee, timeout_s=timeout_s)
            return result

        return self.injector.invoke("arm.move_to", call, _nan_motion)

    def home(self, *, timeout_s: float = 10.0) -> MotionResult:
        def call() -> MotionResult:
            result: MotionResult = self.inner.home(timeout_s=timeout_s)
            return result

        return self.injector.invoke("arm.home", call, _nan_motion)

    def open_gripper(self, width_m: float | None = None) -> GripperReading:
        def call() -> GripperReading:
            reading: GripperReading = self.inner.open_gripper(width_m)
            return reading

        return self.injector.invoke("arm.open_gripper", call, _wide_gripper)

    def close_gripper(self) -> GripperReading:
        return self.injector.invoke("arm.close_gripper", self.inner.close_gripper, _wide_gripper)

    def gripper(self) -> GripperReading:
        return self.injector.invoke("arm.gripper", self.inner.gripper, _wide_gripper)

    def stop(self) -> None:
        def call() -> None:
            self.inner.stop()
            self.injector._stopped("arm")  # the stop got through: a stoppable hang ends

        self.injector.invoke("arm.stop", call, None)


class _FaultyPerception(_Wrapped, Perception):
    prefix = "perception"

    def observe(self, queries: Sequence[str]) -> Observation:
        def call() -> Observation:
            obs: Observation = self.inner.observe(queries)
            return obs

        return self.injector.invoke("perception.observe", call, _corrupt_observation)


class _FaultyGrasps(_Wrapped, GraspProposer):
    prefix = "grasps"

    def propose(
        self, points_world: FloatArray, colors: FloatArray | None = None
    ) -> GraspCandidates:
        def call() -> GraspCandidates:
            grasps: GraspCandidates = self.inner.propose(points_world, colors)
            return grasps

        return self.injector.invoke("grasps.propose", call, _nan_grasps)
