"""The offline instruction grammar: household English -> :class:`TaskSpec`, deterministic.

A small recursive-descent parser over words (no network, no model). What it understands::

    instruction := clause ((',' | 'and' | 'then' | 'and then') clause)*
    clause      := PLACE items [source] [particle] DEST object [source]     (in X Y)
                 | items DEST object                     (verb elided: "... and Y in W")
                 | PICK items [source]                    (holding robot X; one object)
                 | FIND items [location]                  (found X)
    items       := noun-phrase ((',' | 'and' | ', and') noun-phrase)* | 'it' | 'them'
    noun-phrase := [determiner | quantifier] adjective* noun      (at most four words)
    source      := ('from' | 'out of' | 'off') noun-phrase       -> region hint of the items

* **Quantifiers**: "a", "one", "the" + singular noun = one object; "both" = two; "two" ..
  "ten" or a digit = that many; "all (of) the", "every", "each" and a definite plural
  ("the apples") leave the count open: every matching anchor, if the generator was given a
  ``count`` function, else refused with a request for the number. Several objects of one phrase
  are named ``apple_1``, ``apple_2``, ... and share the singular detector phrase ``"apple"``.
* **Adjectives** stay in the detector phrase ("the red mug" -> ``red_mug`` / ``"red mug"``).
* **Sources** ("from the table", "out of the box", "in the kitchen" after a pick or find verb)
  become :attr:`TaskObject.region`, a hint for ``obj_find``, never part of the name.
* **Pronouns** "it" / "them" refer to the previous clause's objects ("pick up the cup and put
  it in the sink" -> ``(in cup sink)``). Clauses describe one final state: a later clause that
  undoes an earlier one is refused.
* **Refused**, with the part that could not be parsed quoted: negation ("not", "don't"),
  conditions ("if", "unless", "when"), repetition ("twice", "again"), spatial relations ("next
  to", "behind", "under"), disjunction ("or"), vague counts ("some", "a few"), relative
  references ("the other", "the nearest") and anything else outside the forms above.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import NoReturn

from anchor.errors import AnchorParseError, AnchorValueError
from anchor.planning.domain import RESERVED_NAMES, ROBOT
from anchor.planning.spec import TaskObject, TaskSpec
from anchor.predicates.state import Atom

__all__ = ["MAX_INSTRUCTION_CHARS", "SUPPORTED_FORMS", "CountFn", "clean_instruction", "parse"]

MAX_INSTRUCTION_CHARS = 300
"""Longest instruction accepted (characters)."""

SUPPORTED_FORMS = (
    "'put/place/move/drop/tidy/throw X in/into/on/onto/to Y' (several X joined by 'and' or "
    "commas, several clauses joined by 'and'/'then'), 'pick up/grab/get/fetch X' (one object), "
    "'pick up X and put it in Y', 'find/look for X', counts 'a/the/both/two/all the X', "
    "sources 'from/out of Z'"
)
"""The supported forms, in one line (quoted by every refusal)."""

CountFn = Callable[[str], int]
"""How many objects currently answer a detector phrase (used to expand open counts)."""

_PLACE = frozenset(
    {"put", "place", "move", "drop", "throw", "toss", "set", "carry", "transfer", "stick"}
    | {"stash", "store", "dump", "return", "load", "tidy", "pop", "slide", "leave", "insert"}
    | {"deposit", "stow", "pack"}
)
_PICK = frozenset({"grab", "fetch", "get", "lift", "hold", "grasp", "collect", "retrieve", "pick"})
_EITHER = frozenset({"bring", "take"})
_FIND = frozenset({"find", "locate", "spot"})
_VERBS = _PLACE | _PICK | _EITHER | _FIND
_DEST = frozenset({"in", "into", "inside", "on", "onto", "to", "within"})
_SOURCE = frozenset({"from", "outof", "off"})
_LOCATION = frozenset({"in", "on", "at", "inside"})
_PARTICLES = frozenset({"up", "away", "back", "down"})
_SEPARATORS = frozenset({",", "and", "then", "also"})
_LIST = frozenset({",", "and"})
_DETERMINERS = frozenset({"the", "this", "my", "your", "our", "his", "her", "their", "its"})
_INDEFINITE = frozenset({"a", "an", "one"})
_NUMBERS = {
    "two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "seven": 7, "eight": 8, "nine": 9,
    "ten": 10,
}  # fmt: skip
_OPEN = frozenset({"all", "every", "each"})
_PRONOUNS = frozenset({"it", "them"})
_STOP = _DEST | _SOURCE | _LOCATION | _PARTICLES | _SEPARATORS | {"me", "for", "of"}
_MAX_COUNT = 10
_MAX_WORDS = 4

_REFUSED: tuple[tuple[frozenset[str], str], ...] = (
    (
        frozenset({"not", "don't", "dont", "never", "no", "without", "except", "nor"}),
        "negation is not supported; say only what should be done",
    ),
    (
        frozenset({"if", "unless", "when", "whenever", "until", "while", "before", "after"})
        | {"otherwise"},
        "conditions are not supported; say what to do unconditionally",
    ),
    (
        frozenset({"twice", "thrice", "again", "times", "repeatedly", "daily"}),
        "repetition is not supported: the goal is one final state",
    ),
    (
        frozenset({"next", "beside", "besides", "near", "nearby", "behind", "under", "below"})
        | {"underneath", "beneath", "above", "over", "between", "left", "right", "front"}
        | {"around", "across", "against", "along", "outside", "by"},
        "spatial relations other than in/on are not supported",
    ),
    (
        frozenset({"eleven", "twelve", "dozen", "dozens", "hundred", "hundreds", "thousand"}),
        "counts above ten are not supported",
    ),
    (frozenset({"or", "either"}), "alternatives ('or') are not supported; choose one"),
    (
        frozenset({"some", "few", "several", "many", "most", "any", "couple"}),
        "vague counts are not supported; say how many ('two apples', 'all the apples')",
    ),
    (
        frozenset({"other", "another", "same", "nearest", "closest", "farthest", "furthest"})
        | {"leftmost", "rightmost", "biggest", "smallest", "largest", "last"},
        "relative references are not supported; name the object by what it looks like",
    ),
    (
        frozenset({"everything", "anything", "something", "stuff", "things", "that", "those"})
        | {"these", "they"},
        "say which objects (e.g. 'the red mug')",
    ),
)
_PLURAL_ONLY = frozenset(
    {"keys", "sunglasses", "scissors", "headphones", "earphones", "pliers", "tongs"}
    | {"jeans", "pants", "shorts", "binoculars", "tweezers", "clothes"}
)
_IRREGULAR = {
    "knives": "knife", "forks": "fork", "leaves": "leaf", "loaves": "loaf", "shelves": "shelf",
    "children": "child", "mice": "mouse", "feet": "foot", "teeth": "tooth", "dice": "die",
    "potatoes": "potato", "tomatoes": "tomato", "mangoes": "mango", "dishes": "dish",
    "boxes": "box", "glasses": "glass", "brushes": "brush", "batteries": "battery",
}  # fmt: skip
_WORD = re.compile(r"^[a-z][a-z0-9'\-]*$")
_POLITE_PREFIX = re.compile(
    r"^(?:(?:please|kindly|hey|ok|okay|robot|now|go and|i want you to|i'd like you to|i need "
    r"you to)\s*,?\s+|(?:can|could|would|will)\s+you\s+(?:please\s+)?)+"
)
_POLITE_SUFFIX = re.compile(r"(?:\s*,?\s+(?:please|for me|thanks|thank you|now))+$")
_MULTIWORD = (
    (re.compile(r"\bon top of\b"), "onto"),
    (re.compile(r"\binside of\b"), "inside"),
    (re.compile(r"\bin to\b"), "into"),
    (re.compile(r"\bon to\b"), "onto"),
    (re.compile(r"\bout of\b"), "outof"),
    (re.compile(r"\boff of\b"), "off"),
    (re.compile(r"\b(?:look|search|hunt) (?:around )?for\b"), "find"),
    (re.compile(r"\bwhere (?:is|are)\b"), "find"),
    (re.compile(r"\b(?:hand|give) me\b"), "bring me"),
    (re.compile(r"\bdo not\b"), "don't"),
    (re.compile(r"\ba couple of\b"), "couple"),
    (re.compile(r"\ba few\b"), "few"),
    (re.compile(r"\b(all|both) of\b"), r"\1"),
    (re.compile(r"\bplease\b\s*"), ""),
    (re.compile(r"(^|,\s*|\band\s+|\bthen\s+)first\s+"), r"\1"),
)


def clean_instruction(instruction: object) -> str:
    """The instruction with whitespace collapsed, checked for type, emptiness and length.

    Raises:
        AnchorParseError: Not text, empty, or longer than :data:`MAX_INSTRUCTION_CHARS`.
    """
    if not isinstance(instruction, str):
        raise AnchorParseError(f"an instruction must be text, got {type(instruction).__name__}")
    text = " ".join(instruction.split())
    if not text:
        raise AnchorParseError(
            "the instruction is empty; say what to do, e.g. 'put the orange in the bowl'"
        )
    if len(text) > MAX_INSTRUCTION_CHARS:
        raise AnchorParseError(
            f"the instruction has {len(text)} characters; at most {MAX_INSTRUCTION_CHARS} are "
            "accepted"
        )
    return text


def singular(noun: str) -> tuple[str, bool]:
    """The singular of ``noun`` and whether it was plural (``"apples"`` -> ``("apple", True)``)."""
    if noun in _PLURAL_ONLY:
        return noun, False
    if noun in _IRREGULAR:
        return _IRREGULAR[noun], True
    if len(noun) > 3 and noun.endswith("ies"):
        return noun[:-3] + "y", True
    if len(noun) > 3 and noun.endswith(("ches", "shes", "xes", "sses", "zes")):
        return noun[:-2], True
    if len(noun) > 2 and noun.endswith("s") and not noun.endswith(("ss", "us", "is", "'s")):
        return noun[:-1], True
    return noun, False


@dataclass(frozen=True, slots=True)
class _Phrase:
    """One noun phrase: detector words (singular head), count and where it was written."""

    words: tuple[str, ...]
    count: int | None
    """How many objects; ``None`` = open (every matching anchor)."""
    text: str
    """The phrase as written (for messages)."""
    span: tuple[int, int]
    """Token positions ``[start, end)`` of the phrase."""


@dataclass(frozen=True, slots=True)
class _Clause:
    kind: str
    """``"place"``, ``"pick"`` or ``"find"``."""
    items: tuple[str, ...]
    """Task-object names of the clause's objects."""
    container: str = ""


class _Parser:
    """One parse of one instruction (tokens, position, declared objects, clauses)."""

    def __init__(self, raw: str, tokens: list[str], count: CountFn | None) -> None:
        self.raw = raw
        self.tokens = tokens
        self.pos = 0
        self.count = count
        self.kinds: dict[str, tuple[str, str, str]] = {}
        """name -> (kind, phrase, region hint), in declaration order."""
        self.clauses: list[_Clause] = []
        self.by_phrase: dict[tuple[tuple[str, ...], int | None], tuple[str, ...]] = {}

    # ------------------------------------------------------------------ helpers
    def fail(self, why: str, start: int | None = None, end: int | None = None) -> NoReturn:
        lo = self.pos if start is None else start
        part = " ".join(self.tokens[lo : len(self.tokens) if end is None else end]).replace(
            " , ", ", "
        )
        where = f" (could not parse {part!r})" if part else ""
        raise AnchorParseError(
            f"cannot parse the instruction {self.raw!r}: {why}{where}. Supported: "
            f"{SUPPORTED_FORMS}. For free-form instructions use LLMProblemGenerator with a "
            "language model."
        )

    def peek(self, offset: int = 0) -> str:
        i = self.pos + offset
        return self.tokens[i] if i < len(self.tokens) else ""

    def at_end(self) -> bool:
        return self.pos >= len(self.tokens)

    def skip(self, words: frozenset[str]) -> None:
        while self.peek() in words:
            self.pos += 1

    # ------------------------------------------------------------------ grammar
    def parse(self) -> TaskSpec:
        self.refuse_unsupported()
        self.clause()
        while not self.at_end():
            sep = self.pos
            self.separator()
            if self.at_end():
                self.fail("the instruction ends after a conjunction", sep)
            if self.peek() in _VERBS:
                self.clause()
            elif self.clauses and self.clauses[-1].kind == "place":
                self.place(None)
            else:
                self.fail("expected a new instruction (a verb) after the conjunction")
        return self.spec()

    def refuse_unsupported(self) -> None:
        for i, token in enumerate(self.tokens):
            if token.endswith("n't"):
                self.fail(_REFUSED[0][1], i)
            for words, why in _REFUSED:
                if token in words:
                    self.fail(why, i)
            if token != "," and not (_WORD.match(token) or token.isdigit()):
                self.fail(f"{token!r} is not a plain word", i, i + 1)

    def separator(self) -> None:
        if self.peek() not in _SEPARATORS:
            self.fail("expected 'and', ',' or 'then' between instructions")
        self.skip(_SEPARATORS)

    def clause(self) -> None:
        start = self.pos
        verb = self.peek()
        if verb not in _VERBS:
            if verb in _DEST or verb in _DETERMINERS:
                self.fail("the instruction has no verb", start)
            self.fail(f"the verb {verb!r} is not a supported action", start, start + 1)
        self.pos += 1
        if verb == "pick":
            if self.peek() == "up":
                self.pos += 1
            elif "up" not in self.tokens[self.pos :]:
                self.fail("'pick' needs 'up' ('pick up the cup')", start)
        if verb in _FIND:
            self.find()
            return
        me = self.peek() == "me"
        if me:
            self.pos += 1
        self.skip(_PARTICLES)
        if self.peek() in _DEST:
            self.fail(f"understood the verb {verb!r} but no object before the destination")
        items, _ = self.items(verb)
        self.skip(_PARTICLES)
        if self.peek() in _DEST and self.peek(1) != "me" and verb not in _PICK | {"pick"}:
            self.place(items)
            return
        if self.peek() in ("to", "for") and self.peek(1) == "me":
            self.pos += 2
            me = True
        if verb in _PLACE and not me:
            self.fail(
                f"understood the verb {verb!r} and {self.text(items)!r} but no destination "
                "('in/into/on/onto Y')"
            )
        if verb in _PICK | {"pick"} and self.peek() in _DEST - _LOCATION:
            self.fail(f"'{verb}' takes the object to the robot's hand, not to a destination")
        self.pick(items)

    def text(self, items: tuple[str, ...]) -> str:
        return ", ".join(self.kinds[n][1] for n in items)

    def items(self, verb: str) -> tuple[tuple[str, ...], str]:
        """The clause's objects (names, declared as items) and their region hint."""
        if self.peek() in _PRONOUNS:
            start = self.pos
            pronoun = self.tokens[self.pos]
            self.pos += 1
            if not self.clauses:
                self.fail(f"{pronoun!r} does not refer to anything said before", start, start + 1)
            previous = self.clauses[-1].items
            if pronoun == "it" and len(previous) != 1:
                self.fail(
                    f"'it' is ambiguous after {len(previous)} objects; name the object",
                    start,
                    start + 1,
                )
            return previous, self.source()
        phrases = [self.phrase(f"the verb {verb!r}")]
        while self.peek() in (",", "and") and self.list_continues():
            self.skip(_LIST)
            phrases.append(self.phrase(f"the verb {verb!r}"))
        region = self.source()
        names: list[str] = []
        for phrase in phrases:
            for name in self.declare(phrase, "item", region):
                if name not in names:
                    names.append(name)
        return tuple(names), region

    def list_continues(self) -> bool:
        """Whether the ',' / 'and' at the cursor joins another object rather than a clause."""
        i = self.pos
        while i < len(self.tokens) and self.tokens[i] in _LIST:
            i += 1
        return i < len(self.tokens) and self.tokens[i] not in _VERBS | {"then", "also"}

    def phrase(self, what: str) -> _Phrase:
        start = self.pos
        count: int | None = 1
        explicit = False
        token = self.peek()
        if token in _OPEN:
            self.pos += 1
            count, explicit = None, True
            self.skip(_DETERMINERS)
        elif token == "both":
            self.pos += 1
            count, explicit = 2, True
            self.skip(_DETERMINERS)
        elif token in _INDEFINITE:
            self.pos += 1
            explicit = True
        elif token in _DETERMINERS:
            self.pos += 1
        if not explicit and (self.peek() in _NUMBERS or self.peek().isdigit()):
            number = self.peek()
            count = _NUMBERS.get(number) or int(number)
            explicit = True
            self.pos += 1
            if not 1 <= count <= _MAX_COUNT:
                self.fail(f"a count must be 1 to {_MAX_COUNT}", start, self.pos)
        words: list[str] = []
        while not self.at_end() and self.peek() not in _STOP:
            words.append(self.peek())
            self.pos += 1
        if self.peek() == "of":
            self.fail("'of' phrases are not supported; name the object directly", start)
        if not words:
            if self.at_end() or self.peek() in _SEPARATORS:
                self.fail(f"understood {what} but no object", start)
            self.fail(f"understood {what} but no object before {self.peek()!r}", start)
        if len(words) > _MAX_WORDS or any(w.isdigit() or w in _DETERMINERS for w in words):
            self.fail(
                f"{' '.join(words)!r} is not an object phrase (one to four plain words)",
                start,
                self.pos,
            )
        if words == [ROBOT]:
            self.fail("'robot' is the robot itself, not an object", start, self.pos)
        head, plural = singular(words[-1])
        if plural and not explicit:
            count = None  # "the apples", "apples": every matching object
        if plural and explicit and count == 1:
            self.fail(f"{' '.join(words)!r} is plural but the count is one", start, self.pos)
        text = " ".join(self.tokens[start : self.pos])
        return _Phrase((*words[:-1], head), count, text, (start, self.pos))

    def source(self) -> str:
        """An optional 'from / out of / off Z' (or 'in / on Z' after a pick): the region hint."""
        if self.peek() not in _SOURCE:
            return ""
        self.pos += 1
        phrase = self.phrase("a source ('from ...')")
        return " ".join(phrase.words)

    def declare(self, phrase: _Phrase, kind: str, region: str) -> tuple[str, ...]:
        key = (phrase.words, phrase.count)
        known = self.by_phrase.get(key)
        if known is not None:
            for name in known:
                if self.kinds[name][0] != kind:
                    self.fail(
                        f"{phrase.text!r} is used both as an item and as a container", *phrase.span
                    )
            return known
        detector = " ".join(phrase.words)
        count = phrase.count
        if count is None:
            if kind == "container":
                self.fail(f"{phrase.text!r}: give one destination, not several", *phrase.span)
            if self.count is None:
                self.fail(
                    f"{phrase.text!r} does not say how many; say 'two {phrase.words[-1]}s' or "
                    f"'both {phrase.words[-1]}s' (the count is only open when the generator "
                    "can count the objects in view)",
                    *phrase.span,
                )
            count = int(self.count(detector))
            if count < 1:
                self.fail(f"no {detector!r} is in view to count for {phrase.text!r}", *phrase.span)
            count = min(count, _MAX_COUNT)
        base = _identifier(detector)
        if kind == "container" and count != 1:
            self.fail(f"{phrase.text!r}: give one destination, not {count}", *phrase.span)
        names = (base,) if count == 1 else tuple(f"{base}_{k}" for k in range(1, count + 1))
        for name in names:
            previous = self.kinds.get(name)
            if previous is not None:
                if previous[0] != kind:
                    self.fail(
                        f"{phrase.text!r} is used both as an item and as a container", *phrase.span
                    )
                continue
            try:
                TaskObject(name, kind, detector, region)  # type: ignore[arg-type]
            except AnchorValueError as exc:
                self.fail(str(exc).rstrip("."), *phrase.span)
            self.kinds[name] = (kind, detector, region)
        self.by_phrase[key] = names
        return names

    def place(self, items: tuple[str, ...] | None) -> None:
        if items is None:
            start = self.pos
            items, _ = self.items("put")
            self.skip(_PARTICLES)
            if self.peek() not in _DEST:
                self.fail("expected a destination ('in/into/on/onto Y') for these objects", start)
        self.pos += 1  # the destination preposition
        target = self.phrase("the destination")
        for name in items:
            if self.kinds[name][1] == " ".join(target.words):
                self.fail(f"{target.text!r} cannot be put into itself", *target.span)
        (container,) = self.declare(target, "container", "")
        late = self.source()
        if late:
            for name in items:
                kind, detector, hint = self.kinds[name]
                self.kinds[name] = (kind, detector, hint or late)
        self.skip(_PARTICLES)
        if self.peek() in _DEST:
            self.fail("one destination per object; this has another preposition")
        self.clauses.append(_Clause("place", items, container))

    def pick(self, items: tuple[str, ...]) -> None:
        if self.peek() in _LOCATION:
            self.pos += 1
            hint = " ".join(self.phrase("a location ('in the kitchen')").words)
            for name in items:
                kind, detector, old = self.kinds[name]
                self.kinds[name] = (kind, detector, old or hint)
        self.clauses.append(_Clause("pick", items))

    def find(self) -> None:
        items, _ = self.items("find")
        self.pick(items)  # the same optional location
        last = self.clauses.pop()
        self.clauses.append(_Clause("find", last.items))

    # ------------------------------------------------------------------ semantics
    def spec(self) -> TaskSpec:
        """The final state the clauses describe, in order; conflicts are refused."""
        final: dict[str, Atom] = {}
        for clause in self.clauses:
            for name in clause.items:
                before = final.get(name)
                if clause.kind == "place":
                    atom = Atom("in", (name, clause.container))
                    if before is not None and before.predicate == "in" and before != atom:
                        self.fail(
                            f"{self.kinds[name][1]!r} is put in two places; the goal is one "
                            "final state",
                            0,
                            0,
                        )
                    final[name] = atom
                elif clause.kind == "pick":
                    if before is not None and before.predicate == "in":
                        self.fail(
                            f"a later step takes {self.kinds[name][1]!r} out again; the goal is "
                            "one final state",
                            0,
                            0,
                        )
                    final[name] = Atom("holding", (ROBOT, name))
                elif before is None:
                    final[name] = Atom("found", (name,))
        held = [n for n, a in final.items() if a.predicate == "holding"]
        if len(held) > 1:
            self.fail(
                f"the robot has one gripper and can hold one object, not {len(held)} "
                f"({self.text(tuple(held))}); say where to put them",
                0,
                0,
            )
        used = {arg for atom in final.values() for arg in atom.args}
        objects = tuple(
            TaskObject(name, kind, phrase, region)  # type: ignore[arg-type]
            for name, (kind, phrase, region) in self.kinds.items()
            if name in used
        )
        return TaskSpec(objects, frozenset(final.values()), self.raw)


def _identifier(phrase: str) -> str:
    name = re.sub(r"[^a-z0-9_]", "", phrase.replace(" ", "_").replace("-", "_"))
    if not name or not name[0].isalpha():
        name = f"obj_{name}"
    if name in RESERVED_NAMES:
        name = f"{name}_obj"
    return name


def _tokens(text: str) -> list[str]:
    return re.sub(r"\s*,\s*", " , ", text).split()


def parse(instruction: str, count: CountFn | None = None) -> TaskSpec:
    """Parse ``instruction`` with the grammar of this module.

    Args:
        instruction: The household instruction (at most 300 characters).
        count: How many objects answer a detector phrase now (e.g. from the world model's
            anchors); open counts ("all the apples") are refused without it.

    Raises:
        AnchorParseError: The instruction is outside the grammar; the message quotes the part
            that could not be parsed and lists the supported forms.
    """
    raw = clean_instruction(instruction)
    text = raw.lower().strip().rstrip(".!?;").strip()
    text = _POLITE_PREFIX.sub("", text)
    text = _POLITE_SUFFIX.sub("", text).strip()
    for pattern, repl in _MULTIWORD:
        text = pattern.sub(repl, text)
    if not text.isascii():
        raise AnchorParseError(
            f"cannot parse the instruction {raw!r}: it contains non-ASCII characters. "
            f"Supported: {SUPPORTED_FORMS}. For free-form instructions use LLMProblemGenerator "
            "with a language model."
        )
    tokens = _tokens(text)
    parser = _Parser(raw, tokens, count)
    if not tokens:
        parser.fail("no words are left after removing politeness")
    return parser.parse()
