"""The fixed ANCHOR planning domain: its PDDL text and vocabulary (paper Sec. III-A.3).

``domain.pddl`` ships as package data. The tables here mirror it (a test checks they agree) so
that rendering, validation and the template generator never have to parse PDDL.
"""

from __future__ import annotations

import functools
from importlib import resources
from types import MappingProxyType

from anchor.predicates.state import ROBOT

__all__ = [
    "ACTIONS",
    "ACTION_COSTS",
    "DOMAIN_NAME",
    "KINDS",
    "PREDICATES",
    "RESERVED_NAMES",
    "ROBOT",
    "ROBOT_TYPE",
    "domain_text",
    "is_subtype",
]

DOMAIN_NAME = "anchor"
"""The ``(define (domain ...))`` name every problem must reference."""

ROBOT_TYPE = "agent"
"""PDDL type of the robot constant ``robot`` (named apart from the object to avoid a clash)."""

KINDS = ("item", "container")
"""The object kinds a task may declare (the concrete subtypes of ``thing``)."""

PREDICATES: MappingProxyType[str, tuple[str, ...]] = MappingProxyType(
    {
        "found": ("thing",),
        "near": (ROBOT_TYPE, "thing"),
        "aligned": (ROBOT_TYPE, "thing"),
        "holding": (ROBOT_TYPE, "item"),
        "handempty": (ROBOT_TYPE,),
        "in": ("item", "container"),
    }
)
"""Predicate name -> parameter types, in order."""

ACTIONS: MappingProxyType[str, tuple[str, ...]] = MappingProxyType(
    {
        "obj_find": ("thing",),
        "align": ("thing",),
        "grasp": ("item",),
        "place": ("item", "container"),
    }
)
"""Action name -> parameter types, in order (the robot is a constant, not a parameter)."""

ACTION_COSTS: MappingProxyType[str, int] = MappingProxyType(
    {"obj_find": 4, "align": 3, "grasp": 2, "place": 2}
)
"""Action name -> cost added to ``total-cost`` (dimensionless effort units)."""

_SUPERTYPES: MappingProxyType[str, str] = MappingProxyType(
    {"item": "thing", "container": "thing", "thing": "object", ROBOT_TYPE: "object"}
)

RESERVED_NAMES = frozenset(
    {ROBOT, "object", "thing", "item", "container", ROBOT_TYPE, "either", "and", "or", "not"}
    | {"define", "domain", "problem", "forall", "exists", "when", "imply", "total-cost"}
    | set(PREDICATES)
    | set(ACTIONS)
)
"""Names a task object may not take (the robot, types, keywords, predicates, actions)."""


def is_subtype(kind: str, of: str) -> bool:
    """Whether type ``kind`` is ``of`` or one of its descendants in the domain's hierarchy."""
    current: str | None = kind
    while current is not None:
        if current == of:
            return True
        current = _SUPERTYPES.get(current)
    return False


@functools.cache
def domain_text() -> str:
    """The text of the shipped ``domain.pddl`` (read once through importlib.resources)."""
    return resources.files("anchor.planning").joinpath("domain.pddl").read_text(encoding="utf-8")
