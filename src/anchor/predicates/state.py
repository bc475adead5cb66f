"""The symbolic state S_t: ground atoms plus the evidence behind each (paper Eq. 1)."""

from __future__ import annotations

import re
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from anchor.errors import AnchorValueError

__all__ = ["ROBOT", "Atom", "Evidence", "EvidenceView", "SymbolicState"]

ROBOT = "robot"
"""The PDDL object name of the robot in every problem."""

_NAME = re.compile(r"^[a-z][a-z0-9_\-]*$")


@dataclass(frozen=True, slots=True, order=True)
class Atom:
    """A ground atom such as ``(near robot orange)``: a predicate name and PDDL object names."""

    predicate: str
    """Predicate name, lower case (``found``, ``near``, ``aligned``, ``holding``, ``handempty``, ``in``)."""
    args: tuple[str, ...] = ()
    """PDDL object names, in the predicate's parameter order."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "args", tuple(self.args))
        for name in (self.predicate, *self.args):
            if not isinstance(name, str) or not _NAME.match(name):
                raise AnchorValueError(
                    f"atom {self.predicate}{self.args}: {name!r} is not a PDDL-safe name "
                    "(lower case letter first, then letters, digits, '_' or '-')"
                )

    @classmethod
    def parse(cls, text: str) -> Atom:
        """Parse ``"(near robot orange)"`` or ``"near robot orange"``."""
        tokens = text.strip().strip("()").split()
        if not tokens:
            raise AnchorValueError(f"cannot parse an atom from {text!r}")
        return cls(tokens[0].lower(), tuple(t.lower() for t in tokens[1:]))

    def __str__(self) -> str:
        return "(" + " ".join((self.predicate, *self.args)) + ")"


@dataclass(frozen=True, slots=True)
class Evidence:
    """Why an atom holds or not: the measured values against the thresholds."""

    atom: Atom
    """The atom this evidence is about."""
    holds: bool
    """The rule's verdict (after hysteresis)."""
    values: Mapping[str, float] = field(default_factory=dict)
    """Measured quantities, e.g. ``{"distance_m": 0.52}``."""
    thresholds: Mapping[str, float] = field(default_factory=dict)
    """The thresholds they were compared with, e.g. ``{"eps_near_m": 0.8}``."""
    margin: float = 0.0
    """Signed distance to the decision boundary, positive when the atom holds (units of the
    deciding quantity); the smallest margin over the rule's conjuncts."""
    anchors: tuple[str, ...] = ()
    """Ids of the anchors used (``"robot"`` for the robot anchor)."""
    note: str = ""
    """Which conjunct decided, in words (e.g. ``"target outside the shell"``)."""


class EvidenceView(Mapping[Atom, Evidence]):
    """Base class of immutable (possibly lazily built) evidence mappings.

    :class:`SymbolicState` keeps an ``EvidenceView`` as it is instead of copying it into a dict,
    so an evaluator can build each atom's evidence on first access.
    """


@dataclass(frozen=True, slots=True, eq=False)
class SymbolicState:
    """S_t = G(A_t): the true ground atoms at time ``t`` and the evidence for every evaluated atom."""

    t: float
    """Time of the anchors the state was derived from [s]."""
    atoms: frozenset[Atom]
    """Atoms that hold (closed world: everything else is false)."""
    evidence: Mapping[Atom, Evidence] = field(default_factory=dict)
    """Evidence for every atom the evaluator considered, true or false."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "atoms", frozenset(self.atoms))
        if not isinstance(self.evidence, EvidenceView):
            object.__setattr__(self, "evidence", MappingProxyType(dict(self.evidence)))

    @classmethod
    def from_atoms(cls, atoms: Iterable[Atom | str], t: float = 0.0) -> SymbolicState:
        """A state with the given atoms and no evidence (tests, scripted worlds)."""
        return cls(t, frozenset(a if isinstance(a, Atom) else Atom.parse(a) for a in atoms))

    def holds(self, predicate: str, *args: str) -> bool:
        """Whether ``(predicate args...)`` is true."""
        return Atom(predicate, args) in self.atoms

    def why(self, predicate: str, *args: str) -> Evidence | None:
        """The evidence for ``(predicate args...)``, or ``None`` if it was not evaluated."""
        return self.evidence.get(Atom(predicate, args))

    def satisfies(self, goal: Iterable[Atom]) -> bool:
        """Whether every goal atom holds."""
        return all(a in self.atoms for a in goal)

    def sorted_atoms(self) -> list[Atom]:
        """The true atoms in a deterministic order."""
        return sorted(self.atoms)

    def __iter__(self) -> Iterator[Atom]:
        return iter(self.sorted_atoms())

    def __len__(self) -> int:
        return len(self.atoms)

    def __contains__(self, atom: object) -> bool:
        return atom in self.atoms
