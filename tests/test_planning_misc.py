"""Cross-checks: reference semantics vs unified-planning, render/parse round trip, CLI, deps."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anchor.errors import AnchorDependencyError, AnchorParseError
from anchor.planning import (
    PlannedAction,
    ProblemValidationError,
    TaskObject,
    TaskSpec,
    parse_problem_reply,
    render_problem,
)
from anchor.planning import command as plan_command
from anchor.planning.search import apply_action
from anchor.planning.validate import goal_sense_violations
from anchor.predicates.state import Atom, SymbolicState

OBJECTS = (
    TaskObject("orange", "item", "orange"),
    TaskObject("apple", "item", "apple"),
    TaskObject("bowl", "container", "bowl"),
    TaskObject("box", "container", "box"),
)
KINDS = {o.name: o.kind for o in OBJECTS}
NAMES = sorted(KINDS)
ACTIONS = (
    [PlannedAction("obj_find", (n,)) for n in NAMES]
    + [PlannedAction("align", (n,)) for n in NAMES]
    + [PlannedAction("grasp", (n,)) for n in ("apple", "orange")]
    + [PlannedAction("place", (i, c)) for i in ("apple", "orange") for c in ("bowl", "box")]
)
INIT_ATOMS = [Atom("found", (n,)) for n in NAMES] + [
    Atom("handempty", ("robot",)),
    Atom("aligned", ("robot", "orange")),
    Atom("near", ("robot", "orange")),
    Atom("near", ("robot", "bowl")),
    Atom("in", ("apple", "box")),
    Atom("holding", ("robot", "apple")),
]


def _ground_atoms() -> list[Atom]:
    from itertools import product

    from anchor.planning import PREDICATES
    from anchor.planning.domain import is_subtype

    typed = {**KINDS, "robot": "agent"}
    atoms = []
    for predicate, signature in PREDICATES.items():
        choices = [[n for n, k in typed.items() if is_subtype(k, t)] for t in signature]
        atoms += [Atom(predicate, args) for args in product(*choices)]
    return atoms


GROUND = _ground_atoms()


@settings(max_examples=12, deadline=None)
@given(
    st.lists(st.sampled_from(INIT_ATOMS), unique=True),
    st.lists(st.sampled_from(ACTIONS), min_size=1, max_size=8),
)
def test_reference_semantics_agree_with_unified_planning(
    init: list[Atom], actions: list[PlannedAction]
) -> None:
    from unified_planning.shortcuts import SequentialSimulator

    from anchor.planning.validate import up_problem

    spec = TaskSpec(OBJECTS, frozenset({Atom("found", ("bowl",))}))
    problem = render_problem(spec, SymbolicState.from_atoms(init))
    up, objects = up_problem(problem)
    fluents = {a: up.fluent(a.predicate)(*(objects[x] for x in a.args)) for a in GROUND}
    with SequentialSimulator(up) as simulator:
        up_state = simulator.get_initial_state()
        state = frozenset(problem.init)
        for action in actions:
            up_action, params = up.action(action.name), [objects[x] for x in action.args]
            nxt = apply_action(state, action, KINDS)
            assert simulator.is_applicable(up_state, up_action, params) == (nxt is not None), action
            if nxt is None:
                break
            up_state = simulator.apply(up_state, up_action, params)
            state = nxt
            up_atoms = {
                a for a, f in fluents.items() if up_state.get_value(f).bool_constant_value()
            }
            assert up_atoms == set(state), action


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.sampled_from(
            [
                "in orange bowl",
                "in apple box",
                "found bowl",
                "holding robot orange",
                "aligned robot box",
            ]
        ),
        min_size=1,
        unique=True,
    )
)
def test_rendered_problem_reads_back_as_the_same_spec(goal: list[str]) -> None:
    spec = TaskSpec(OBJECTS, frozenset(Atom.parse(g) for g in goal))
    problem = render_problem(
        spec, SymbolicState.from_atoms(["(handempty robot)", "(found orange)"])
    )
    if goal_sense_violations(spec):  # well-formed but meaningless goals are refused as such
        with pytest.raises(ProblemValidationError) as info:
            parse_problem_reply(problem.text)
        assert list(info.value.violations) == goal_sense_violations(spec)
        return
    again = parse_problem_reply(problem.text)
    assert again.goal == spec.goal
    assert {(o.name, o.kind) for o in again.objects} == {(o.name, o.kind) for o in spec.objects}


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    plan_command.add_arguments(parser)
    return parser.parse_args(list(argv))


def test_cli_prints_problem_and_plan(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert plan_command.run(_args("put the orange and the apple in the bowl")) == 0
    out = capsys.readouterr().out
    assert "(:goal (and" in out and "(in apple bowl)" in out and "plan cost 32" in out
    assert out.count("(place ") == 2
    state = tmp_path / "state.json"
    state.write_text(
        json.dumps(
            {"t": 3.0, "atoms": ["(handempty robot)", "(found orange)", "(aligned robot orange)"]}
        )
    )
    assert plan_command.run(_args("pick up the orange", "--state", str(state), "--json")) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["plan"] == ["(grasp orange)"] and data["cost"] == 2 and data["status"] == "solved"
    assert "(aligned robot orange)" in data["problem"]
    assert (
        plan_command.run(
            _args("pick up the orange", "--planner", "reference", "--state", str(state))
        )
        == 0
    )


def test_cli_bad_inputs(tmp_path: Path) -> None:
    with pytest.raises(AnchorParseError, match="LLMProblemGenerator"):
        plan_command.run(_args("dance with the broom"))
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(AnchorParseError, match="cannot read the state file"):
        plan_command.run(_args("put the orange in the bowl", "--state", str(bad)))
    bad.write_text(json.dumps({"atoms": [1, 2]}))
    with pytest.raises(AnchorParseError, match="list of atoms"):
        plan_command.run(_args("put the orange in the bowl", "--state", str(bad)))
    with pytest.raises(AnchorParseError, match="cannot read"):
        plan_command.run(
            _args("put the orange in the bowl", "--state", str(tmp_path / "missing.json"))
        )


def test_unsolvable_cli_exit_code(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    state = tmp_path / "state.json"
    state.write_text(json.dumps(["(holding robot orange)"]))  # hand full, no handempty: no grasp
    assert plan_command.run(_args("pick up the apple", "--state", str(state))) == 1
    assert "status: unsolvable" in capsys.readouterr().out


def test_missing_fast_downward_names_the_package(monkeypatch: pytest.MonkeyPatch) -> None:
    import importlib.util

    from anchor.planning import fast_downward

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name == "up_fast_downward" else real(name, *a),
    )
    with pytest.raises(AnchorDependencyError, match="pip install up-fast-downward"):
        fast_downward.default_downward_binary()
    monkeypatch.setattr(
        fast_downward.importlib,
        "import_module",
        lambda name: (_ for _ in ()).throw(ImportError(name)),
    )
    with pytest.raises(AnchorDependencyError, match="pip install up-fast-downward"):
        fast_downward._Translator()
