"""Example 02: instruction -> problem.pddl with ``:init`` = S_t -> Fast Downward plan.

Physically anchored task planning (paper Sec. III-A.3-4, Fig. 3, Algorithm 1 lines 4-6):

1. A problem generator turns the instruction into a :class:`~anchor.planning.TaskSpec` (objects,
   detector phrases, goal; never ``:init``). The offline :class:`TemplateProblemGenerator` is used
   first; then the paper's :class:`LLMProblemGenerator` with a scripted language model standing in
   for an OpenAI-compatible endpoint (swap in :class:`anchor.planning.llm.OpenAIChatModel`).
2. :func:`~anchor.planning.render_problem` writes ``problem.pddl`` whose ``:init`` is S_t.
3. :class:`~anchor.planning.FastDownwardPlanner` (``seq-sat-lama-2011``) returns every candidate
   plan Pi_t found within the budget and the cheapest one pi_t*.
4. Receding horizon: after the "robot" executes the first action we pretend perception confirmed
   its effect, re-plan from the new S_t, and repeat until the goal holds.

Run it with ``python examples/02_plan_from_instruction.py``.
"""

from __future__ import annotations

from anchor.planning import (
    FastDownwardPlanner,
    LLMProblemGenerator,
    PlannedAction,
    TaskSpec,
    TemplateProblemGenerator,
    render_problem,
)
from anchor.predicates import ROBOT, Atom, SymbolicState
from anchor.testing import ScriptedLanguageModel

INSTRUCTION = "put the orange and the apple in the bowl"
"""The task."""

LLM_REPLY = """```pddl
(define (problem fruit-in-bowl)
  (:domain anchor)
  (:objects orange apple - item bowl - container)
  (:goal (and (in orange bowl) (in apple bowl))))
```
```json
{"orange": "orange", "apple": "green apple", "bowl": "white bowl"}
```"""
"""What a language model might answer to the generator's prompt."""


def confirm(state: SymbolicState, action: PlannedAction) -> SymbolicState:
    """S_{t+1} as perception would report it after ``action`` succeeded.

    This mirrors the effects in ``domain.pddl``. On a robot it is never computed: the next S_t
    is re-derived from the sensors (:class:`~anchor.predicates.PredicateEvaluator`).
    """
    atoms = set(state.atoms)
    args = action.args
    if action.name == "obj_find":
        atoms.add(Atom("found", (args[0],)))
    elif action.name == "align":
        atoms = {a for a in atoms if a.predicate not in ("near", "aligned")}
        atoms |= {Atom("near", (ROBOT, args[0])), Atom("aligned", (ROBOT, args[0]))}
    elif action.name == "grasp":
        atoms = {a for a in atoms if not (a.predicate == "in" and a.args[0] == args[0])}
        atoms.discard(Atom("handempty", (ROBOT,)))
        atoms.add(Atom("holding", (ROBOT, args[0])))
    elif action.name == "place":
        atoms.discard(Atom("holding", (ROBOT, args[0])))
        atoms |= {Atom("handempty", (ROBOT,)), Atom("in", (args[0], args[1]))}
    return SymbolicState.from_atoms(atoms, state.t + 1.0)


def main(fast: bool = False) -> list[PlannedAction]:
    """Plan the instruction and run the receding-horizon loop; returns the executed actions.

    Args:
        fast: Use LAMA's first plan only and a short budget (the test suite's setting).
    """
    spec: TaskSpec = TemplateProblemGenerator().generate(INSTRUCTION)
    print("objects:", ", ".join(f"{o.name} ({o.kind}, phrase {o.phrase!r})" for o in spec.objects))
    print("goal:   ", " ".join(str(a) for a in spec.goal_sorted()))

    llm = LLMProblemGenerator(ScriptedLanguageModel([LLM_REPLY]))
    from_llm = llm.generate(INSTRUCTION)
    print("LLM generator phrases:", {o.name: o.phrase for o in from_llm.objects})

    state = SymbolicState.from_atoms(["(handempty robot)"])
    print(render_problem(spec, state).text)

    planner = FastDownwardPlanner(time_budget_s=0.5 if fast else 2.0, anytime=not fast)
    executed: list[PlannedAction] = []
    for cycle in range(20):
        if state.satisfies(spec.goal):
            print(f"goal holds after {cycle} cycles")
            break
        result = planner.plan(spec, state)
        if not result.solved or result.first_action is None:
            raise SystemExit(f"planning failed: {result.status.value} {result.message}")
        costs = [c.cost for c in result.candidates]
        plan = " ".join(str(a) for a in result.plan)
        print(f"cycle {cycle}: cost {result.cost:g} (candidates {costs}) plan {plan}")
        action = result.first_action
        executed.append(action)
        state = confirm(state, action)
    return executed


if __name__ == "__main__":
    main()
