"""Adapter conformance checks: does an implementation honour :mod:`anchor.interfaces`?

:func:`run_conformance` runs every check that applies to the adapters it is given and returns a
:class:`ConformanceReport`; nothing raises, each check records what it saw. Every adapter call
runs under :func:`~anchor.primitives.guard.call_with_timeout`, so a hanging adapter fails its check
instead of blocking the suite. Motions are small: the base is sent to its current pose, the arm
home and to a pose 10 m away (which must be refused with a status, not an exception).

Example:
    >>> from anchor.testing import ScriptedScene, run_conformance
    >>> report = run_conformance(ScriptedScene().robot())
    >>> report.passed
    True

The same checks run as tests with ``pytest --pyargs anchor.testing.conformance`` (see
:mod:`anchor.testing.conformance` for pointing it at your adapters).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from anchor.errors import AnchorError
from anchor.geometry import Pose2, Pose3
from anchor.interfaces import (
    ArmController,
    BaseController,
    GraspProposer,
    LanguageModel,
    Perception,
    Robot,
)
from anchor.primitives.guard import call_with_timeout
from anchor.reachability.shell import DualEllipsoidShell
from anchor.types import (
    GraspCandidates,
    GripperReading,
    MotionResult,
    MotionStatus,
    Observation,
    RobotModel,
)

__all__ = ["CHECKS", "ConformanceCheck", "ConformanceReport", "run_conformance"]

_UNKNOWN_PHRASE = "zqxj nonexistent object 7731"


@dataclass(frozen=True, slots=True)
class ConformanceCheck:
    """The verdict of one check."""

    name: str
    """Check id, e.g. ``"perception.labels_subset"``."""
    interface: str
    """``base``, ``arm``, ``perception``, ``grasps``, ``language_model`` or ``model``."""
    passed: bool | None
    """``True``/``False``; ``None`` when skipped (the adapter was not given)."""
    message: str
    """What was seen (the reason for a failure or skip)."""
    duration_s: float = 0.0
    """Host time the check took [s]."""


@dataclass(frozen=True, slots=True)
class ConformanceReport:
    """All checks of one :func:`run_conformance` call."""

    checks: tuple[ConformanceCheck, ...]
    """Every check, in order."""

    @property
    def passed(self) -> bool:
        """Whether no check failed (skips do not count)."""
        return all(c.passed is not False for c in self.checks)

    @property
    def failures(self) -> tuple[ConformanceCheck, ...]:
        """The failed checks."""
        return tuple(c for c in self.checks if c.passed is False)

    def check(self, name: str) -> ConformanceCheck:
        """The check called ``name``.

        Raises:
            KeyError: No such check.
        """
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(f"no conformance check {name!r}; known: {[c.name for c in self.checks]}")

    def summary(self) -> str:
        """One line per check."""
        mark = {True: "PASS", False: "FAIL", None: "SKIP"}
        return "\n".join(f"{mark[c.passed]} {c.name}: {c.message}" for c in self.checks)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready mapping."""
        return {
            "passed": self.passed,
            "checks": [
                {"name": c.name, "interface": c.interface, "passed": c.passed, "message": c.message}
                for c in self.checks
            ],
        }


class _CheckFailedError(Exception):
    pass


def _expect(condition: bool, message: str) -> None:
    if not condition:
        raise _CheckFailedError(message)


@dataclass
class _Adapters:
    base: BaseController | None
    arm: ArmController | None
    perception: Perception | None
    grasps: GraspProposer | None
    language_model: LanguageModel | None
    model: RobotModel | None
    timeout_s: float
    queries: tuple[str, ...]

    def call(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        return call_with_timeout(fn, *args, limit_s=self.timeout_s, **kwargs)


def _base_pose(a: _Adapters) -> str:
    assert a.base is not None
    pose = a.call(a.base.pose)
    _expect(isinstance(pose, Pose2), f"pose() returned {type(pose).__name__}, expected Pose2")
    return f"pose {pose.as_array().round(3).tolist()}"


def _base_navigate_here(a: _Adapters) -> str:
    assert a.base is not None
    here = a.call(a.base.pose)
    result = a.call(a.base.navigate_to, here, timeout_s=min(5.0, a.timeout_s))
    _expect(isinstance(result, MotionResult), f"navigate_to returned {type(result).__name__}")
    after = a.call(a.base.pose)
    if result.ok:
        _expect(
            after.distance_to(here) <= 0.25,
            f"navigate_to(current pose) succeeded but moved {after.distance_to(here):.2f} m",
        )
    return f"navigate_to(current pose) -> {result.status.value}"


def _base_stop(a: _Adapters) -> str:
    assert a.base is not None
    a.call(a.base.stop)
    return "stop() returned"


def _arm_gripper(a: _Adapters) -> str:
    assert a.arm is not None
    reading = a.call(a.arm.gripper)
    _expect(isinstance(reading, GripperReading), f"gripper() returned {type(reading).__name__}")
    return f"width {reading.width_m:.3f} m, current {reading.current_a:.2f} A"


def _arm_open_close(a: _Adapters) -> str:
    assert a.arm is not None
    opened = a.call(a.arm.open_gripper)
    closed = a.call(a.arm.close_gripper)
    for name, r in (("open_gripper", opened), ("close_gripper", closed)):
        _expect(isinstance(r, GripperReading), f"{name}() returned {type(r).__name__}")
    _expect(not opened.closed, "open_gripper() reading says closed=True")
    _expect(closed.closed, "close_gripper() reading says closed=False")
    _expect(
        opened.width_m >= closed.width_m,
        f"open width {opened.width_m} m < closed width {closed.width_m} m",
    )
    if a.model is not None:
        _expect(
            opened.width_m <= a.model.gripper_max_width_m + 1e-3,
            f"open width {opened.width_m} m exceeds the model's stroke {a.model.gripper_max_width_m}",
        )
    a.call(a.arm.open_gripper)
    return f"open {opened.width_m:.3f} m, closed {closed.width_m:.3f} m at {closed.current_a:.2f} A"


def _arm_home(a: _Adapters) -> str:
    assert a.arm is not None
    result = a.call(a.arm.home, timeout_s=min(10.0, a.timeout_s))
    _expect(isinstance(result, MotionResult), f"home() returned {type(result).__name__}")
    return f"home() -> {result.status.value}"


def _arm_stop(a: _Adapters) -> str:
    assert a.arm is not None
    a.call(a.arm.stop)
    result = a.call(a.arm.home, timeout_s=min(10.0, a.timeout_s))
    _expect(
        result.status is not MotionStatus.ABORTED,
        "home() after stop() was ABORTED: a stop must end the running motion, not later ones",
    )
    default = type(a.arm).stop is ArmController.stop
    return "stop() returned" + (" (the interface's no-op default)" if default else "")


def _arm_unreachable(a: _Adapters) -> str:
    assert a.arm is not None
    far = Pose3.from_translation((10.0, 0.0, 0.0))
    result = a.call(a.arm.move_to, far, timeout_s=min(5.0, a.timeout_s))
    _expect(isinstance(result, MotionResult), f"move_to returned {type(result).__name__}")
    _expect(not result.ok, "move_to a pose 10 m away reported SUCCEEDED")
    return f"move_to(10 m away) -> {result.status.value}"


def _observe(a: _Adapters, queries: tuple[str, ...]) -> Observation:
    assert a.perception is not None
    obs: Observation = a.call(a.perception.observe, queries)
    _expect(isinstance(obs, Observation), f"observe() returned {type(obs).__name__}")
    _expect(math.isfinite(obs.timestamp), f"timestamp {obs.timestamp} is not finite")
    return obs


def _perception_types(a: _Adapters) -> str:
    obs = _observe(a, a.queries)
    return f"{len(obs.detections)} detection(s), {obs.cloud_world.shape[0]} cloud points"


def _perception_labels(a: _Adapters) -> str:
    obs = _observe(a, a.queries)
    labels = {d.label for d in obs.detections}
    _expect(labels <= set(a.queries), f"labels {sorted(labels - set(a.queries))} were not queried")
    return f"labels {sorted(labels)} within the queries"


def _perception_unknown(a: _Adapters) -> str:
    obs = _observe(a, (_UNKNOWN_PHRASE,))
    bad = [d.label for d in obs.detections if d.label != _UNKNOWN_PHRASE]
    _expect(not bad, f"detections labelled {bad} for an unqueried phrase")
    empty = _observe(a, ())
    _expect(not empty.detections, f"observe([]) returned {len(empty.detections)} detection(s)")
    return f"{len(obs.detections)} detection(s) of an unknown phrase, none for no query"


def _perception_time(a: _Adapters) -> str:
    t1 = _observe(a, a.queries).timestamp
    t2 = _observe(a, a.queries).timestamp
    _expect(t2 >= t1, f"timestamps went back in time: {t1} then {t2}")
    return f"timestamps {t1:.3f} <= {t2:.3f}"


def _grasps_empty(a: _Adapters) -> str:
    assert a.grasps is not None
    result = a.call(a.grasps.propose, np.zeros((0, 3)))
    _expect(isinstance(result, GraspCandidates), f"propose() returned {type(result).__name__}")
    _expect(len(result) == 0, f"{len(result)} grasp(s) proposed on an empty cloud")
    return "empty cloud -> no candidates"


def _box_cloud() -> Any:
    g = np.linspace(-0.03, 0.03, 7)
    x, y = np.meshgrid(g, g)
    top = np.column_stack([x.ravel() + 0.6, y.ravel(), np.full(x.size, 0.45)])
    side = np.column_stack([np.full(x.size, 0.57), x.ravel(), 0.42 + y.ravel() / 2])
    return np.concatenate([top, side])


def _grasps_box(a: _Adapters) -> str:
    assert a.grasps is not None
    result = a.call(a.grasps.propose, _box_cloud())
    _expect(isinstance(result, GraspCandidates), f"propose() returned {type(result).__name__}")
    if len(result) == 0:
        return "no candidates on a 6 cm box (allowed, but check your proposer)"
    _expect(bool(np.all((result.scores >= 0) & (result.scores <= 1))), "scores outside [0, 1]")
    R = result.rotations
    ortho = np.abs(np.einsum("kji,kjl->kil", R, R) - np.eye(3)).max()
    _expect(ortho < 1e-4, f"rotations are not orthonormal (max error {ortho:.2e})")
    _expect(bool(np.all(np.linalg.det(R) > 0.0)), "a rotation has determinant < 0")
    return f"{len(result)} candidate(s), proper rotations, scores in [0, 1]"


def _lm_complete(a: _Adapters) -> str:
    assert a.language_model is not None
    reply = a.call(a.language_model.complete, "Reply with the single word: ok")
    _expect(isinstance(reply, str), f"complete() returned {type(reply).__name__}, expected str")
    return f"{len(reply)} character reply"


def _model_fields(a: _Adapters) -> str:
    m = a.model
    assert m is not None
    _expect(m.footprint_radius_m > 0, f"footprint_radius_m {m.footprint_radius_m} must be > 0")
    _expect(m.gripper_max_width_m > 0, f"gripper_max_width_m {m.gripper_max_width_m} must be > 0")
    cam = m.camera
    _expect(0 < cam.hfov_rad < math.pi and 0 < cam.vfov_rad < math.pi, "camera FOV not in (0, pi)")
    _expect(0 <= cam.min_range_m < cam.max_range_m, "camera range must satisfy 0 <= min < max")
    if m.shell_path is not None:
        _expect(Path(m.shell_path).exists(), f"shell_path {m.shell_path} does not exist")
        DualEllipsoidShell.from_json(Path(m.shell_path))
    return f"{m.name}: footprint {m.footprint_radius_m} m, shell {m.shell_path is not None}"


CHECKS: tuple[tuple[str, str, Callable[[_Adapters], str]], ...] = (
    ("model.fields", "model", _model_fields),
    ("base.pose", "base", _base_pose),
    ("base.navigate_to_current_pose", "base", _base_navigate_here),
    ("base.stop", "base", _base_stop),
    ("arm.gripper", "arm", _arm_gripper),
    ("arm.open_close", "arm", _arm_open_close),
    ("arm.home", "arm", _arm_home),
    ("arm.stop", "arm", _arm_stop),
    ("arm.unreachable_is_a_status", "arm", _arm_unreachable),
    ("perception.observe_types", "perception", _perception_types),
    ("perception.labels_subset", "perception", _perception_labels),
    ("perception.unknown_phrase", "perception", _perception_unknown),
    ("perception.monotonic_time", "perception", _perception_time),
    ("grasps.empty_cloud", "grasps", _grasps_empty),
    ("grasps.box_cloud", "grasps", _grasps_box),
    ("language_model.complete", "language_model", _lm_complete),
)
"""Every check: ``(name, interface, function)``."""


def run_conformance(
    robot_or_adapters: Robot | Mapping[str, Any],
    *,
    language_model: LanguageModel | None = None,
    queries: tuple[str, ...] = ("orange", "bowl"),
    timeout_s: float = 10.0,
) -> ConformanceReport:
    """Check adapters against the contracts of :mod:`anchor.interfaces`.

    Args:
        robot_or_adapters: A :class:`~anchor.interfaces.Robot`, or a mapping with any of the keys
            ``base``, ``arm``, ``perception``, ``grasps``, ``language_model``, ``model``
            (checks of missing adapters are skipped).
        language_model: A language model to check as well.
        queries: Phrases used for the perception checks.
        timeout_s: Per-call timeout [s].

    Returns:
        The report (never raises for adapter misbehaviour).
    """
    if isinstance(robot_or_adapters, Robot):
        r = robot_or_adapters
        parts: dict[str, Any] = {
            "base": r.base,
            "arm": r.arm,
            "perception": r.perception,
            "grasps": r.grasps,
            "model": r.model,
        }
    else:
        parts = dict(robot_or_adapters)
        unknown = set(parts) - {"base", "arm", "perception", "grasps", "language_model", "model"}
        if unknown:
            return ConformanceReport(
                (
                    ConformanceCheck(
                        "setup", "setup", False, f"unknown adapter keys {sorted(unknown)}"
                    ),
                )
            )
    if language_model is not None:
        parts["language_model"] = language_model
    adapters = _Adapters(
        parts.get("base"),
        parts.get("arm"),
        parts.get("perception"),
        parts.get("grasps"),
        parts.get("language_model"),
        parts.get("model"),
        float(timeout_s),
        tuple(queries),
    )
    expected = {
        "base": BaseController,
        "arm": ArmController,
        "perception": Perception,
        "grasps": GraspProposer,
        "language_model": LanguageModel,
        "model": RobotModel,
    }
    out: list[ConformanceCheck] = []
    for key, cls in expected.items():
        value = getattr(adapters, key)
        if value is not None and not isinstance(value, cls):
            out.append(
                ConformanceCheck(
                    f"{key}.type", key, False, f"{type(value).__name__} is not a {cls.__name__}"
                )
            )
            setattr(adapters, key, None)
    for name, interface, fn in CHECKS:
        if getattr(adapters, interface) is None:
            out.append(ConformanceCheck(name, interface, None, f"no {interface} adapter given"))
            continue
        start = time.monotonic()
        try:
            message = fn(adapters)
            passed = True
        except _CheckFailedError as exc:
            message, passed = str(exc), False
        except AnchorError as exc:
            message, passed = f"{type(exc).__name__}: {exc}", False
        except Exception as exc:  # a checked adapter's own bug, reported, not raised
            message, passed = f"{type(exc).__name__}: {exc}", False
        out.append(ConformanceCheck(name, interface, passed, message, time.monotonic() - start))
    return ConformanceReport(tuple(out))
