"""Plan values shared by the planners, the action semantics and the validator.

:class:`PlannedAction` (one ground action), :class:`CandidatePlan`, :class:`SearchOutcome` (what
a backend reports), :class:`PlanCheck` (a validator's verdict) and :class:`PlanStatus`. They sit
below every other planning module, so ``planner``, ``semantics``, ``search`` and ``validate``
import them without importing each other.
"""

from __future__ import annotations

import enum
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from anchor.errors import AnchorParseError
from anchor.planning.domain import ACTION_COSTS
from anchor.planning.render import ProblemText
from anchor.predicates.state import Atom

__all__ = [
    "CandidatePlan",
    "PlanCheck",
    "PlanStatus",
    "PlanValidator",
    "PlannedAction",
    "SearchOutcome",
    "plan_cost",
]

_TOKEN = re.compile(r"^[a-z][a-z0-9_\-]*$")


class PlanStatus(enum.Enum):
    """How a planning call ended."""

    SOLVED = "solved"
    """A plan was found (possibly empty: the goal already holds in S_t)."""
    UNSOLVABLE = "unsolvable"
    """The planner proved that no plan reaches the goal from S_t."""
    TIMEOUT = "timeout"
    """The time budget ran out before any plan was found."""
    ERROR = "error"
    """The backend failed (crash, out of memory, invalid plan); see ``PlanResult.message``."""


@dataclass(frozen=True, slots=True, order=True)
class PlannedAction:
    """One ground action of a plan, e.g. ``(place orange bowl)``."""

    name: str
    """Action name: ``"obj_find"``, ``"align"``, ``"grasp"`` or ``"place"``."""
    args: tuple[str, ...] = ()
    """PDDL object names, in the action's parameter order (the robot is implicit)."""

    @classmethod
    def parse(cls, text: str) -> PlannedAction:
        """Parse one plan line such as ``"(grasp orange)"``.

        Raises:
            AnchorParseError: The line is not a parenthesised action over PDDL names.
        """
        stripped = text.strip()
        if not (stripped.startswith("(") and stripped.endswith(")")):
            raise AnchorParseError(f"plan line {text!r} is not of the form '(action arg ...)'")
        tokens = stripped[1:-1].lower().split()
        if not tokens or not all(_TOKEN.match(t) for t in tokens):
            raise AnchorParseError(f"plan line {text!r} does not name an action over PDDL names")
        return cls(tokens[0], tuple(tokens[1:]))

    def __str__(self) -> str:
        return "(" + " ".join((self.name, *self.args)) + ")"


def plan_cost(actions: tuple[PlannedAction, ...]) -> int:
    """The domain cost of ``actions`` (sum of :data:`~anchor.planning.domain.ACTION_COSTS`)."""
    return sum(ACTION_COSTS[a.name] for a in actions)


@dataclass(frozen=True, slots=True)
class CandidatePlan:
    """One plan the backend found during its time budget (one element of Pi_t)."""

    actions: tuple[PlannedAction, ...]
    """The ground actions in execution order."""
    cost: float
    """Plan cost under the domain's ``total-cost`` metric (effort units)."""
    found_after_s: float | None = None
    """Time from the start of the search until this plan was written [s], if known."""
    source: str = "planner"
    """``"planner"`` for a backend plan, ``"action-elimination"`` for one with its redundant
    actions removed (:func:`~anchor.planning.semantics.eliminate_redundant_actions`)."""


@dataclass(frozen=True, slots=True)
class SearchOutcome:
    """What a backend's :meth:`Planner._solve` reports: status, candidates and timings."""

    status: PlanStatus
    """SOLVED when at least one candidate was found, otherwise why not."""
    candidates: tuple[CandidatePlan, ...] = ()
    """Every plan found, in the order found (anytime search improves them)."""
    timings: Mapping[str, float] = field(default_factory=dict)
    """Backend phases and their durations [s], e.g. ``{"translate_s": ..., "search_s": ...}``."""
    message: str = ""
    """Human-readable detail (exit code, stderr tail, limit hit)."""


@dataclass(frozen=True, slots=True)
class PlanCheck:
    """The verdict of a plan validator on one plan."""

    valid: bool
    """Whether every action is applicable in turn and the goal holds at the end."""
    cost: float | None = None
    """The plan's metric value as the validator computed it, when valid."""
    reason: str = ""
    """Why the plan is invalid (the first inapplicable action, or an unmet goal)."""
    states: tuple[frozenset[Atom], ...] = ()
    """The validator's own states after each action (atoms over the problem's objects), when
    valid and known: lets later cycles reuse this verdict for the plan's suffixes."""


PlanValidator = Callable[[ProblemText, tuple[PlannedAction, ...]], PlanCheck]
"""A function checking a plan against a rendered problem."""
