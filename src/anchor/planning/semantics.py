"""The fixed domain's action semantics in Python: successor states and action elimination.

:func:`apply_action` mirrors the four actions of ``domain.pddl`` exactly (a test checks them
against unified-planning's validator); :func:`successors` grounds them over a problem's
objects; :func:`eliminate_redundant_actions` shortens a plan without raising its cost. The
reference search (:mod:`anchor.planning.search`) and the planner driver use them.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator

from anchor.planning.domain import ROBOT
from anchor.planning.plans import PlannedAction
from anchor.planning.render import ProblemText
from anchor.predicates.state import Atom

__all__ = ["State", "apply_action", "eliminate_redundant_actions", "successors"]

State = frozenset[Atom]
"""A ground state: the set of true atoms."""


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
