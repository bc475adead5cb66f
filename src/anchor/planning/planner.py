"""The planner interface, its results and the plan cache (paper Algorithm 1, lines 4-6).

:class:`Planner.plan` is the driver users never override: it checks its inputs, renders
``problem.pddl`` from the task and S_t, answers from the cache when S_t is unchanged, calls the
one hook :meth:`Planner._solve`, adds each of the cheapest candidates with its redundant actions
removed (greedy action elimination), picks the minimum-cost candidate (line 6), validates it
with unified-planning's sequential plan validator and caches the result. A plan whose suffix the
validator already checked from exactly this S_t (the usual receding-horizon case: the first
action went as predicted) reuses that verdict instead of being simulated again.
"""

from __future__ import annotations

import abc
import threading
import time
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType

from anchor.errors import AnchorError, AnchorPlanningError, AnchorTypeError
from anchor.planning.domain import ACTION_COSTS, ACTIONS
from anchor.planning.plans import (
    CandidatePlan,
    PlanCheck,
    PlannedAction,
    PlanStatus,
    PlanValidator,
    SearchOutcome,
    plan_cost,
)
from anchor.planning.render import ProblemText, render_problem
from anchor.planning.semantics import eliminate_redundant_actions
from anchor.planning.spec import TaskSpec
from anchor.planning.validate import validate_plan
from anchor.predicates.state import Atom, SymbolicState

__all__ = [
    "CandidatePlan",
    "PlanCheck",
    "PlanResult",
    "PlanStatus",
    "PlannedAction",
    "Planner",
    "SearchOutcome",
    "plan_cost",
]


@dataclass(frozen=True, slots=True)
class PlanResult:
    """The outcome of one planning call (paper Algorithm 1, lines 5-6)."""

    status: PlanStatus
    """How the call ended."""
    plan: tuple[PlannedAction, ...] = ()
    """The chosen (minimum-cost, validated) plan pi_t*; empty unless SOLVED."""
    cost: float | None = None
    """Cost of ``plan`` (effort units); ``None`` unless SOLVED."""
    candidates: tuple[CandidatePlan, ...] = ()
    """All candidate plans Pi_t found, with their costs, in the order found."""
    timings: Mapping[str, float] = field(default_factory=dict)
    """Phase durations [s]: ``render_s``, backend phases, ``validate_s``, ``total_s``."""
    problem_hash: str = ""
    """SHA-256 of the rendered ``problem.pddl`` (the cache key)."""
    from_cache: bool = False
    """Whether this result was answered from the plan cache (S_t unchanged); ``timings`` are
    then those of the original computation."""
    message: str = ""
    """Human-readable detail on failure."""
    problem: ProblemText | None = field(default=None, repr=False)
    """The rendered problem the plan was made for."""

    @property
    def solved(self) -> bool:
        """Whether a plan was found."""
        return self.status is PlanStatus.SOLVED

    @property
    def first_action(self) -> PlannedAction | None:
        """The action receding-horizon execution dispatches, or ``None`` for an empty plan."""
        return self.plan[0] if self.plan else None


class Planner(abc.ABC):
    """Plans from a task and S_t; subclasses implement only :meth:`_solve`.

    Args:
        cache_size: How many distinct problems (by hash) to remember; 0 disables the cache.
        validate: Check the chosen plan with unified-planning's sequential plan validator.
        validator: A replacement validator (tests); defaults to
            :func:`anchor.planning.validate.validate_plan`.
        eliminate_redundant: Also consider each candidate with its redundant actions removed
            (greedy action elimination); the chosen plan is validated either way.
    """

    def __init__(
        self,
        *,
        cache_size: int = 256,
        validate: bool = True,
        validator: PlanValidator | None = None,
        eliminate_redundant: bool = True,
    ) -> None:
        if not isinstance(cache_size, int) or cache_size < 0:
            raise AnchorTypeError(f"cache_size must be an int >= 0, got {cache_size!r}")
        self._cache_size = cache_size
        self._cache: OrderedDict[str, PlanResult] = OrderedDict()
        self._cache_lock = threading.Lock()
        self._validate = validate
        self._validator = validator
        self._eliminate = bool(eliminate_redundant)
        self._validated: dict[
            tuple[tuple[tuple[str, str], ...], tuple[Atom, ...], frozenset[Atom]],
            tuple[tuple[PlannedAction, ...], float],
        ] = {}
        self.validations_reused = 0
        """How many chosen plans were accepted as the validated suffix of an earlier plan."""
        self.cache_hits = 0
        """How many calls were answered from the cache."""
        self.cache_misses = 0
        """How many calls ran the backend (or found the goal already satisfied)."""

    def plan(self, spec: TaskSpec, state: SymbolicState) -> PlanResult:
        """Plan from S_t to the task's goal and return the minimum-cost validated plan.

        Args:
            spec: The task (objects, goal).
            state: The current symbolic state S_t.

        Returns:
            The result; expected failures (unsolvable, timeout, backend error) are statuses.

        Raises:
            AnchorTypeError: ``spec`` or ``state`` has the wrong type.
            AnchorValueError: S_t holds an ill-typed atom over the task's objects.
            AnchorPlanningError: The backend is not installed or cannot be started.
        """
        start = time.perf_counter()
        problem = render_problem(spec, state)
        render_s = time.perf_counter() - start
        if self._cache_size:
            with self._cache_lock:
                hit = self._cache.get(problem.hash)
                if hit is not None:
                    self._cache.move_to_end(problem.hash)
                    self.cache_hits += 1
            if hit is not None:
                return hit
        self.cache_misses += 1
        if state.satisfies(spec.goal):
            result = PlanResult(
                PlanStatus.SOLVED,
                (),
                0.0,
                (CandidatePlan((), 0.0, 0.0),),
                MappingProxyType({"render_s": render_s, "total_s": time.perf_counter() - start}),
                problem.hash,
                message="the goal already holds in S_t",
                problem=problem,
            )
        else:
            result = self._plan_uncached(problem, start, render_s)
        self._store(result)
        return result

    def _plan_uncached(self, problem: ProblemText, start: float, render_s: float) -> PlanResult:
        try:
            outcome = self._solve(problem)
        except AnchorPlanningError:
            raise
        except AnchorError as exc:
            outcome = SearchOutcome(PlanStatus.ERROR, message=f"{type(exc).__name__}: {exc}")
        except Exception as exc:  # a backend bug must not escape as a foreign exception type
            raise AnchorPlanningError(
                f"planner backend {type(self).__name__} raised {type(exc).__name__}: {exc}"
            ) from exc
        if not isinstance(outcome, SearchOutcome):
            raise AnchorPlanningError(
                f"{type(self).__name__}._solve must return a SearchOutcome, got {outcome!r}"
            )
        timings = {"render_s": render_s, **outcome.timings}
        status, message = outcome.status, outcome.message
        chosen: CandidatePlan | None = None
        cost: float | None = None
        candidates = outcome.candidates
        if candidates and self._eliminate:
            t0 = time.perf_counter()
            candidates = self._with_eliminations(problem, candidates)
            timings["eliminate_s"] = time.perf_counter() - t0
        if candidates:
            t0 = time.perf_counter()
            chosen, cost, reason = self._choose(problem, candidates)
            timings["validate_s"] = time.perf_counter() - t0
            if chosen is None:
                status, message = PlanStatus.ERROR, f"no candidate plan validated: {reason}"
            else:
                status = PlanStatus.SOLVED
        elif status is PlanStatus.SOLVED:
            status, message = PlanStatus.ERROR, "backend reported SOLVED without a plan"
        timings["total_s"] = time.perf_counter() - start
        return PlanResult(
            status,
            chosen.actions if chosen is not None else (),
            cost,
            candidates,
            MappingProxyType(timings),
            problem.hash,
            False,
            message,
            problem,
        )

    @staticmethod
    def _with_eliminations(
        problem: ProblemText, candidates: tuple[CandidatePlan, ...]
    ) -> tuple[CandidatePlan, ...]:
        """The candidates plus the three cheapest without their redundant actions (if shorter)."""
        extra: list[CandidatePlan] = []
        seen = {c.actions for c in candidates}
        for candidate in sorted(candidates, key=lambda c: c.cost)[:3]:
            if any(a.name not in ACTIONS for a in candidate.actions):
                continue
            reduced = eliminate_redundant_actions(problem, candidate.actions)
            if reduced not in seen:
                seen.add(reduced)
                extra.append(
                    CandidatePlan(
                        reduced,
                        float(plan_cost(reduced)),
                        candidate.found_after_s,
                        "action-elimination",
                    )
                )
        return candidates + tuple(extra)

    def _choose(
        self, problem: ProblemText, candidates: tuple[CandidatePlan, ...]
    ) -> tuple[CandidatePlan | None, float | None, str]:
        """The cheapest candidate that validates (ties: the earliest found), its cost, why not."""
        reasons: list[str] = []
        for candidate in sorted(candidates, key=lambda c: c.cost):
            unknown = [a for a in candidate.actions if a.name not in ACTIONS]
            if unknown:
                reasons.append(f"unknown action {unknown[0]}")
                continue
            if not self._validate:
                return candidate, float(plan_cost(candidate.actions)), ""
            key = (problem.objects, problem.goal, frozenset(problem.init))
            with self._cache_lock:
                known = self._validated.get(key)
            if known is not None and known[0] == candidate.actions:
                self.validations_reused += 1
                return candidate, known[1], ""
            check = self._validator_fn()(problem, candidate.actions)
            if check.valid:
                cost = check.cost if check.cost is not None else float(plan_cost(candidate.actions))
                self._remember_suffixes(problem, candidate.actions, cost, check.states)
                return candidate, cost, ""
            reasons.append(check.reason)
        return None, None, "; ".join(reasons)

    def _remember_suffixes(
        self,
        problem: ProblemText,
        actions: tuple[PlannedAction, ...],
        cost: float,
        states: tuple[frozenset[Atom], ...],
    ) -> None:
        """Record that ``actions[i:]`` is valid from the validator's state after ``actions[:i]``.

        The validator established exactly that while checking ``actions``; when a later cycle's
        S_t equals one of those states and the planner returns the matching suffix, the verdict
        is reused instead of simulating the same actions again.
        """
        if len(states) != len(actions):
            return
        with self._cache_lock:
            for i in range(1, len(actions)):
                cost -= ACTION_COSTS[actions[i - 1].name]
                key = (problem.objects, problem.goal, states[i - 1])
                self._validated[key] = (actions[i:], cost)
            while len(self._validated) > 64 * max(self._cache_size, 1):
                self._validated.pop(next(iter(self._validated)))

    def _validator_fn(self) -> PlanValidator:
        if self._validator is None:
            self._validator = validate_plan
        return self._validator

    def _store(self, result: PlanResult) -> None:
        if not self._cache_size or result.status not in (PlanStatus.SOLVED, PlanStatus.UNSOLVABLE):
            return
        cached = replace(result, from_cache=True)
        with self._cache_lock:
            self._cache[result.problem_hash] = cached
            self._cache.move_to_end(result.problem_hash)
            while len(self._cache) > self._cache_size:
                self._cache.popitem(last=False)

    def clear_cache(self) -> None:
        """Forget every cached result and validated suffix (e.g. after changing settings)."""
        with self._cache_lock:
            self._cache.clear()
            self._validated.clear()

    @abc.abstractmethod
    def _solve(self, problem: ProblemText) -> SearchOutcome:
        """Search for plans for ``problem`` (the one hook a backend implements).

        Args:
            problem: The rendered problem; ``problem.text`` is valid PDDL over the fixed domain.

        Returns:
            The status, every candidate plan found (in order) and phase timings.

        Raises:
            AnchorPlanningError: The backend is missing or cannot be started.
        """
