"""Problem generators: instruction -> :class:`TaskSpec` (paper Sec. III-A.3, Fig. 3A).

:class:`TemplateProblemGenerator` is the offline, deterministic default for the common English
forms. :class:`LLMProblemGenerator` is the paper's path: a language model writes the
``problem.pddl`` skeleton from the fixed domain, one in-context example and the instruction; the
reply is validated strictly (:func:`anchor.planning.validate.parse_problem_reply`) and, on a
violation, the model is asked again with the errors, up to ``max_attempts`` times.
"""

from __future__ import annotations

import abc
import re
from collections.abc import Sequence
from typing import NoReturn

from anchor.errors import AnchorAdapterError, AnchorError, AnchorParseError, AnchorValueError
from anchor.interfaces import LanguageModel
from anchor.planning.domain import DOMAIN_NAME, RESERVED_NAMES, ROBOT, domain_text
from anchor.planning.spec import TaskObject, TaskSpec
from anchor.planning.validate import ProblemValidationError, parse_problem_reply
from anchor.predicates.state import Atom

__all__ = [
    "IN_CONTEXT_EXAMPLE",
    "LLMProblemGenerator",
    "ProblemGenerator",
    "TemplateProblemGenerator",
]

MAX_INSTRUCTION_CHARS = 300
"""Longest instruction accepted (characters)."""


class ProblemGenerator(abc.ABC):
    """Turns a natural-language instruction into a :class:`TaskSpec`."""

    @abc.abstractmethod
    def generate(self, instruction: str) -> TaskSpec:
        """The task the instruction asks for.

        Raises:
            AnchorParseError: The instruction could not be understood; the message says what was.
        """


def _clean_instruction(instruction: object) -> str:
    if not isinstance(instruction, str):
        raise AnchorParseError(f"an instruction must be text, got {type(instruction).__name__}")
    text = " ".join(instruction.split())
    if not text:
        raise AnchorParseError(
            "the instruction is empty; say what to do, e.g. 'put the orange in the bowl'"
        )
    if len(text) > MAX_INSTRUCTION_CHARS:
        raise AnchorParseError(
            f"the instruction has {len(text)} characters; at most {MAX_INSTRUCTION_CHARS} are accepted"
        )
    return text


# --------------------------------------------------------------------------- template generator

_PLACE_VERBS = frozenset(
    {"put", "place", "move", "drop", "bring", "throw", "toss", "set", "take", "carry", "transfer"}
    | {"stick", "stash", "store", "dump", "return", "load"}
)
_PICK_VERBS = frozenset({"grab", "fetch", "get", "take", "bring", "lift", "hold", "grasp"})
_FIND_VERBS = frozenset({"find", "locate", "search"})
_PREPOSITIONS = frozenset({"in", "into", "inside", "on", "onto", "to", "within"})
_DETERMINERS = frozenset(
    {"the", "a", "an", "this", "that", "my", "your", "our", "his", "her", "their", "its", "some"}
)
_QUANTIFIERS = frozenset({"all", "every", "each", "everything", "both", "any", "two", "three"})
_CONJUNCTIONS = frozenset({"and", "then", ",", "also"})
_FORBIDDEN_IN_PHRASE = _PREPOSITIONS | _PLACE_VERBS | _PICK_VERBS | frozenset({"up", "me", "it"})
_POLITE_PREFIX = re.compile(
    r"^(?:(?:please|kindly|hey|ok|okay|robot|now)\s*,?\s+"
    r"|(?:can|could|would|will)\s+you\s+(?:please\s+)?)+"
)
_POLITE_SUFFIX = re.compile(r"(?:\s*,?\s+(?:please|for me|thanks|thank you|now))+$")
_MULTIWORD = (
    (re.compile(r"\bon top of\b"), "onto"),
    (re.compile(r"\binside of\b"), "inside"),
    (re.compile(r"\bin to\b"), "into"),
    (re.compile(r"\bon to\b"), "onto"),
    (re.compile(r"\bpick (.+?) up\b"), r"pick up \1"),
    (re.compile(r"\bput (.+?) away in(to)?\b"), r"put \1 in"),
    (re.compile(r"\blook for\b"), "find"),
    (re.compile(r"\bsearch for\b"), "find"),
)
_WORD = re.compile(r"^[a-z][a-z0-9'\-]*$")

_FORMS = (
    "put/place/move/drop/bring/throw/toss X in/into/inside/on/onto Y; "
    "pick up/grab/fetch/get X; find/locate X; several objects joined by 'and' or commas"
)


def _tokens(text: str) -> list[str]:
    return re.sub(r"\s*,\s*", " , ", text).split()


class TemplateProblemGenerator(ProblemGenerator):
    """Offline, deterministic parsing of the common English instruction forms.

    Forms: *put / place / move / drop / bring / throw / toss X in / into / inside / on / onto Y*
    (several ``X`` joined by "and" or commas, several clauses joined by "and" / "then"),
    *pick up / grab / fetch / get X* (one object: the robot has one gripper) and
    *find / locate X*. Determiners are stripped, adjectives kept in the detector phrase
    (``"the red mug"`` -> name ``red_mug``, phrase ``"red mug"``).
    """

    def generate(self, instruction: str) -> TaskSpec:
        """Parse ``instruction`` into a task.

        Raises:
            AnchorParseError: The instruction is not one of the supported forms; the message
                says what was understood and points to :class:`LLMProblemGenerator`.
        """
        raw = _clean_instruction(instruction)
        try:
            return self._generate(raw)
        except AnchorParseError:
            raise
        except AnchorValueError as exc:  # e.g. an identifier the domain cannot take
            self._fail(raw, str(exc))

    def _generate(self, raw: str) -> TaskSpec:
        text = raw.lower().strip().rstrip(".!?;").strip()
        text = _POLITE_PREFIX.sub("", text)
        text = _POLITE_SUFFIX.sub("", text).strip()
        for pattern, repl in _MULTIWORD:
            text = pattern.sub(repl, text)
        if not text.isascii():
            self._fail(raw, "it contains non-ASCII characters")
        words = _tokens(text)
        if not words:
            self._fail(raw, "no words are left after removing politeness")
        verb, rest = words[0], words[1:]
        if verb == "pick" and rest[:1] == ["up"]:
            verb, rest = "pick up", rest[1:]
        if any(p in rest for p in _PREPOSITIONS) and verb in _PLACE_VERBS:
            return self._place(raw, verb, rest)
        if verb in _PICK_VERBS or verb == "pick up":
            if rest[:1] == ["me"]:
                rest = rest[1:]
            if rest[-2:] == ["to", "me"] or rest[-2:] == ["for", "me"]:
                rest = rest[:-2]
            if any(p in rest for p in _PREPOSITIONS):
                self._fail(raw, f"understood the verb {verb!r} but not the destination in {rest}")
            return self._pick(raw, verb, rest)
        if verb in _FIND_VERBS:
            names = self._objects(raw, verb, rest)
            objects = tuple(TaskObject(n, "item", p) for n, p in names)
            return TaskSpec(objects, frozenset(Atom("found", (n,)) for n, _ in names), raw)
        if verb in _PLACE_VERBS:
            self._fail(
                raw,
                f"understood the verb {verb!r} and the object(s) {' '.join(rest) or '(none)'!r} "
                "but no destination ('in/into/on/onto Y')",
            )
        self._fail(raw, f"the verb {verb!r} is not a supported action")

    def _place(self, raw: str, verb: str, rest: list[str]) -> TaskSpec:
        clauses: list[tuple[list[str], list[str]]] = []
        prep_positions = [i for i, w in enumerate(rest) if w in _PREPOSITIONS]
        start = 0
        for n, position in enumerate(prep_positions):
            objects = rest[start:position]
            end = prep_positions[n + 1] if n + 1 < len(prep_positions) else len(rest)
            segment = rest[position + 1 : end]
            if n + 1 < len(prep_positions):
                cuts = [i for i, w in enumerate(segment) if w in _CONJUNCTIONS]
                if not cuts:
                    self._fail(
                        raw,
                        f"understood {verb!r} with {' '.join(objects)!r} but the destination "
                        f"{' '.join(rest[position + 1 :])!r} has more than one preposition",
                    )
                container, start = segment[: cuts[0]], position + 1 + cuts[0]
                while start < len(rest) and rest[start] in _CONJUNCTIONS | _PLACE_VERBS:
                    start += 1
            else:
                container = segment
            clauses.append((objects, container))
        kinds: dict[str, tuple[str, str]] = {}
        goal: set[Atom] = set()
        for objects, container in clauses:
            items = self._objects(raw, verb, objects)
            containers = self._objects(raw, verb, container, what="destination")
            if len(containers) != 1:
                self._fail(raw, f"understood {len(containers)} destinations {containers}; give one")
            (c_name, c_phrase) = containers[0]
            for name, phrase in items:
                if name == c_name:
                    self._fail(raw, f"{phrase!r} cannot be put into itself")
                self._declare(raw, kinds, name, "item", phrase)
                goal.add(Atom("in", (name, c_name)))
            self._declare(raw, kinds, c_name, "container", c_phrase)
        objects_out = tuple(TaskObject(n, k, p) for n, (k, p) in kinds.items())  # type: ignore[arg-type]
        return TaskSpec(objects_out, frozenset(goal), raw)

    def _pick(self, raw: str, verb: str, rest: list[str]) -> TaskSpec:
        items = self._objects(raw, verb, rest)
        if len(items) != 1:
            self._fail(
                raw,
                f"understood {verb!r} with {len(items)} objects {[p for _, p in items]}, but the "
                "robot has one gripper and can hold one object; say where to put them",
            )
        name, phrase = items[0]
        return TaskSpec(
            (TaskObject(name, "item", phrase),), frozenset({Atom("holding", (ROBOT, name))}), raw
        )

    def _objects(
        self, raw: str, verb: str, words: Sequence[str], what: str = "object"
    ) -> list[tuple[str, str]]:
        groups: list[list[str]] = [[]]
        for word in words:
            if word in _CONJUNCTIONS:
                if groups[-1]:
                    groups.append([])
            else:
                groups[-1].append(word)
        groups = [g for g in groups if g]
        if not groups:
            self._fail(raw, f"understood the verb {verb!r} but no {what}")
        result: list[tuple[str, str]] = []
        for group in groups:
            while group and group[0] in _DETERMINERS:
                group = group[1:]
            if not group:
                self._fail(raw, f"understood the verb {verb!r} but an empty {what}")
            bad = [w for w in group if w in _QUANTIFIERS or w in _FORBIDDEN_IN_PHRASE]
            if bad or len(group) > 4 or not all(_WORD.match(w) for w in group):
                self._fail(
                    raw,
                    f"understood the verb {verb!r} but {' '.join(group)!r} is not an object "
                    "phrase (one to four plain words, no quantifiers)",
                )
            phrase = " ".join(group)
            name = re.sub(r"[^a-z0-9_]", "", "_".join(group).replace("-", "_"))
            if name == ROBOT:
                self._fail(raw, "'robot' is the robot itself, not an object")
            if not name or not name[0].isalpha():
                name = f"obj_{name}"
            if name in RESERVED_NAMES:
                name = f"{name}_obj"
            if (name, phrase) not in result:
                result.append((name, phrase))
        return result

    def _declare(
        self, raw: str, kinds: dict[str, tuple[str, str]], name: str, kind: str, phrase: str
    ) -> None:
        previous = kinds.get(name)
        if previous is not None and previous[0] != kind:
            self._fail(raw, f"{phrase!r} is used both as an item and as a container")
        kinds.setdefault(name, (kind, phrase))

    @staticmethod
    def _fail(raw: str, why: str) -> NoReturn:
        raise AnchorParseError(
            f"cannot parse the instruction {raw!r}: {why}. Supported forms: {_FORMS}. "
            "For free-form instructions use LLMProblemGenerator with a language model."
        )


# -------------------------------------------------------------------------------- LLM generator

IN_CONTEXT_EXAMPLE = f"""Instruction: Put the orange in the bowl.
Reply:
```pddl
(define (problem put-orange-in-bowl)
  (:domain {DOMAIN_NAME})
  (:objects orange - item bowl - container)
  (:goal (and (in orange bowl))))
```
```json
{{"orange": "orange", "bowl": "bowl"}}
```"""
"""The one in-context example of the prompt (paper Fig. 3A)."""

_PROMPT = """You write PDDL problem files for a mobile manipulator. The domain below is fixed:
use only its types (item, container), predicates and the robot constant `robot`; never
define a domain, actions, predicates or types. Do not write :init: the initial state is measured
by the robot's sensors. Declare every object the instruction mentions as `- item` (something the
robot picks up) or `- container` (something it puts items into), with a lower-case identifier.
The goal is a conjunction of positive atoms. After the PDDL block give a json block mapping
each identifier to the short phrase an open-vocabulary detector should look for.

Domain:
```pddl
{domain}
```

Example:
{example}

Instruction: {instruction}
Reply:"""

_RETRY = """

Your previous reply was:
{reply}

It was rejected for these reasons:
{violations}
Write a corrected reply in the same format."""


class LLMProblemGenerator(ProblemGenerator):
    """The paper's generator: a language model writes the problem skeleton, validated strictly.

    Args:
        model: Any :class:`~anchor.interfaces.LanguageModel` (e.g. ``OpenAIChatModel``).
        max_attempts: How many replies to try; each retry includes the previous violations.
        example: The in-context example (instruction and reply).
    """

    def __init__(
        self, model: LanguageModel, max_attempts: int = 3, example: str = IN_CONTEXT_EXAMPLE
    ) -> None:
        if not isinstance(model, LanguageModel):
            raise AnchorValueError(
                f"model must be a LanguageModel (with complete(prompt) -> str), got "
                f"{type(model).__name__}"
            )
        if not isinstance(max_attempts, int) or max_attempts < 1:
            raise AnchorValueError(f"max_attempts must be an int >= 1, got {max_attempts!r}")
        self.model = model
        self.max_attempts = max_attempts
        self.example = example
        self.last_prompts: tuple[str, ...] = ()
        """The prompts sent during the last :meth:`generate` call."""

    def prompt(self, instruction: str) -> str:
        """The first prompt for ``instruction``: domain, example and instruction."""
        return _PROMPT.format(
            domain=domain_text().strip(), example=self.example, instruction=instruction
        )

    def generate(self, instruction: str) -> TaskSpec:
        """Ask the model for the problem and validate its reply, retrying with the errors.

        Raises:
            ProblemValidationError: No reply validated within ``max_attempts``; lists every
                violation of every attempt.
            AnchorAdapterError: The model raised a non-anchor exception or returned non-text.
            AnchorTimeoutError: The model timed out (from the model adapter).
        """
        text = _clean_instruction(instruction)
        prompt = self.prompt(text)
        prompts: list[str] = []
        all_violations: list[str] = []
        for attempt in range(1, self.max_attempts + 1):
            prompts.append(prompt)
            self.last_prompts = tuple(prompts)
            try:
                reply = self.model.complete(prompt)
            except AnchorError:
                raise
            except Exception as exc:
                raise AnchorAdapterError(
                    f"language model {type(self.model).__name__} raised {type(exc).__name__}: {exc}"
                ) from exc
            if not isinstance(reply, str):
                raise AnchorAdapterError(
                    f"language model returned {type(reply).__name__}, expected text"
                )
            try:
                spec = parse_problem_reply(reply)
            except ProblemValidationError as exc:
                all_violations += [f"attempt {attempt}: {v}" for v in exc.violations]
                prompt = self.prompt(text) + _RETRY.format(
                    reply=reply[:4000], violations="\n".join(f"- {v}" for v in exc.violations)
                )
                continue
            return TaskSpec(spec.objects, spec.goal, text)
        raise ProblemValidationError(all_violations)
