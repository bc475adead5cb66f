"""Typed failures and their attribution to the minimum responsible layer (paper §III-C).

A primitive that detects an anomaly returns a :class:`Failure`: what went wrong
(:class:`FailureKind`), the system layer responsible for it (:class:`Layer`), the measured evidence
and the action it interrupted. :data:`ATTRIBUTION` is the table from detected signals to that layer
and to the lowest recovery layer that can help (:class:`RecoveryLayer`); the recovery policy
(:mod:`anchor.recovery.policy`) starts there and escalates only when it must.

Attribution table (signal -> kind -> responsible layer -> minimum recovery layer):

======================================================  =======================  ============  =====
Detected signal                                         FailureKind              Layer         Min.
======================================================  =======================  ============  =====
no detection of the target at the expected anchor x̂_o   TARGET_NOT_DETECTED      perception    L1
target track unstable (seen in < k of m frames)         UNSTABLE_SEGMENTATION    perception    L1
a second track answers the phrase, close confidence     AMBIGUOUS_TARGET         perception    L1
target re-anchored far from x̂_o (beyond the workspace)   TARGET_DISPLACED         perception    L2
container moved, or object gone from an emptied region  SCENE_CHANGED            perception    L2
every frontier explored, target never stable            TARGET_MISSING           perception    stop
base refiner found no feasible pose                     NO_FEASIBLE_BASE_POSE    coordination  L1
target outside the shell after the align motion         TARGET_OUTSIDE_SHELL     coordination  L1
no IK solution for the selected grasp / drop pose       IK_INFEASIBLE            coordination  L1
no temporally consistent grasp candidate                NO_GRASP_CANDIDATE       coordination  L1
gripper closed to ~0 width at low current               EMPTY_GRASP              execution     L1
current dropped below threshold while holding           SLIP                     execution     L1
``in`` not re-anchored after release                    PLACEMENT_MISS           execution     L1
controller reported UNREACHABLE / ABORTED / ERROR       MOTION_FAILED            execution     L1
motion or adapter call exceeded its timeout             TIMEOUT                  execution     L1
motion stopped by contact                               COLLISION                execution     L1
adapter raised an exception                             ADAPTER_ERROR            execution     L1
======================================================  =======================  ============  =====

L1 (manipulation level) re-perceives locally, re-aligns when the coordination layer is
responsible (disambiguates with a closer look and more frames after AMBIGUOUS_TARGET; a second
ambiguous verdict escalates), and retries the same action without re-navigating; L2 (task level) refreshes A_t and
replans; "stop" terminates the episode (the target is confirmed missing).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from anchor.errors import AnchorValueError

__all__ = [
    "ATTRIBUTION",
    "Attribution",
    "Failure",
    "FailureKind",
    "Layer",
    "RecoveryLayer",
    "attribute",
]


class Layer(enum.Enum):
    """The system layer responsible for a failure (paper §III-C)."""

    PERCEPTION = "perception"
    """Detection, segmentation, tracking, the scene graph."""
    COORDINATION = "coordination"
    """Base-arm coordination: base pose, reachability shell, inverse kinematics."""
    EXECUTION = "execution"
    """Low-level execution: gripper, arm and base controllers, adapters."""


class RecoveryLayer(enum.Enum):
    """Where a recovery decision acts."""

    L1 = "L1"
    """Manipulation level: local re-perception (+ re-alignment), retry the action, no navigation."""
    L2 = "L2"
    """Task level: refresh A_t, update the PDDL state, replan."""
    TERMINATE = "terminate"
    """Stop the episode."""


class FailureKind(enum.Enum):
    """What went wrong; see the module docstring for the signal behind each kind."""

    TARGET_NOT_DETECTED = "target_not_detected"
    """The target was not detected at its expected anchor."""
    UNSTABLE_SEGMENTATION = "unstable_segmentation"
    """The target's segmentation is not stable over recent frames."""
    AMBIGUOUS_TARGET = "ambiguous_target"
    """Several objects answer the target phrase with similar confidence."""
    TARGET_DISPLACED = "target_displaced"
    """The target moved away from its expected anchor, out of the local workspace."""
    SCENE_CHANGED = "scene_changed"
    """The scene graph changed in a way that invalidates the current plan."""
    TARGET_MISSING = "target_missing"
    """Exploration is exhausted and the target was never stably detected."""
    NO_FEASIBLE_BASE_POSE = "no_feasible_base_pose"
    """The base-pose refiner found no collision-free pose with the target in the shell."""
    TARGET_OUTSIDE_SHELL = "target_outside_shell"
    """After the align motion the target is not inside the reachability shell."""
    IK_INFEASIBLE = "ik_infeasible"
    """No inverse-kinematics solution for the selected end-effector pose."""
    NO_GRASP_CANDIDATE = "no_grasp_candidate"
    """No grasp candidate survived temporal matching, the tilt penalty and the IK check."""
    EMPTY_GRASP = "empty_grasp"
    """The gripper closed on nothing (width ~ 0, low current)."""
    SLIP = "slip"
    """The held object slipped (current drop while holding)."""
    PLACEMENT_MISS = "placement_miss"
    """After release the object is not re-anchored inside the container."""
    MOTION_FAILED = "motion_failed"
    """A base or arm motion ended UNREACHABLE, ABORTED or ERROR."""
    TIMEOUT = "timeout"
    """A motion or an adapter call did not finish within its timeout."""
    COLLISION = "collision"
    """A motion was stopped by contact."""
    ADAPTER_ERROR = "adapter_error"
    """A user adapter raised an exception (wrapped, never leaked)."""


@dataclass(frozen=True, slots=True)
class Attribution:
    """One row of the attribution table."""

    layer: Layer
    """The responsible system layer."""
    minimum: RecoveryLayer
    """The lowest recovery layer that can help."""
    signal: str
    """The detected signal, in words."""


ATTRIBUTION: Mapping[FailureKind, Attribution] = MappingProxyType(
    {
        FailureKind.TARGET_NOT_DETECTED: Attribution(
            Layer.PERCEPTION, RecoveryLayer.L1, "no detection of the target at the expected anchor"
        ),
        FailureKind.UNSTABLE_SEGMENTATION: Attribution(
            Layer.PERCEPTION, RecoveryLayer.L1, "target track seen in too few recent frames"
        ),
        FailureKind.AMBIGUOUS_TARGET: Attribution(
            Layer.PERCEPTION,
            RecoveryLayer.L1,
            "a second track answers the phrase, close confidence",
        ),
        FailureKind.TARGET_DISPLACED: Attribution(
            Layer.PERCEPTION, RecoveryLayer.L2, "target re-anchored far from its expected anchor"
        ),
        FailureKind.SCENE_CHANGED: Attribution(
            Layer.PERCEPTION,
            RecoveryLayer.L2,
            "scene graph changed: container moved, or object gone from an emptied region",
        ),
        FailureKind.TARGET_MISSING: Attribution(
            Layer.PERCEPTION, RecoveryLayer.TERMINATE, "every frontier explored, target not found"
        ),
        FailureKind.NO_FEASIBLE_BASE_POSE: Attribution(
            Layer.COORDINATION, RecoveryLayer.L1, "base refiner found no feasible pose"
        ),
        FailureKind.TARGET_OUTSIDE_SHELL: Attribution(
            Layer.COORDINATION, RecoveryLayer.L1, "target outside the shell after align"
        ),
        FailureKind.IK_INFEASIBLE: Attribution(
            Layer.COORDINATION, RecoveryLayer.L1, "no IK solution for the end-effector pose"
        ),
        FailureKind.NO_GRASP_CANDIDATE: Attribution(
            Layer.COORDINATION, RecoveryLayer.L1, "no consistent, reachable grasp candidate"
        ),
        FailureKind.EMPTY_GRASP: Attribution(
            Layer.EXECUTION, RecoveryLayer.L1, "gripper closed at ~0 width and low current"
        ),
        FailureKind.SLIP: Attribution(
            Layer.EXECUTION, RecoveryLayer.L1, "gripper current dropped while holding"
        ),
        FailureKind.PLACEMENT_MISS: Attribution(
            Layer.EXECUTION, RecoveryLayer.L1, "`in` not re-anchored after release"
        ),
        FailureKind.MOTION_FAILED: Attribution(
            Layer.EXECUTION, RecoveryLayer.L1, "controller reported unreachable/aborted/error"
        ),
        FailureKind.TIMEOUT: Attribution(
            Layer.EXECUTION, RecoveryLayer.L1, "motion or adapter call exceeded its timeout"
        ),
        FailureKind.COLLISION: Attribution(
            Layer.EXECUTION, RecoveryLayer.L1, "motion stopped by contact"
        ),
        FailureKind.ADAPTER_ERROR: Attribution(
            Layer.EXECUTION, RecoveryLayer.L1, "adapter raised an exception"
        ),
    }
)
"""The attribution table: every :class:`FailureKind` to its layer and minimum recovery layer."""


def attribute(kind: FailureKind) -> Attribution:
    """The attribution-table row for ``kind``.

    Raises:
        AnchorValueError: ``kind`` is not a :class:`FailureKind`.
    """
    if not isinstance(kind, FailureKind):
        raise AnchorValueError(
            f"expected a FailureKind, got {kind!r}; valid: {[k.value for k in FailureKind]}"
        )
    return ATTRIBUTION[kind]


def _jsonable(value: Any) -> Any:
    if isinstance(value, bool | int | str) or value is None:
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else str(value)
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if hasattr(value, "tolist"):
        return _jsonable(value.tolist())
    if isinstance(value, enum.Enum):
        return value.value
    return str(value)


@dataclass(frozen=True, slots=True)
class Failure:
    """A detected anomaly: what, where it is attributed, the evidence and the interrupted action."""

    kind: FailureKind
    """What went wrong."""
    action: str = ""
    """The interrupted action, e.g. ``"(grasp robot orange)"`` (empty when between actions)."""
    evidence: Mapping[str, Any] = field(default_factory=dict)
    """Measured values behind the detection (JSON-serialisable, e.g. ``{"width_m": 0.001}``)."""
    message: str = ""
    """Human-readable detail."""
    time: float = 0.0
    """Robot time of the detection [s]."""
    layer: Layer | None = None
    """Responsible layer; ``None`` takes the attribution table's entry."""
    escalate: bool = False
    """Evidence says L1 cannot help (e.g. the target left the workspace): go to L2 at once."""

    def __post_init__(self) -> None:
        row = attribute(self.kind)
        if self.layer is None:
            object.__setattr__(self, "layer", row.layer)
        elif not isinstance(self.layer, Layer):
            raise AnchorValueError(f"Failure.layer must be a Layer, got {self.layer!r}")
        if not math.isfinite(self.time):
            raise AnchorValueError(f"Failure.time must be finite, got {self.time}")
        object.__setattr__(self, "evidence", MappingProxyType(_jsonable(dict(self.evidence))))

    @property
    def responsible_layer(self) -> Layer:
        """The responsible layer (never ``None`` after construction)."""
        return self.layer if self.layer is not None else attribute(self.kind).layer

    @property
    def minimum_recovery(self) -> RecoveryLayer:
        """The lowest recovery layer that can help, given the table and ``escalate``."""
        row = attribute(self.kind)
        if self.escalate and row.minimum is RecoveryLayer.L1:
            return RecoveryLayer.L2
        return row.minimum

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready mapping."""
        return {
            "kind": self.kind.value,
            "layer": self.responsible_layer.value,
            "action": self.action,
            "evidence": dict(self.evidence),
            "message": self.message,
            "time": self.time,
            "escalate": self.escalate,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Failure:
        """Inverse of :meth:`to_dict`.

        Raises:
            AnchorValueError: An unknown kind or layer, or a missing field.
        """
        try:
            kind = FailureKind(data["kind"])
            layer = Layer(data["layer"]) if data.get("layer") is not None else None
        except (KeyError, ValueError) as exc:
            raise AnchorValueError(f"not a Failure record: {dict(data)!r} ({exc})") from None
        return cls(
            kind,
            str(data.get("action", "")),
            dict(data.get("evidence", {})),
            str(data.get("message", "")),
            float(data.get("time", 0.0)),
            layer,
            bool(data.get("escalate", False)),
        )
