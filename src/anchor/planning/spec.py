"""The task specification: which objects matter, what the detector looks for, and the goal.

A :class:`TaskSpec` is what a problem generator extracts from an instruction. It never contains
an initial state: ``:init`` always comes from the symbolic state S_t (paper Sec. III-A.3).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

from anchor.errors import AnchorValueError
from anchor.planning.domain import KINDS, PREDICATES, RESERVED_NAMES, ROBOT, ROBOT_TYPE, is_subtype
from anchor.predicates.state import Atom

__all__ = ["ObjectKind", "TaskObject", "TaskSpec"]

ObjectKind = Literal["item", "container"]
"""The kind of a task object: something the robot picks up, or something it places into."""

_NAME = re.compile(r"^[a-z][a-z0-9_]{0,39}$")
_PHRASE_MAX = 80


@dataclass(frozen=True, slots=True)
class TaskObject:
    """One task object: its PDDL identifier, its kind and the phrase the detector looks for."""

    name: str
    """PDDL-safe identifier (``red_mug``): a lower-case letter, then letters, digits or ``_``."""
    kind: ObjectKind
    """``"item"`` (graspable) or ``"container"`` (a place target)."""
    phrase: str
    """Open-vocabulary phrase the detector is queried with (``"red mug"``)."""
    region: str = ""
    """Where the instruction says the object is (``"kitchen"``, ``"table"``): a hint that
    ``obj_find`` searches matching scene-graph regions first; ``""`` = no hint."""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise AnchorValueError(
                f"task object name {self.name!r} is not PDDL-safe: use a lower-case letter "
                "followed by up to 39 lower-case letters, digits or '_' (e.g. 'red_mug')"
            )
        if self.name in RESERVED_NAMES:
            raise AnchorValueError(
                f"task object name {self.name!r} is reserved by the domain; rename it "
                "(e.g. append '_1')"
            )
        if self.kind not in KINDS:
            raise AnchorValueError(
                f"task object {self.name!r}: kind {self.kind!r} is not one of {list(KINDS)}"
            )
        if (
            not isinstance(self.phrase, str)
            or not self.phrase.strip()
            or len(self.phrase) > _PHRASE_MAX
            or not self.phrase.isprintable()
        ):
            raise AnchorValueError(
                f"task object {self.name!r}: phrase {self.phrase!r} must be a non-empty printable "
                f"string of at most {_PHRASE_MAX} characters"
            )
        if (
            not isinstance(self.region, str)
            or len(self.region) > _PHRASE_MAX
            or not self.region.isprintable()
        ):
            raise AnchorValueError(
                f"task object {self.name!r}: region hint {self.region!r} must be a printable "
                f"string of at most {_PHRASE_MAX} characters ('' for none)"
            )


@dataclass(frozen=True, slots=True)
class TaskSpec:
    """Objects and goal of one task; the planner pairs it with S_t at every cycle."""

    objects: tuple[TaskObject, ...]
    """The task's objects, in the order the instruction named them."""
    goal: frozenset[Atom]
    """Goal atoms over the robot and these objects (a conjunction), e.g. ``(in orange bowl)``."""
    instruction: str = field(default="", compare=False)
    """The instruction the spec was generated from (for traces; not part of equality)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "objects", tuple(self.objects))
        object.__setattr__(self, "goal", frozenset(self.goal))
        for obj in self.objects:
            if not isinstance(obj, TaskObject):
                raise AnchorValueError(f"TaskSpec.objects must hold TaskObject values, got {obj!r}")
        names = [o.name for o in self.objects]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise AnchorValueError(f"TaskSpec: duplicate object names {duplicates}")
        if not self.goal:
            raise AnchorValueError("TaskSpec: the goal is empty; give at least one goal atom")
        kinds = {o.name: o.kind for o in self.objects}
        problems = [msg for atom in sorted(self.goal) if (msg := atom_error(atom, kinds))]
        if problems:
            raise AnchorValueError("TaskSpec: invalid goal: " + "; ".join(problems))

    @property
    def items(self) -> tuple[TaskObject, ...]:
        """The graspable objects, in declaration order."""
        return tuple(o for o in self.objects if o.kind == "item")

    @property
    def containers(self) -> tuple[TaskObject, ...]:
        """The containers, in declaration order."""
        return tuple(o for o in self.objects if o.kind == "container")

    @property
    def names(self) -> tuple[str, ...]:
        """The PDDL identifiers, in declaration order."""
        return tuple(o.name for o in self.objects)

    @property
    def queries(self) -> tuple[str, ...]:
        """The detector phrases, in declaration order (what ``Perception.observe`` is asked)."""
        return tuple(o.phrase for o in self.objects)

    def object(self, name: str) -> TaskObject:
        """The task object called ``name``.

        Raises:
            AnchorValueError: No object has that name; the message lists the valid names.
        """
        for obj in self.objects:
            if obj.name == name:
                return obj
        raise AnchorValueError(f"no task object named {name!r}; the task has {list(self.names)}")

    def phrase_of(self, name: str) -> str:
        """The detector phrase behind PDDL identifier ``name`` (``"red_mug"`` -> ``"red mug"``)."""
        return self.object(name).phrase

    def kind_of(self, name: str) -> str:
        """The PDDL type of ``name``: ``"agent"`` for the robot, else the object's kind."""
        return ROBOT_TYPE if name == ROBOT else self.object(name).kind

    def goal_sorted(self) -> tuple[Atom, ...]:
        """The goal atoms in a deterministic order."""
        return tuple(sorted(self.goal))


def atom_error(atom: Atom, kinds: Mapping[str, str]) -> str:
    """Why ``atom`` is not well-typed over ``kinds`` (plus the robot), or ``""`` if it is."""
    if not isinstance(atom, Atom):
        return f"{atom!r} is not an Atom"
    signature = PREDICATES.get(atom.predicate)
    if signature is None:
        return f"{atom}: unknown predicate {atom.predicate!r} (the domain has {sorted(PREDICATES)})"
    if len(atom.args) != len(signature):
        return f"{atom}: {atom.predicate} takes {len(signature)} argument(s) {list(signature)}"
    for arg, expected in zip(atom.args, signature, strict=True):
        actual = ROBOT_TYPE if arg == ROBOT else kinds.get(arg)
        if actual is None:
            return f"{atom}: {arg!r} is not a declared object (declared: {sorted(kinds)})"
        if not is_subtype(actual, expected):
            return f"{atom}: {arg!r} is a {actual}, but {atom.predicate} expects a {expected} there"
    return ""


def check_atom(atom: Atom, spec: TaskSpec) -> str:
    """Why ``atom`` is not a well-typed atom over ``spec``'s objects, or ``""`` if it is."""
    return atom_error(atom, {o.name: o.kind for o in spec.objects})
