"""``anchor plan "put the orange in the bowl"``: print ``problem.pddl`` and the plan."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from anchor.errors import AnchorParseError
from anchor.planning.generators import (
    LLMProblemGenerator,
    ProblemGenerator,
    TemplateProblemGenerator,
)
from anchor.planning.render import render_problem
from anchor.predicates.state import Atom, SymbolicState

__all__ = ["add_arguments", "load_state", "run"]

DEFAULT_STATE = ("(handempty robot)",)
"""S_t used when no ``--state`` is given: nothing found yet, the hand empty."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the ``plan`` subcommand's arguments."""
    parser.add_argument("instruction", help='e.g. "put the orange and the apple in the bowl"')
    parser.add_argument(
        "--state",
        type=Path,
        help='JSON file with S_t: {"t": 0.0, "atoms": ["(found orange)", ...]} or a list of '
        "atoms (default: only (handempty robot))",
    )
    parser.add_argument(
        "--llm-base-url",
        help="OpenAI-compatible API root; use the language-model generator instead of templates",
    )
    parser.add_argument("--llm-model", help="model name for --llm-base-url")
    parser.add_argument(
        "--llm-attempts", type=int, default=3, help="replies to try (default: %(default)s)"
    )
    parser.add_argument(
        "--llm-timeout",
        type=float,
        default=60.0,
        help="deadline per language-model request, connect to last byte [s] (default: 60)",
    )
    parser.add_argument(
        "--time-budget", type=float, default=1.0, help="anytime search budget [s] (default: 1.0)"
    )
    parser.add_argument(
        "--first-plan", action="store_true", help="stop at LAMA's first plan (no improvement)"
    )
    parser.add_argument(
        "--planner",
        choices=("fast-downward", "reference"),
        default="fast-downward",
        help="Fast Downward (the planner of record) or the pure-Python uniform-cost reference",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")


def load_state(path: Path) -> SymbolicState:
    """Read S_t from a JSON file (a list of atoms, or an object with ``atoms`` and ``t``).

    Raises:
        AnchorParseError: The file is missing, is not JSON, or holds something else.
    """
    try:
        data: Any = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise AnchorParseError(f"cannot read the state file {str(path)!r}: {exc}") from exc
    t = 0.0
    if isinstance(data, dict):
        t = data.get("t", 0.0)
        data = data.get("atoms")
    if not isinstance(data, list) or not all(isinstance(a, str) for a in data):
        raise AnchorParseError(
            f'state file {str(path)!r} must hold a list of atoms like "(found orange)" '
            'or {"t": 0.0, "atoms": [...]}'
        )
    if not isinstance(t, int | float):
        raise AnchorParseError(f"state file {str(path)!r}: 't' must be a number, got {t!r}")
    return SymbolicState.from_atoms((Atom.parse(a) for a in data), float(t))


def run(args: argparse.Namespace) -> int:
    """Generate the task, render ``problem.pddl`` from S_t, plan, print; 0 when solved."""
    from anchor.planning.fast_downward import FastDownwardPlanner
    from anchor.planning.planner import Planner
    from anchor.planning.search import ReferencePlanner

    generator: ProblemGenerator
    if args.llm_base_url:
        from anchor.planning.llm import OpenAIChatModel

        model = OpenAIChatModel(
            base_url=args.llm_base_url, model=args.llm_model, timeout_s=args.llm_timeout
        )
        generator = LLMProblemGenerator(model, max_attempts=args.llm_attempts)
    else:
        generator = TemplateProblemGenerator()
    spec = generator.generate(args.instruction)
    state = load_state(args.state) if args.state else SymbolicState.from_atoms(DEFAULT_STATE)
    planner: Planner
    if args.planner == "reference":
        planner = ReferencePlanner(validate=True)
    else:
        planner = FastDownwardPlanner(time_budget_s=args.time_budget, anytime=not args.first_plan)
    result = planner.plan(spec, state)
    problem = result.problem or render_problem(spec, state)
    if args.json:
        print(
            json.dumps(
                {
                    "instruction": args.instruction,
                    "objects": [
                        {"name": o.name, "kind": o.kind, "phrase": o.phrase, "region": o.region}
                        for o in spec.objects
                    ],
                    "goal": [str(a) for a in spec.goal_sorted()],
                    "problem": problem.text,
                    "problem_hash": result.problem_hash,
                    "status": result.status.value,
                    "plan": [str(a) for a in result.plan],
                    "cost": result.cost,
                    "candidate_costs": [c.cost for c in result.candidates],
                    "timings": dict(result.timings),
                    "message": result.message,
                },
                indent=2,
            )
        )
    else:
        print(
            "; objects: "
            + ", ".join(
                f"{o.name} = {o.phrase!r} ({o.kind}"
                + (f", from {o.region!r})" if o.region else ")")
                for o in spec.objects
            )
        )
        print(problem.text)
        print(
            f"; status: {result.status.value}" + (f" ({result.message})" if result.message else "")
        )
        if result.solved:
            costs = ", ".join(
                f"{c.cost:g}" + ("*" if c.source != "planner" else "") for c in result.candidates
            )
            print(
                f"; plan cost {result.cost:g} (candidates: {costs}; * = redundant actions removed)"
            )
            for index, action in enumerate(result.plan, 1):
                print(f"{index:2d}. {action}")
    return 0 if result.solved else 1
