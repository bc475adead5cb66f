"""The predicate evaluator S_t = G(A_t): thresholds, one rule per predicate, symbolic state.

Public API: :class:`PredicateEvaluator` (``evaluate(anchors, groundings) -> SymbolicState``),
:class:`Thresholds`, :class:`Grounding`, the user-rule extension point (:class:`Rule`,
:class:`Verdict`, :class:`RuleContext`), the state types (:class:`Atom`, :class:`Evidence`,
:class:`SymbolicState`, :data:`ROBOT`) and the overlap ratio :func:`phi_xy` of Eq. (2).
"""

from anchor.predicates.evaluator import BUILTIN_PREDICATES as BUILTIN_PREDICATES
from anchor.predicates.evaluator import PredicateEvaluator as PredicateEvaluator
from anchor.predicates.grounding import Grounding as Grounding
from anchor.predicates.grounding import GroundingKind as GroundingKind
from anchor.predicates.rules import Rule as Rule
from anchor.predicates.rules import RuleContext as RuleContext
from anchor.predicates.rules import ShellLike as ShellLike
from anchor.predicates.rules import Verdict as Verdict
from anchor.predicates.rules import overlap_ratio as overlap_ratio
from anchor.predicates.rules import phi_xy as phi_xy
from anchor.predicates.state import ROBOT as ROBOT
from anchor.predicates.state import Atom as Atom
from anchor.predicates.state import Evidence as Evidence
from anchor.predicates.state import EvidenceView as EvidenceView
from anchor.predicates.state import SymbolicState as SymbolicState
from anchor.predicates.thresholds import Thresholds as Thresholds

__all__ = [
    "BUILTIN_PREDICATES",
    "ROBOT",
    "Atom",
    "Evidence",
    "EvidenceView",
    "Grounding",
    "GroundingKind",
    "PredicateEvaluator",
    "Rule",
    "RuleContext",
    "ShellLike",
    "SymbolicState",
    "Thresholds",
    "Verdict",
    "overlap_ratio",
    "phi_xy",
]
