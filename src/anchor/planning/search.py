"""A pure-Python reference planner over the fixed domain (tests, doubles and the lower bound).

:class:`ReferencePlanner` grounds the four actions of ``domain.pddl`` over a rendered problem
and runs uniform-cost search (optimal costs: the golden problems' known answers) or greedy
best-first search on the count of unmet goals (a fast first plan). It is *not* the planner of
record - that is Fast Downward - but it needs no binary, so the receding-horizon tests and the
benchmark's lower bound use it. The action semantics mirror ``domain.pddl`` exactly (a test
checks them against unified-planning's validator).
"""

from __future__ import annotations

import functools
import heapq
import itertools
import time
from collections.abc import Iterator
from types import MappingProxyType
from typing import Literal

from anchor.errors import AnchorValueError
from anchor.planning.domain import ACTION_COSTS, ROBOT
from anchor.planning.planner import (
    CandidatePlan,
    PlannedAction,
    Planner,
    PlanStatus,
    PlanValidator,
    SearchOutcome,
)
from anchor.planning.render import ProblemText
from anchor.predicates.state import Atom

__all__ = ["ReferencePlanner", "apply_action", "eliminate_redundant_actions", "successors"]

State = frozenset[Atom]


@functools.lru_cache(maxsize=4096)
def _atom(predicate: str, args: tuple[str, ...]) -> Atom:
    """Interned atoms: building an Atom validates its names, which dominates the search."""
    return Atom(predicate, args)


def apply_action(state: State, action: PlannedAction, kinds: dict[str, str]) -> State | None:
    """The state after ``action`` per ``domain.pddl``, or ``None`` if it is inapplicable."""
    name, args = action.name, action.args
    if name == "obj_find" and len(args) == 1 and args[0] in kinds:
        return state | {_atom("found", args)}
    if name == "align" and len(args) == 1 and args[0] in kinds:
        (target,) = args
        if _atom("found", args) not in state:
            return None
        kept = {
            a for a in state if not (a.predicate in ("near", "aligned") and a.args[1] != target)
        }
        return frozenset(kept | {_atom("near", (ROBOT, target)), _atom("aligned", (ROBOT, target))})
    if name == "grasp" and len(args) == 1 and kinds.get(args[0]) == "item":
        (item,) = args
        if (
            _atom("aligned", (ROBOT, item)) not in state
            or _atom("handempty", (ROBOT,)) not in state
        ):
            return None
        kept = {a for a in state if not (a.predicate == "in" and a.args[0] == item)}
        kept.discard(_atom("handempty", (ROBOT,)))
        return frozenset(kept | {_atom("holding", (ROBOT, item))})
    if (
        name == "place"
        and len(args) == 2
        and kinds.get(args[0]) == "item"
        and kinds.get(args[1]) == "container"
    ):
        item, container = args
        holding = _atom("holding", (ROBOT, item))
        if holding not in state or _atom("aligned", (ROBOT, container)) not in state:
            return None
        return (state - {holding}) | {_atom("in", args), _atom("handempty", (ROBOT,))}
    return None


def successors(state: State, kinds: dict[str, str]) -> Iterator[tuple[PlannedAction, State]]:
    """Every applicable ground action in ``state`` and the state it leads to."""
    names = sorted(kinds)
    items = [n for n in names if kinds[n] == "item"]
    containers = [n for n in names if kinds[n] == "container"]
    candidates: list[PlannedAction] = [PlannedAction("obj_find", (n,)) for n in names]
    candidates += [PlannedAction("align", (n,)) for n in names]
    candidates += [PlannedAction("grasp", (i,)) for i in items]
    candidates += [PlannedAction("place", (i, c)) for i in items for c in containers]
    for action in candidates:
        nxt = apply_action(state, action, kinds)
        if nxt is not None and nxt != state:
            yield action, nxt


def eliminate_redundant_actions(
    problem: ProblemText, actions: tuple[PlannedAction, ...]
) -> tuple[PlannedAction, ...]:
    """Greedy action elimination: drop every action the plan still reaches the goal without.

    For each position in turn, the action there is removed together with any later action that
    becomes inapplicable; if the rest still reaches the goal the shorter plan is kept (Nakhost
    and Mueller, "Action elimination and plan neighborhood graph search", ICAPS 2010). Removing
    actions never raises the cost. A plan that does not execute is returned unchanged.
    """
    kinds = dict(problem.objects)
    goal = frozenset(problem.goal)
    plan = list(actions)
    prefix_state: State = frozenset(problem.init)
    index = 0
    while index < len(plan):
        state: State | None = prefix_state
        kept: list[PlannedAction] = []
        for action in plan[index + 1 :]:
            nxt = apply_action(state, action, kinds) if state is not None else None
            if nxt is not None:
                kept.append(action)
                state = nxt
        if state is not None and goal <= state and len(kept) < len(plan) - index:
            plan = plan[:index] + kept
            continue
        step = apply_action(prefix_state, plan[index], kinds)
        if step is None:
            return actions
        prefix_state = step
        index += 1
    return tuple(plan) if goal <= prefix_state else actions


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
