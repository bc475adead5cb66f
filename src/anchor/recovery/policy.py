"""The minimum-responsible-layer recovery state machine (paper §III-C, Fig. 2C).

States per episode: for every action instance (e.g. ``"(grasp robot orange)"``) a count of L1
attempts since its last success or escalation, and one count of L2 replans. On a failure:

1. a failure whose minimum layer is *terminate* (the target is confirmed missing) stops the episode;
2. a failure whose minimum layer is L2 (target displaced out of the workspace, scene-graph change,
   or ``Failure.escalate``) goes to L2 at once;
3. otherwise L1 (local re-perception, re-alignment when the coordination layer is responsible,
   retry without navigation) while the action has used fewer than ``N`` L1 attempts;
4. the failure after ``N`` L1 attempts escalates to L2 (and resets that action's L1 count);
5. an L2 decision beyond the episode's L2 budget terminates the episode (budget exhausted).

:meth:`RecoveryPolicy.decide` is the driver (bookkeeping, budgets, records); subclasses override
the hook :meth:`RecoveryPolicy.choose`, which can never exceed the budgets. Every decision is a
:class:`RecoveryDecision` kept in :attr:`RecoveryPolicy.history`. :class:`NoRecoveryPolicy` is the
ablation (and the open-loop baseline's behaviour): it terminates on the first anomaly.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from anchor.errors import AnchorConfigError, AnchorValueError
from anchor.recovery.failures import Failure, FailureKind, Layer, RecoveryLayer

__all__ = [
    "NoRecoveryPolicy",
    "RecoveryConfig",
    "RecoveryDecision",
    "RecoveryPolicy",
    "TerminationCause",
]


class TerminationCause(enum.Enum):
    """Why a decision terminates the episode."""

    TARGET_MISSING = "target_missing"
    """Exploration is exhausted and the target was never found."""
    BUDGET_EXHAUSTED = "budget_exhausted"
    """The L2 replan budget is used up."""
    NO_RECOVERY = "no_recovery"
    """The policy does not recover (ablation / open-loop baseline)."""


@dataclass(frozen=True, slots=True)
class RecoveryConfig:
    """Budgets of the recovery state machine."""

    max_l1_attempts: int = 2
    """N: L1 attempts per action instance before escalating to L2 (count)."""
    max_l2_replans: int = 4
    """L2 recovery replans per episode before terminating (count)."""

    def __post_init__(self) -> None:
        if not isinstance(self.max_l1_attempts, int) or self.max_l1_attempts < 0:
            raise AnchorConfigError(
                f"RecoveryConfig.max_l1_attempts must be an int >= 0, got {self.max_l1_attempts!r}"
            )
        if not isinstance(self.max_l2_replans, int) or self.max_l2_replans < 0:
            raise AnchorConfigError(
                f"RecoveryConfig.max_l2_replans must be an int >= 0, got {self.max_l2_replans!r}"
            )


@dataclass(frozen=True, slots=True)
class RecoveryDecision:
    """One decision of the recovery policy (a trace record field)."""

    layer: RecoveryLayer
    """L1, L2 or terminate."""
    attempt: int
    """L1: the action's L1 attempt number (1..N); L2: the episode's replan number; 0 to stop."""
    reason: str
    """Why, in words."""
    action: str = ""
    """The action instance the failure interrupted."""
    failure_kind: FailureKind | None = None
    """The failure decided on (``None`` for a forced escalation without a new failure)."""
    steps: tuple[str, ...] = ()
    """What the layer does, in order: ``reperceive``, ``realign`` or ``disambiguate``, ``retry`` (L1);
    ``refresh_anchors``, ``replan`` (L2)."""
    cause: TerminationCause | None = None
    """Set when ``layer`` is TERMINATE."""

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready mapping."""
        return {
            "layer": self.layer.value,
            "attempt": self.attempt,
            "reason": self.reason,
            "action": self.action,
            "failure_kind": None if self.failure_kind is None else self.failure_kind.value,
            "steps": list(self.steps),
            "cause": None if self.cause is None else self.cause.value,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RecoveryDecision:
        """Inverse of :meth:`to_dict`.

        Raises:
            AnchorValueError: Unknown enum values or missing fields.
        """
        try:
            kind = data.get("failure_kind")
            cause = data.get("cause")
            return cls(
                RecoveryLayer(data["layer"]),
                int(data["attempt"]),
                str(data.get("reason", "")),
                str(data.get("action", "")),
                None if kind is None else FailureKind(kind),
                tuple(str(s) for s in data.get("steps", ())),
                None if cause is None else TerminationCause(cause),
            )
        except (KeyError, ValueError, TypeError) as exc:
            raise AnchorValueError(
                f"not a RecoveryDecision record: {dict(data)!r} ({exc})"
            ) from None


_L2_STEPS = ("refresh_anchors", "replan")


def _l1_steps(failure: Failure) -> tuple[str, ...]:
    if failure.kind is FailureKind.AMBIGUOUS_TARGET:
        return ("reperceive", "disambiguate", "retry")  # a closer look and more frames
    if failure.responsible_layer is Layer.COORDINATION:
        return ("reperceive", "realign", "retry")
    return ("reperceive", "retry")


class RecoveryPolicy:
    """The L1/L2 state machine with budgets (see the module docstring).

    Args:
        config: Budgets (N and the L2 replan budget).
    """

    def __init__(self, config: RecoveryConfig | None = None) -> None:
        self.config = RecoveryConfig() if config is None else config
        if not isinstance(self.config, RecoveryConfig):
            raise AnchorConfigError(f"expected a RecoveryConfig, got {type(config).__name__}")
        self._l1: dict[str, int] = {}
        self._l2 = 0
        self._history: list[RecoveryDecision] = []

    @property
    def hierarchical(self) -> bool:
        """Whether this policy recovers at all (``False`` for the ablation)."""
        return True

    def reset(self) -> None:
        """Forget all counts and history (call at the start of each episode)."""
        self._l1.clear()
        self._l2 = 0
        self._history.clear()

    @property
    def history(self) -> tuple[RecoveryDecision, ...]:
        """Every decision of the current episode, in order."""
        return tuple(self._history)

    def l1_attempts(self, action: str) -> int:
        """L1 attempts used by ``action`` since its last success or escalation."""
        return self._l1.get(action, 0)

    @property
    def l2_replans(self) -> int:
        """L2 replans used in this episode."""
        return self._l2

    def notify_success(self, action: str) -> None:
        """An action succeeded: its L1 count starts again from zero."""
        self._l1.pop(action, None)

    def choose(self, failure: Failure, l1_attempts: int) -> RecoveryLayer:
        """The hook: which layer handles ``failure``, given the action's L1 attempts so far.

        The driver enforces the budgets afterwards: an L1 answer beyond N becomes L2, an L2
        answer beyond the L2 budget terminates. The default is the minimum responsible layer.
        """
        minimum = failure.minimum_recovery
        if minimum is RecoveryLayer.L1 and l1_attempts >= self.config.max_l1_attempts:
            return RecoveryLayer.L2
        return minimum

    def decide(self, failure: Failure) -> RecoveryDecision:
        """Decide how to recover from ``failure`` and record the decision.

        Raises:
            AnchorValueError: ``failure`` is not a :class:`Failure`, or the hook returned
                something other than a :class:`RecoveryLayer`.
        """
        if not isinstance(failure, Failure):
            raise AnchorValueError(f"decide() needs a Failure, got {type(failure).__name__}")
        action = failure.action
        used = self.l1_attempts(action)
        if failure.minimum_recovery is RecoveryLayer.TERMINATE:
            decision = RecoveryDecision(
                RecoveryLayer.TERMINATE,
                0,
                f"{failure.kind.value}: nothing left to recover (e.g. exploration exhausted)",
                action,
                failure.kind,
                (),
                TerminationCause.TARGET_MISSING,
            )
            return self._record(decision)
        layer = self.choose(failure, used)
        if not isinstance(layer, RecoveryLayer):
            raise AnchorValueError(
                f"{type(self).__name__}.choose returned {layer!r}, expected a RecoveryLayer"
            )
        if layer is RecoveryLayer.TERMINATE:
            return self._record(
                RecoveryDecision(
                    RecoveryLayer.TERMINATE,
                    0,
                    f"{failure.kind.value}: policy terminates",
                    action,
                    failure.kind,
                    (),
                    TerminationCause.NO_RECOVERY,
                )
            )
        if layer is RecoveryLayer.L1 and used < self.config.max_l1_attempts:
            self._l1[action] = used + 1
            return self._record(
                RecoveryDecision(
                    RecoveryLayer.L1,
                    used + 1,
                    f"{failure.kind.value} at the {failure.responsible_layer.value} layer: "
                    f"local retry {used + 1}/{self.config.max_l1_attempts}",
                    action,
                    failure.kind,
                    _l1_steps(failure),
                )
            )
        if failure.minimum_recovery is RecoveryLayer.L2:
            why = "evidence says L1 cannot help"
        else:
            why = f"{used} L1 attempt(s) exhausted"
        return self._escalate(action, failure.kind, f"{failure.kind.value}: {why}")

    def escalate(self, action: str, reason: str) -> RecoveryDecision:
        """Force L2 for ``action`` without a new failure.

        Used when, e.g., an L1 retry's preconditions no longer hold in the refreshed state;
        terminates when the L2 budget is used up.
        """
        return self._escalate(action, None, reason)

    def _escalate(self, action: str, kind: FailureKind | None, reason: str) -> RecoveryDecision:
        self._l1.pop(action, None)
        if self._l2 >= self.config.max_l2_replans:
            return self._record(
                RecoveryDecision(
                    RecoveryLayer.TERMINATE,
                    0,
                    f"{reason}; L2 budget of {self.config.max_l2_replans} replans exhausted",
                    action,
                    kind,
                    (),
                    TerminationCause.BUDGET_EXHAUSTED,
                )
            )
        self._l2 += 1
        return self._record(
            RecoveryDecision(RecoveryLayer.L2, self._l2, reason, action, kind, _L2_STEPS)
        )

    def _record(self, decision: RecoveryDecision) -> RecoveryDecision:
        self._history.append(decision)
        return decision


class NoRecoveryPolicy(RecoveryPolicy):
    """The ablation: terminate on the first anomaly, as the open-loop baseline does."""

    @property
    def hierarchical(self) -> bool:
        """Always ``False``."""
        return False

    def choose(self, failure: Failure, l1_attempts: int) -> RecoveryLayer:
        """Always terminate."""
        return RecoveryLayer.TERMINATE

    def escalate(self, action: str, reason: str) -> RecoveryDecision:
        """Terminate instead of escalating."""
        return self._record(
            RecoveryDecision(
                RecoveryLayer.TERMINATE, 0, reason, action, None, (), TerminationCause.NO_RECOVERY
            )
        )
