"""Render ``problem.pddl`` from a task and the symbolic state S_t (paper Algorithm 1, line 4)."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

from anchor.errors import AnchorTypeError, AnchorValueError
from anchor.planning.domain import DOMAIN_NAME, ROBOT
from anchor.planning.spec import TaskSpec, atom_error
from anchor.predicates.state import Atom, SymbolicState

__all__ = ["ProblemText", "render_problem"]


@dataclass(frozen=True, slots=True)
class ProblemText:
    """A rendered ``problem.pddl`` and the structured data it was rendered from."""

    text: str
    """The PDDL problem text (deterministic for a given spec and state)."""
    hash: str
    """SHA-256 hex digest of ``text``: the plan-cache key."""
    objects: tuple[tuple[str, str], ...]
    """``(name, kind)`` of every declared object, sorted by name (the robot is a domain constant)."""
    init: tuple[Atom, ...]
    """The ``:init`` atoms: S_t restricted to the robot and the task's objects, sorted."""
    goal: tuple[Atom, ...]
    """The goal atoms, sorted."""


_Parts = tuple[str, str, tuple[tuple[str, str], ...], frozenset[str], dict[str, str], set[Atom]]
_HEADER_CACHE: dict[TaskSpec, _Parts] = {}


def _parts(spec: TaskSpec) -> _Parts:
    parts = _HEADER_CACHE.get(spec)
    if parts is None:
        objects = tuple(sorted((o.name, o.kind) for o in spec.objects))
        by_kind: dict[str, list[str]] = {}
        for name, kind in objects:
            by_kind.setdefault(kind, []).append(name)
        declared = " ".join(
            f"{' '.join(names)} - {kind}" for kind, names in sorted(by_kind.items())
        )
        head = (
            f"(define (problem anchor-task)\n  (:domain {DOMAIN_NAME})\n"
            f"  (:objects {declared})\n  (:init\n    (= (total-cost) 0)"
        )
        goal = "\n    ".join(str(a) for a in spec.goal_sorted())
        tail = f")\n  (:goal (and\n    {goal}))\n  (:metric minimize (total-cost)))\n"
        parts = (
            head,
            tail,
            objects,
            frozenset(o.name for o in spec.objects) | {ROBOT},
            dict(objects),
            set(),
        )
        if len(_HEADER_CACHE) > 1024:
            _HEADER_CACHE.clear()
        _HEADER_CACHE[spec] = parts
    return parts


def render_problem(spec: TaskSpec, state: SymbolicState) -> ProblemText:
    """Render the problem whose ``:init`` is exactly S_t restricted to ``spec``'s objects.

    Atoms that mention an object outside the task are left out (they cannot matter to its goal);
    the rest are written sorted, so equal states give byte-identical text and the same hash
    regardless of the order the evaluator produced them in.

    Args:
        spec: The task (objects and goal).
        state: The symbolic state S_t.

    Returns:
        The problem text, its SHA-256 hash and the structured objects, init and goal.

    Raises:
        AnchorTypeError: ``spec`` or ``state`` has the wrong type.
        AnchorValueError: An atom over the task's objects is ill-typed or uses an unknown
            predicate (a broken evaluator; the message names the atom).
    """
    if not isinstance(spec, TaskSpec):
        raise AnchorTypeError(f"render_problem expects a TaskSpec, got {type(spec).__name__}")
    if not isinstance(state, SymbolicState):
        raise AnchorTypeError(f"render_problem expects a SymbolicState, got {type(state).__name__}")
    head, tail, objects, known, kinds, checked = _parts(spec)
    init = sorted(a for a in state.atoms if known.issuperset(a.args))
    for atom in init:
        if atom not in checked:
            problem = atom_error(atom, kinds)
            if problem:
                raise AnchorValueError(f"symbolic state atom rejected: {problem}")
            checked.add(atom)
    body = "".join("\n    " + str(a) for a in init)
    text = head + body + tail
    digest = hashlib.sha256(text.encode("ascii")).hexdigest()
    return ProblemText(text, digest, objects, tuple(init), spec.goal_sorted())
