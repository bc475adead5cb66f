"""Strict validation: language-model problem replies, and plans (via unified-planning).

Model output is untrusted text. :func:`parse_problem_reply` tokenises it with a small strict
s-expression reader (never ``eval``), checks it against the fixed domain's vocabulary, collects
every violation, and finally has unified-planning's PDDL reader parse the reply (with its
``:init`` discarded) against ``domain.pddl``. :func:`validate_plan` checks a plan with
unified-planning's sequential plan validator.
"""

from __future__ import annotations

import functools
import importlib
import itertools
import json
import re
import threading
from collections.abc import Mapping, Sequence
from typing import Any

from anchor.errors import AnchorDependencyError, AnchorParseError, AnchorValueError
from anchor.planning.domain import (
    DOMAIN_NAME,
    KINDS,
    PREDICATES,
    RESERVED_NAMES,
    ROBOT,
    domain_text,
    is_subtype,
)
from anchor.planning.grammar import singular
from anchor.planning.plans import PlanCheck, PlannedAction
from anchor.planning.render import ProblemText
from anchor.planning.spec import TaskObject, TaskSpec, atom_error
from anchor.predicates.state import Atom

__all__ = [
    "MAX_PHRASE_WORDS",
    "ProblemValidationError",
    "SExpr",
    "goal_sense_violations",
    "parse_problem_reply",
    "parse_sexpr",
    "phrase_violation",
    "up_problem",
    "validate_plan",
]

SExpr = str | list["SExpr"]
"""A parsed s-expression: a lower-case token or a list of s-expressions."""

MAX_REPLY_CHARS = 20_000
"""Longest model reply accepted (characters)."""
_MAX_DEPTH = 12
_TOKEN = re.compile(r"^[a-z0-9_\-?:=.]+$")
_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
_FENCE = re.compile(r"```([A-Za-z]*)[ \t]*\n(.*?)```", re.DOTALL)
_PHRASE_WORD = re.compile(r"^[a-z0-9][a-z0-9'\-]*$")
MAX_PHRASE_WORDS = 4
"""Longest detector phrase accepted from a model (words)."""
_MAX_PHRASE_CHARS = 40
_NOT_TASK_GOALS = frozenset({"aligned", "near"})
_FILLER = frozenset({"the", "a", "an", "my", "of", "some", "this", "that"})
_ALLOWED_REQUIREMENTS = frozenset(
    {":strips", ":typing", ":equality", ":conditional-effects", ":universal-preconditions"}
    | {":action-costs", ":negative-preconditions"}
)


class ProblemValidationError(AnchorParseError):
    """A model reply is not a valid problem over the fixed domain; lists every violation."""

    def __init__(self, violations: Sequence[str]) -> None:
        self.violations: tuple[str, ...] = tuple(violations)
        """Every violation found, in the order checked."""
        super().__init__(
            "the reply is not a valid problem over the fixed domain:\n"
            + "\n".join(f"- {v}" for v in self.violations)
        )


def parse_sexpr(text: str) -> SExpr:
    """Parse exactly one s-expression from ``text`` (``;`` comments allowed, case folded).

    Raises:
        AnchorParseError: Unbalanced parentheses, trailing text, a non-ASCII or unexpected
            character, or nesting deeper than 12.
    """
    tokens: list[str] = []
    for line in text.splitlines():
        code = line.split(";", 1)[0]
        if not code.isascii():
            raise AnchorParseError(f"non-ASCII character outside a comment in {code.strip()!r}")
        tokens.extend(code.replace("(", " ( ").replace(")", " ) ").lower().split())
    if not tokens:
        raise AnchorParseError("empty s-expression")
    stack: list[list[SExpr]] = []
    result: SExpr | None = None
    for position, token in enumerate(tokens):
        if result is not None:
            raise AnchorParseError(
                f"text after the end of the expression: {' '.join(tokens[position:][:8])!r}"
            )
        if token == "(":
            if len(stack) >= _MAX_DEPTH:
                raise AnchorParseError(f"expression nested deeper than {_MAX_DEPTH}")
            stack.append([])
        elif token == ")":
            if not stack:
                raise AnchorParseError("unbalanced ')'")
            done = stack.pop()
            if stack:
                stack[-1].append(done)
            else:
                result = done
        else:
            if not _TOKEN.match(token):
                raise AnchorParseError(f"unexpected token {token!r}")
            if not stack:
                raise AnchorParseError(f"token {token!r} outside parentheses")
            stack[-1].append(token)
    if result is None:
        raise AnchorParseError(f"missing {len(stack)} closing ')'")
    return result


def _unparse(expr: SExpr) -> str:
    if isinstance(expr, str):
        return expr
    return "(" + " ".join(_unparse(e) for e in expr) + ")"


def _extract_problem(reply: str, violations: list[str]) -> str | None:
    """The problem definition's text from a reply (fenced ``pddl`` block or bare), or None."""
    candidates = [body for _, body in _FENCE.findall(reply) if "(define" in body.lower()]
    sources = candidates or [reply]
    if any(re.search(r"\(\s*define\s*\(\s*domain\b", s, re.IGNORECASE) for s in sources):
        violations.append("the reply defines a domain; the domain is fixed, write only a problem")
    found: list[str] = []
    for source in sources:
        for match in re.finditer(r"\(\s*define\s*\(\s*problem\b", source, re.IGNORECASE):
            depth, end, closed = 0, match.start(), False
            while end < len(source):
                char = source[end]
                if char == ";":  # a comment runs to the end of the line
                    newline = source.find("\n", end)
                    end = len(source) if newline < 0 else newline
                    continue
                depth += (char == "(") - (char == ")")
                if depth == 0:
                    closed = True
                    break
                end += 1
            found.append(source[match.start() : end + 1] if closed else source[match.start() :])
    if not found:
        violations.append("no '(define (problem ...))' found in the reply")
        return None
    if len(found) > 1:
        violations.append(f"the reply contains {len(found)} problem definitions; write exactly one")
    return found[0]


def _parse_objects(body: list[SExpr], violations: list[str]) -> dict[str, str]:
    objects: dict[str, str] = {}
    pending: list[str] = []
    index = 0
    while index < len(body):
        token = body[index]
        if not isinstance(token, str):
            violations.append(f":objects: unexpected list {_unparse(token)}")
            index += 1
            continue
        if token == "-":
            if index + 1 >= len(body) or not isinstance(body[index + 1], str):
                violations.append(":objects: '-' must be followed by a type name")
                break
            kind = str(body[index + 1])
            if kind not in KINDS:
                violations.append(
                    f":objects: type {kind!r} of {pending} is not allowed; use one of {list(KINDS)}"
                )
            for name in pending:
                if name in objects:
                    violations.append(f":objects: {name!r} is declared twice")
                objects[name] = kind
            pending = []
            index += 2
            continue
        if token == ROBOT:
            violations.append("'robot' is a domain constant; do not declare it in :objects")
        elif not _NAME.match(token) or len(token) > 40:
            violations.append(
                f":objects: {token!r} is not a PDDL-safe name (lower-case letter, then letters, "
                "digits or '_', at most 40 characters)"
            )
        elif token in RESERVED_NAMES:
            violations.append(f":objects: {token!r} is a reserved name of the domain")
        else:
            pending.append(token)
        index += 1
    if pending:
        violations.append(
            f":objects: {pending} have no type; declare them '- item' or '- container'"
        )
    return {n: k for n, k in objects.items() if k in KINDS}


def _parse_goal(goal: SExpr, kinds: Mapping[str, str], violations: list[str]) -> set[Atom]:
    if isinstance(goal, str):
        violations.append(f":goal must be a list, got {goal!r}")
        return set()
    conjuncts: list[SExpr] = goal[1:] if goal and goal[0] == "and" else [goal]
    atoms: set[Atom] = set()
    for conjunct in conjuncts:
        if isinstance(conjunct, str) or not conjunct or not isinstance(conjunct[0], str):
            violations.append(f":goal: {_unparse(conjunct)} is not an atom")
            continue
        head = conjunct[0]
        if head in {"not", "or", "and", "imply", "forall", "exists", "when", "="}:
            violations.append(
                f":goal: '{head}' is not allowed; the goal is a conjunction of positive atoms"
            )
            continue
        if head not in PREDICATES:
            violations.append(
                f":goal: unknown predicate {head!r}; the domain declares {sorted(PREDICATES)}"
            )
            continue
        if not all(isinstance(a, str) and _NAME.match(a) for a in conjunct[1:]):
            violations.append(f":goal: {_unparse(conjunct)} must take object names")
            continue
        atom = Atom(head, tuple(str(a) for a in conjunct[1:]))
        problem = atom_error(atom, kinds)
        if problem:
            violations.append(f":goal: {problem}")
        else:
            atoms.add(atom)
    if not conjuncts:
        violations.append(":goal is empty; give at least one goal atom")
    return atoms


def _parse_phrases(reply: str, violations: list[str]) -> dict[str, str]:
    blocks = [body for lang, body in _FENCE.findall(reply) if lang.lower() == "json"]
    if not blocks:
        return {}
    if len(blocks) > 1:
        violations.append("the reply contains more than one json block; give exactly one")
    try:
        data: Any = json.loads(blocks[0])
    except json.JSONDecodeError as exc:
        violations.append(f"the json block does not parse: {exc}")
        return {}
    if isinstance(data, dict) and set(data) == {"objects"}:
        data = data["objects"]
    if not isinstance(data, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in data.items()
    ):
        violations.append('the json block must map object names to phrases: {"red_mug": "red mug"}')
        return {}
    return dict(data)


def _words(text: str) -> set[str]:
    return {singular(w)[0] for w in re.findall(r"[a-z0-9]+", text.lower())} - _FILLER


def phrase_violation(name: str, phrase: str) -> str:
    """Why ``phrase`` is not a short detector noun phrase, or ``""``."""
    words = phrase.split()
    if (
        not words
        or len(words) > MAX_PHRASE_WORDS
        or len(phrase) > _MAX_PHRASE_CHARS
        or not all(_PHRASE_WORD.match(w) for w in words)
    ):
        return (
            f"the detector phrase {phrase[:60]!r} of {name!r} is not a short noun phrase: use 1 to "
            f"{MAX_PHRASE_WORDS} lower-case words of letters, digits, ' and - (e.g. 'red mug')"
        )
    return ""


def goal_sense_violations(spec: TaskSpec, instruction: str | None = None) -> list[str]:
    """Why a well-formed goal still makes no sense for the fixed domain and the instruction.

    One gripper holds at most one object; ``near`` / ``aligned`` are means, not task goals; an
    item cannot end up in two containers or both held and placed; every object must be named
    in the instruction (its phrase's head noun, singular or plural, is one of its words).
    """
    out: list[str] = []
    held = sorted(a for a in spec.goal if a.predicate == "holding")
    if len(held) > 1:
        out.append(
            f"the goal holds {len(held)} objects ({', '.join(map(str, held))}); the robot has one "
            "gripper: at most one holding atom, put the others somewhere with (in item container)"
        )
    for atom in sorted(a for a in spec.goal if a.predicate in _NOT_TASK_GOALS):
        out.append(
            f"{atom} is not a task goal: near/aligned are how the robot gets to an object, not a "
            "result; say where objects end up (in), what is held (holding) or found (found)"
        )
    places: dict[str, list[str]] = {}
    for atom in spec.goal:
        if atom.predicate == "in":
            places.setdefault(atom.args[0], []).append(atom.args[1])
    for item, containers in sorted(places.items()):
        if len(containers) > 1:
            out.append(
                f"{item!r} cannot end up in {len(containers)} containers {sorted(containers)}"
            )
        if Atom("holding", (ROBOT, item)) in spec.goal:
            out.append(f"{item!r} cannot be both held and in {containers[0]!r}")
    if instruction is not None:
        said = _words(instruction)
        for obj in spec.objects:
            head = _words(obj.phrase.split()[-1]) if obj.phrase.split() else set()
            if not head & said:
                out.append(
                    f"the object {obj.name!r} ({obj.phrase!r}) is not in the instruction; declare "
                    "only objects the instruction names, with its words as phrases"
                )
    return out


def parse_problem_reply(reply: str, instruction: str | None = None) -> TaskSpec:
    """Turn a language model's reply into a :class:`TaskSpec`, strictly.

    The reply must contain one ``(define (problem ...))`` over the domain ``anchor`` (in a
    fenced ``pddl`` block or bare), optionally followed by a fenced ``json`` block mapping each
    object to the phrase the detector should look for (default: the name with ``_`` as spaces).
    Only ``item``/``container`` objects, declared predicates and a conjunction of positive goal
    atoms are accepted; any ``:init`` is discarded (init always comes from S_t). The goal must
    also make sense (:func:`goal_sense_violations`): one ``holding`` at most, no ``near`` /
    ``aligned`` goals, detector phrases that are short noun phrases and, given the
    ``instruction``, only objects it names.

    Raises:
        ProblemValidationError: Listing every violation found.
    """
    if not isinstance(reply, str):
        raise ProblemValidationError([f"the reply must be text, got {type(reply).__name__}"])
    if len(reply) > MAX_REPLY_CHARS:
        raise ProblemValidationError(
            [f"the reply has {len(reply)} characters; at most {MAX_REPLY_CHARS} are accepted"]
        )
    violations: list[str] = []
    problem_text = _extract_problem(reply, violations)
    if problem_text is None:
        raise ProblemValidationError(violations)
    try:
        tree = parse_sexpr(problem_text)
    except AnchorParseError as exc:
        raise ProblemValidationError([*violations, f"malformed PDDL: {exc}"]) from exc
    kinds: dict[str, str] = {}
    goal: set[Atom] = set()
    seen: set[str] = set()
    sections = tree[2:] if isinstance(tree, list) else []
    for section in sections:
        if isinstance(section, str) or not section or not isinstance(section[0], str):
            violations.append(f"unexpected element {_unparse(section)} in the problem")
            continue
        key = section[0]
        if key in seen:
            violations.append(f"section {key} appears twice")
        seen.add(key)
        if key == ":domain":
            if section[1:] != [DOMAIN_NAME]:
                violations.append(
                    f"(:domain {_unparse(section[1:])[1:-1]}) must be '{DOMAIN_NAME}'"
                )
        elif key == ":requirements":
            extra = [r for r in section[1:] if r not in _ALLOWED_REQUIREMENTS]
            if extra:
                violations.append(f":requirements {extra} are not supported by the domain")
        elif key == ":objects":
            kinds = _parse_objects(section[1:], violations)
        elif key == ":init":
            continue  # discarded: :init always comes from S_t
        elif key == ":goal":
            if len(section) != 2:
                violations.append(":goal must hold exactly one expression")
            else:
                goal = _parse_goal(section[1], kinds, violations)
        elif key == ":metric":
            if section[1:] != ["minimize", ["total-cost"]]:
                violations.append("only '(:metric minimize (total-cost))' is allowed")
        elif key in {":action", ":predicates", ":types", ":constants", ":functions"}:
            violations.append(f"a problem cannot declare {key}; the domain is fixed")
        else:
            violations.append(f"unknown section {key}")
    if not isinstance(tree, list) or len(tree) < 2 or tree[0] != "define":
        violations.append("the problem must start with '(define (problem NAME)'")
    if ":goal" not in seen:
        violations.append("the problem has no :goal")
    if ":objects" not in seen:
        violations.append("the problem has no :objects")
    phrases = _parse_phrases(reply, violations)
    unknown = sorted(set(phrases) - set(kinds))
    if unknown:
        violations.append(f"the json block names undeclared objects {unknown}")
    objects: list[TaskObject] = []
    for name, kind in kinds.items():
        phrase = " ".join(phrases.get(name, name.replace("_", " ")).lower().split())
        problem = phrase_violation(name, phrase)
        if problem:
            violations.append(problem)
            continue
        try:
            objects.append(TaskObject(name, kind, phrase))  # type: ignore[arg-type]
        except AnchorValueError as exc:
            violations.append(str(exc))
    if violations:
        raise ProblemValidationError(violations)
    try:
        spec = TaskSpec(tuple(objects), frozenset(goal))
    except AnchorValueError as exc:
        raise ProblemValidationError([str(exc)]) from exc
    sense = goal_sense_violations(spec, instruction)
    if sense:
        raise ProblemValidationError(sense)
    if not isinstance(tree, list):
        raise ProblemValidationError(["the problem is not a list"])
    # The reply's own sections, in the grammar's order, with :init replaced by an empty one.
    by_key = {s[0]: s for s in sections if isinstance(s, list) and s}
    canonical: list[SExpr] = [tree[0], tree[1]]
    canonical += [by_key[k] for k in (":domain", ":requirements", ":objects") if k in by_key]
    canonical.append([":init", ["=", ["total-cost"], "0"]])
    canonical += [by_key[k] for k in (":goal", ":metric") if k in by_key]
    up_error = _up_parse_error(_unparse(canonical))
    if up_error:
        raise ProblemValidationError([f"unified-planning rejects the problem: {up_error}"])
    return spec


def _up_parse_error(problem_text: str) -> str:
    """unified-planning's complaint about ``problem_text`` over the fixed domain, or ``""``."""
    reader = _reader()
    try:
        with _UP_LOCK:
            reader.parse_problem_string(domain_text(), problem_text)
    except Exception as exc:  # unified-planning raises many unrelated exception types
        return f"{type(exc).__name__}: {exc}"
    return ""


@functools.cache
def _reader() -> Any:
    """One unified-planning PDDL reader (building its grammar is the expensive part)."""
    _need("unified_planning.shortcuts").get_environment().credits_stream = None
    return _need("unified_planning.io").PDDLReader()


def _need(module: str) -> Any:
    """Import a unified-planning module or say which package to install."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise AnchorDependencyError(
            f"{module!r} is missing; anchor's planning needs it: pip install unified-planning"
        ) from exc


_UP_LOCK = threading.RLock()
_METRIC_PROBLEM = (
    f"(define (problem base) (:domain {DOMAIN_NAME}) (:init (= (total-cost) 0)) (:goal (and)) "
    "(:metric minimize (total-cost)))"
)


@functools.cache
def _up_base() -> Any:
    """The domain parsed once by unified-planning (objects and goals are added per problem)."""
    reader = _reader()
    with _UP_LOCK:
        return reader.parse_problem_string(domain_text(), _METRIC_PROBLEM)


def up_problem(problem: ProblemText) -> Any:
    """The unified-planning ``Problem`` equivalent to ``problem`` (built, not re-parsed)."""
    model = _need("unified_planning.model")
    with _UP_LOCK:
        up = _up_base().clone()
    objects = {ROBOT: up.object(ROBOT)}
    for name, kind in problem.objects:
        obj = model.Object(name, up.user_type(kind))
        up.add_object(obj)
        objects[name] = obj
    fluents = {name: up.fluent(name) for name in PREDICATES}
    for atom in problem.init:
        up.set_initial_value(fluents[atom.predicate](*(objects[a] for a in atom.args)), True)
    for atom in problem.goal:
        up.add_goal(fluents[atom.predicate](*(objects[a] for a in atom.args)))
    return up, objects


_SUPPORTED: list[bool] = []


def _validator_supports_domain(validator: Any, up: Any) -> bool:
    """Whether the validator supports the domain's problem kind (computed on first use only)."""
    if not _SUPPORTED:
        _SUPPORTED.append(bool(validator.supports(up.kind)))
    return _SUPPORTED[0]


def validate_plan(problem: ProblemText, actions: tuple[PlannedAction, ...]) -> PlanCheck:
    """Check ``actions`` with unified-planning's ``SequentialPlanValidator``.

    Returns:
        Valid with the metric value, or invalid with the first reason (unknown action or object,
        an inapplicable action, or an unmet goal).
    """
    plans = _need("unified_planning.plans")
    validator_mod = _need("unified_planning.engines.plan_validator")
    up, objects = up_problem(problem)
    instances = []
    for action in actions:
        try:
            up_action = up.action(action.name)
        except Exception:
            return PlanCheck(False, None, f"{action}: unknown action {action.name!r}")
        missing = [a for a in action.args if a not in objects or a == ROBOT]
        if missing:
            return PlanCheck(False, None, f"{action}: unknown object(s) {missing}")
        if len(action.args) != len(up_action.parameters):
            return PlanCheck(False, None, f"{action}: wrong number of arguments")
        instances.append(plans.ActionInstance(up_action, [objects[a] for a in action.args]))
    validator = validator_mod.SequentialPlanValidator()
    if _validator_supports_domain(validator, up):
        validator.skip_checks = True  # the kind is the domain's, checked once below
    try:
        result = validator.validate(up, plans.SequentialPlan(instances))
    except Exception as exc:
        return PlanCheck(False, None, f"validator error {type(exc).__name__}: {exc}")
    if result.status.name != "VALID":
        reason = str(result.reason.name if result.reason is not None else "invalid").lower()
        where = getattr(result, "inapplicable_action", None)
        return PlanCheck(False, None, f"{reason}" + (f" at {where}" if where is not None else ""))
    metrics = list(result.metric_evaluations.values()) if result.metric_evaluations else []
    cost = float(str(metrics[0])) if metrics else None
    trace = getattr(result, "trace", None) or ()
    ground = _ground_fluents(up, objects, problem)
    states = tuple(
        frozenset(atom for atom, fluent in ground if state.get_value(fluent).is_true())
        for state in trace[1:]
    )
    return PlanCheck(True, cost, "", states)


def _ground_fluents(
    up: Any, objects: dict[str, Any], problem: ProblemText
) -> list[tuple[Atom, Any]]:
    """Every type-correct ground atom of the problem with its unified-planning expression."""
    kinds = {**dict(problem.objects), ROBOT: "agent"}
    ground = []
    for predicate, signature in PREDICATES.items():
        fluent = up.fluent(predicate)
        choices = [[n for n, k in kinds.items() if is_subtype(k, t)] for t in signature]
        for args in itertools.product(*choices):
            ground.append((Atom(predicate, args), fluent(*(objects[a] for a in args))))
    return ground
