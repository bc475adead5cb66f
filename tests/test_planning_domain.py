"""Fixed domain, TaskSpec and render_problem."""

from __future__ import annotations

import dataclasses

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anchor.errors import AnchorTypeError, AnchorValueError
from anchor.planning import (
    ACTION_COSTS,
    ACTIONS,
    PREDICATES,
    TaskObject,
    TaskSpec,
    domain_text,
    render_problem,
)
from anchor.planning.domain import ROBOT_TYPE
from anchor.predicates.state import Atom, SymbolicState

ORANGE = TaskObject("orange", "item", "orange")
APPLE = TaskObject("apple", "item", "green apple")
BOWL = TaskObject("bowl", "container", "bowl")
SPEC = TaskSpec(
    (ORANGE, APPLE, BOWL),
    frozenset({Atom("in", ("orange", "bowl")), Atom("in", ("apple", "bowl"))}),
)


def test_domain_text_is_package_data_and_matches_tables() -> None:
    from unified_planning.io import PDDLReader

    text = domain_text()
    assert text.lstrip().startswith(";") and "(define (domain anchor)" in text
    problem = PDDLReader().parse_problem_string(
        text,
        "(define (problem p) (:domain anchor) (:objects o - item c - container)"
        " (:init (= (total-cost) 0)) (:goal (and (in o c))) (:metric minimize (total-cost)))",
    )
    fluents = {f.name: tuple(p.type.name for p in f.signature) for f in problem.fluents}
    assert fluents == dict(PREDICATES)
    actions = {a.name: tuple(p.type.name for p in a.parameters) for a in problem.actions}
    assert actions == dict(ACTIONS)
    (metric,) = problem.quality_metrics
    costs = {a.name: int(str(metric.get_action_cost(a))) for a in problem.actions}
    assert costs == dict(ACTION_COSTS)
    assert problem.object("robot").type.name == ROBOT_TYPE


def test_taskspec_helpers() -> None:
    assert SPEC.items == (ORANGE, APPLE)
    assert SPEC.containers == (BOWL,)
    assert SPEC.phrase_of("apple") == "green apple"
    assert SPEC.kind_of("robot") == "agent"
    assert SPEC.queries == ("orange", "green apple", "bowl")
    with pytest.raises(AnchorValueError, match="no task object named 'pear'"):
        SPEC.phrase_of("pear")
    with pytest.raises(dataclasses.FrozenInstanceError):
        SPEC.goal = frozenset()  # type: ignore[misc]


@pytest.mark.parametrize(
    ("objects", "goal", "match"),
    [
        ((ORANGE, BOWL), set(), "goal is empty"),
        ((ORANGE, ORANGE, BOWL), {Atom("in", ("orange", "bowl"))}, "duplicate"),
        ((ORANGE, BOWL), {Atom("in", ("bowl", "orange"))}, "is a container"),
        ((ORANGE, BOWL), {Atom("in", ("pear", "bowl"))}, "not a declared object"),
        ((ORANGE, BOWL), {Atom("on", ("orange", "bowl"))}, "unknown predicate"),
        ((ORANGE, BOWL), {Atom("holding", ("orange",))}, "takes 2 argument"),
        ((ORANGE, BOWL), {Atom("holding", ("robot", "bowl"))}, "expects a item"),
    ],
)
def test_taskspec_rejects_bad_goals(
    objects: tuple[TaskObject, ...], goal: set[Atom], match: str
) -> None:
    with pytest.raises(AnchorValueError, match=match):
        TaskSpec(objects, frozenset(goal))


@pytest.mark.parametrize(
    ("name", "kind", "phrase", "match"),
    [
        ("Red mug", "item", "red mug", "not PDDL-safe"),
        ("1mug", "item", "mug", "not PDDL-safe"),
        ("robot", "item", "robot", "reserved"),
        ("grasp", "item", "grasp", "reserved"),
        ("mug", "thing", "mug", "kind 'thing'"),
        ("mug", "item", "", "phrase"),
        ("mug", "item", "a\nb", "phrase"),
        ("mug", "item", "x" * 81, "phrase"),
    ],
)
def test_taskobject_rejects_bad_fields(name: str, kind: str, phrase: str, match: str) -> None:
    with pytest.raises(AnchorValueError, match=match):
        TaskObject(name, kind, phrase)  # type: ignore[arg-type]


def test_render_init_is_state_restricted_to_task_objects_sorted() -> None:
    state = SymbolicState.from_atoms(
        ["(near robot orange)", "(found orange)", "(found tv)", "(handempty robot)",
         "(aligned robot orange)", "(in tv box)"]
    )  # fmt: skip
    problem = render_problem(SPEC, state)
    assert problem.init == (
        Atom("aligned", ("robot", "orange")),
        Atom("found", ("orange",)),
        Atom("handempty", ("robot",)),
        Atom("near", ("robot", "orange")),
    )
    init_block = problem.text.split("(:init")[1].split("(:goal")[0]
    assert "tv" not in init_block and "(found orange)" in init_block
    assert "(:objects bowl - container apple orange - item)" in problem.text
    assert "(:metric minimize (total-cost))" in problem.text
    assert "green apple" not in problem.text  # phrases never reach the PDDL
    assert problem.goal == (Atom("in", ("apple", "bowl")), Atom("in", ("orange", "bowl")))
    assert len(problem.hash) == 64


def test_render_hash_changes_with_state_and_goal() -> None:
    empty = SymbolicState.from_atoms([])
    found = SymbolicState.from_atoms(["(found orange)"])
    assert render_problem(SPEC, empty).hash != render_problem(SPEC, found).hash
    other = TaskSpec(SPEC.objects, frozenset({Atom("in", ("apple", "bowl"))}))
    assert render_problem(SPEC, empty).hash != render_problem(other, empty).hash
    # Instruction text is not part of the problem.
    renamed = TaskSpec(SPEC.objects, SPEC.goal, instruction="something else")
    assert render_problem(renamed, found).hash == render_problem(SPEC, found).hash


def test_render_rejects_ill_typed_state_atoms() -> None:
    with pytest.raises(AnchorValueError, match=r"\(holding robot bowl\).*expects a item"):
        render_problem(SPEC, SymbolicState.from_atoms(["(holding robot bowl)"]))
    with pytest.raises(AnchorValueError, match="unknown predicate 'on'"):
        render_problem(SPEC, SymbolicState.from_atoms(["(on orange bowl)"]))
    with pytest.raises(AnchorTypeError):
        render_problem(SPEC, frozenset())  # type: ignore[arg-type]
    with pytest.raises(AnchorTypeError):
        render_problem("spec", SymbolicState.from_atoms([]))  # type: ignore[arg-type]


_ALL_ATOMS = (
    [Atom("found", (o,)) for o in ("orange", "apple", "bowl", "cup")]
    + [Atom("near", ("robot", o)) for o in ("orange", "apple", "bowl")]
    + [Atom("aligned", ("robot", o)) for o in ("orange", "bowl")]
    + [
        Atom("handempty", ("robot",)),
        Atom("holding", ("robot", "apple")),
        Atom("in", ("orange", "bowl")),
    ]
)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.sampled_from(_ALL_ATOMS), unique=True), st.randoms(use_true_random=False))
def test_render_is_order_independent(atoms: list[Atom], rng: object) -> None:
    shuffled = list(atoms)
    rng.shuffle(shuffled)  # type: ignore[attr-defined]
    objects = list(SPEC.objects)
    rng.shuffle(objects)  # type: ignore[attr-defined]
    a = render_problem(SPEC, SymbolicState.from_atoms(atoms, t=1.0))
    b = render_problem(
        TaskSpec(tuple(objects), SPEC.goal), SymbolicState.from_atoms(shuffled, t=2.0)
    )
    assert a.text == b.text and a.hash == b.hash
    assert set(a.init) == {x for x in atoms if "cup" not in x.args}
    assert list(a.init) == sorted(a.init)
