"""Groundings: which object anchor a PDDL object name stands for."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from anchor.errors import AnchorValueError
from anchor.predicates.state import ROBOT, Atom

__all__ = ["Grounding", "GroundingKind", "check_groundings"]

GroundingKind = Literal["item", "container"]
"""PDDL type of a grounded object: ``item`` (graspable) or ``container`` (a receptacle)."""


@dataclass(frozen=True, slots=True)
class Grounding:
    """Binds a PDDL object name to an object anchor."""

    name: str
    """PDDL object name (lower case letter first, then letters, digits, ``_`` or ``-``)."""
    kind: GroundingKind
    """``"item"`` or ``"container"``."""
    anchor_id: str | None
    """Id of the :class:`~anchor.world.anchors.ObjectAnchor`, or ``None`` while not found."""

    def __post_init__(self) -> None:
        if self.kind not in ("item", "container"):
            raise AnchorValueError(
                f"grounding {self.name!r}: kind must be 'item' or 'container', got {self.kind!r}"
            )
        if self.name == ROBOT:
            raise AnchorValueError(f"grounding name {ROBOT!r} is reserved for the robot")
        Atom("found", (self.name,))  # validates the name
        if self.anchor_id is not None and not (isinstance(self.anchor_id, str) and self.anchor_id):
            raise AnchorValueError(
                f"grounding {self.name!r}: anchor_id must be a non-empty string or None, "
                f"got {self.anchor_id!r}"
            )


def check_groundings(groundings: Sequence[Grounding]) -> tuple[Grounding, ...]:
    """Validate a grounding list: ``Grounding`` values with distinct names.

    Raises:
        AnchorValueError: A non-``Grounding`` entry or a duplicate name.
    """
    out = tuple(groundings)
    seen: set[str] = set()
    for g in out:
        if not isinstance(g, Grounding):
            raise AnchorValueError(
                f"groundings must be anchor.predicates.Grounding values, got {type(g).__name__}"
            )
        if g.name in seen:
            raise AnchorValueError(f"duplicate grounding name {g.name!r}")
        seen.add(g.name)
    return out
