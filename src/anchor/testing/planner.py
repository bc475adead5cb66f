"""An exact in-process planner for the fixed domain: uniform-cost search over ground states.

:class:`BreadthFirstPlanner` implements :meth:`anchor.planning.Planner._solve` by searching the
ground state space of the shipped ``domain.pddl`` (the four actions' preconditions and effects as
written there, costs from :data:`anchor.planning.ACTION_COSTS`). The space is finite, so an
exhausted search *proves* the goal unreachable (``UNSOLVABLE``). It needs no subprocess and
answers in well under a millisecond for household tasks: use it in tests and property checks;
:class:`~anchor.planning.fast_downward.FastDownwardPlanner` stays the planner of record.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Iterator

from anchor.planning.domain import ACTION_COSTS, ROBOT, is_subtype
from anchor.planning.planner import (
    CandidatePlan,
    PlannedAction,
    Planner,
    PlanStatus,
    SearchOutcome,
)
from anchor.planning.render import ProblemText
from anchor.predicates.state import Atom

__all__ = ["BreadthFirstPlanner"]

_State = frozenset[Atom]


class BreadthFirstPlanner(Planner):
    """Cheapest-first search over the fixed domain (exact; proves unsolvability).

    Args:
        max_states: Expansion limit; beyond it the result is ``TIMEOUT``.
        cache_size: Plan-cache capacity (see :class:`~anchor.planning.Planner`).
        validate: Validate plans with unified-planning (off by default: the search is exact).
    """

    def __init__(
        self, *, max_states: int = 200_000, cache_size: int = 256, validate: bool = False
    ) -> None:
        super().__init__(cache_size=cache_size, validate=validate)
        self.max_states = int(max_states)

    @staticmethod
    def _successors(
        state: _State, things: tuple[str, ...], items: tuple[str, ...], containers: tuple[str, ...]
    ) -> Iterator[tuple[PlannedAction, _State]]:
        for o in things:
            if Atom("found", (o,)) not in state:
                yield PlannedAction("obj_find", (o,)), state | {Atom("found", (o,))}
        for o in things:
            if Atom("found", (o,)) in state:
                kept = {
                    a
                    for a in state
                    if not (a.predicate in ("near", "aligned") and a.args[0] == ROBOT)
                }
                new = frozenset(kept | {Atom("near", (ROBOT, o)), Atom("aligned", (ROBOT, o))})
                if new != state:
                    yield PlannedAction("align", (o,)), new
        if Atom("handempty", (ROBOT,)) in state:
            for o in items:
                if Atom("aligned", (ROBOT, o)) in state:
                    kept = {
                        a
                        for a in state
                        if not (a.predicate == "in" and a.args[0] == o)
                        and a != Atom("handempty", (ROBOT,))
                    }
                    yield (
                        PlannedAction("grasp", (o,)),
                        frozenset(kept | {Atom("holding", (ROBOT, o))}),
                    )
        for o in items:
            if Atom("holding", (ROBOT, o)) not in state:
                continue
            for c in containers:
                if Atom("aligned", (ROBOT, c)) in state:
                    kept = set(state) - {Atom("holding", (ROBOT, o))}
                    yield (
                        PlannedAction("place", (o, c)),
                        frozenset(kept | {Atom("in", (o, c)), Atom("handempty", (ROBOT,))}),
                    )

    def _solve(self, problem: ProblemText) -> SearchOutcome:
        start = time.perf_counter()
        things = tuple(sorted(n for n, k in problem.objects if is_subtype(k, "thing")))
        items = tuple(sorted(n for n, k in problem.objects if is_subtype(k, "item")))
        containers = tuple(sorted(n for n, k in problem.objects if is_subtype(k, "container")))
        goal = frozenset(problem.goal)
        init: _State = frozenset(problem.init)
        frontier: list[tuple[int, int, _State, tuple[PlannedAction, ...]]] = [(0, 0, init, ())]
        best: dict[_State, int] = {init: 0}
        counter = 1
        expanded = 0
        while frontier:
            cost, _, state, plan = heapq.heappop(frontier)
            if best.get(state, cost) < cost:
                continue
            if goal <= state:
                elapsed = time.perf_counter() - start
                return SearchOutcome(
                    PlanStatus.SOLVED,
                    (CandidatePlan(plan, float(cost), elapsed),),
                    {"search_s": elapsed},
                    f"{expanded} states expanded",
                )
            expanded += 1
            if expanded > self.max_states:
                return SearchOutcome(
                    PlanStatus.TIMEOUT,
                    (),
                    {"search_s": time.perf_counter() - start},
                    f"expansion limit {self.max_states} reached",
                )
            for action, nxt in self._successors(state, things, items, containers):
                new_cost = cost + ACTION_COSTS[action.name]
                if new_cost < best.get(nxt, 1 << 60):
                    best[nxt] = new_cost
                    heapq.heappush(frontier, (new_cost, counter, nxt, (*plan, action)))
                    counter += 1
        return SearchOutcome(
            PlanStatus.UNSOLVABLE,
            (),
            {"search_s": time.perf_counter() - start},
            f"search space exhausted after {expanded} states: the goal is unreachable from S_t",
        )
