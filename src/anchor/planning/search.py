"""A pure-Python reference planner over the fixed domain (tests, doubles and the lower bound).

:class:`ReferencePlanner` grounds the four actions of ``domain.pddl`` over a rendered problem
and runs uniform-cost search (optimal costs: the golden problems' known answers) or greedy
best-first search on the count of unmet goals (a fast first plan). It is *not* the planner of
record - that is Fast Downward - but it needs no binary, so the receding-horizon tests and the
benchmark's lower bound use it. The action semantics mirror ``domain.pddl`` exactly (a test
checks them against unified-planning's validator).
"""

from __future__ import annotations

import heapq
import itertools
import time
from types import MappingProxyType
from typing import Literal

from anchor.errors import AnchorValueError
from anchor.planning.domain import ACTION_COSTS
from anchor.planning.planner import Planner
from anchor.planning.plans import (
    CandidatePlan,
    PlannedAction,
    PlanStatus,
    PlanValidator,
    SearchOutcome,
)
from anchor.planning.render import ProblemText
from anchor.planning.semantics import State, apply_action, eliminate_redundant_actions, successors

__all__ = ["ReferencePlanner", "apply_action", "eliminate_redundant_actions", "successors"]


class ReferencePlanner(Planner):
    """Uniform-cost (optimal) or greedy best-first search over the grounded fixed domain.

    Args:
        strategy: ``"uniform-cost"`` (optimal plans) or ``"greedy"`` (unmet-goal count).
        max_expansions: Give up (TIMEOUT) after this many expanded states.
        cache_size: Plan-cache capacity; 0 disables it.
        validate: Validate the chosen plan with unified-planning.
        validator: A replacement plan validator.
        eliminate_redundant: Also consider each plan with its redundant actions removed.
    """

    def __init__(
        self,
        strategy: Literal["uniform-cost", "greedy"] = "uniform-cost",
        *,
        max_expansions: int = 200_000,
        cache_size: int = 256,
        validate: bool = False,
        validator: PlanValidator | None = None,
        eliminate_redundant: bool = True,
    ) -> None:
        super().__init__(
            cache_size=cache_size,
            validate=validate,
            validator=validator,
            eliminate_redundant=eliminate_redundant,
        )
        if strategy not in ("uniform-cost", "greedy"):
            raise AnchorValueError(f"strategy must be 'uniform-cost' or 'greedy', got {strategy!r}")
        if not isinstance(max_expansions, int) or max_expansions < 1:
            raise AnchorValueError(f"max_expansions must be an int >= 1, got {max_expansions!r}")
        self.strategy = strategy
        self.max_expansions = max_expansions

    def _solve(self, problem: ProblemText) -> SearchOutcome:
        start = time.perf_counter()
        kinds = dict(problem.objects)
        goal = frozenset(problem.goal)
        initial: State = frozenset(problem.init)
        greedy = self.strategy == "greedy"
        tie = itertools.count()
        frontier: list[tuple[float, float, int, State]] = [(0.0, 0.0, next(tie), initial)]
        best_g: dict[State, float] = {initial: 0.0}
        parent: dict[State, tuple[State, PlannedAction] | None] = {initial: None}
        expansions = 0
        while frontier:
            _, g, _, state = heapq.heappop(frontier)
            if not greedy and g > best_g.get(state, float("inf")):
                continue
            if goal <= state:
                actions: list[PlannedAction] = []
                node = parent[state]
                while node is not None:
                    actions.append(node[1])
                    node = parent[node[0]]
                plan = tuple(reversed(actions))
                timings = {"search_s": time.perf_counter() - start}
                return SearchOutcome(
                    PlanStatus.SOLVED,
                    (CandidatePlan(plan, g, time.perf_counter() - start),),
                    MappingProxyType(timings),
                    f"{expansions} expansions",
                )
            expansions += 1
            if expansions > self.max_expansions:
                return SearchOutcome(
                    PlanStatus.TIMEOUT,
                    timings=MappingProxyType({"search_s": time.perf_counter() - start}),
                    message=f"gave up after {self.max_expansions} expansions",
                )
            for action, nxt in successors(state, kinds):
                g2 = g + ACTION_COSTS[action.name]
                if greedy:
                    if nxt in parent:
                        continue
                    priority = float(len(goal - nxt))
                elif g2 >= best_g.get(nxt, float("inf")):
                    continue
                else:
                    priority = g2
                best_g[nxt] = g2
                parent[nxt] = (state, action)
                heapq.heappush(frontier, (priority, g2, next(tie), nxt))
        return SearchOutcome(
            PlanStatus.UNSOLVABLE,
            timings=MappingProxyType({"search_s": time.perf_counter() - start}),
            message=f"state space exhausted after {expansions} expansions",
        )
