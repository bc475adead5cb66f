"""Problem generators: instruction -> :class:`TaskSpec` (paper Sec. III-A.3, Fig. 3A).

:class:`TemplateProblemGenerator` is the offline, deterministic default: the instruction grammar
of :mod:`anchor.planning.grammar`. :class:`LLMProblemGenerator` is the paper's path: a language model writes the
``problem.pddl`` skeleton from the fixed domain, one in-context example and the instruction; the
reply is validated strictly (:func:`anchor.planning.validate.parse_problem_reply`) and, on a
violation, the model is asked again with the errors, up to ``max_attempts`` times.
"""

from __future__ import annotations

import abc
from typing import Literal

from anchor.errors import AnchorAdapterError, AnchorError, AnchorValueError
from anchor.interfaces import LanguageModel
from anchor.planning import grammar
from anchor.planning.domain import DOMAIN_NAME, ROBOT, domain_text
from anchor.planning.grammar import CountFn, clean_instruction
from anchor.planning.planner import Planner
from anchor.planning.search import ReferencePlanner
from anchor.planning.spec import TaskSpec
from anchor.planning.validate import ProblemValidationError, parse_problem_reply
from anchor.predicates.state import Atom, SymbolicState

__all__ = [
    "IN_CONTEXT_EXAMPLE",
    "LLMProblemGenerator",
    "ProblemGenerator",
    "TemplateProblemGenerator",
]


class ProblemGenerator(abc.ABC):
    """Turns a natural-language instruction into a :class:`TaskSpec`."""

    @abc.abstractmethod
    def generate(self, instruction: str) -> TaskSpec:
        """The task the instruction asks for.

        Raises:
            AnchorParseError: The instruction could not be understood; the message says what was.
        """


# --------------------------------------------------------------------------- template generator


class TemplateProblemGenerator(ProblemGenerator):
    """Offline, deterministic parsing with the instruction grammar of :mod:`anchor.planning.grammar`.

    Places ("put the apple and the pear in the bowl", "move the bottle from the table to the
    shelf"), picks ("pick up the cup"), finds ("look for the keys"), their combinations ("pick
    up the cup and put it in the sink", "X in Y and Z in W"), counts ("both apples", "two
    oranges", "all the apples") and source phrases (a region hint); adjectives stay in the
    detector phrase. Everything else is refused with the unparsed part quoted.

    Args:
        count: How many objects answer a detector phrase now (e.g. from the anchors); lets open
            counts ("all the apples", "the apples") expand to every matching object. Without
            it those are refused with a request for the number.
    """

    def __init__(self, count: CountFn | None = None) -> None:
        if count is not None and not callable(count):
            raise AnchorValueError(f"count must be a function phrase -> int, got {count!r}")
        self.count = count

    def generate(self, instruction: str) -> TaskSpec:
        """Parse ``instruction`` into a task.

        Raises:
            AnchorParseError: The instruction is outside the grammar; the message quotes the
                part that could not be parsed, lists the supported forms and points to
                :class:`LLMProblemGenerator`.
        """
        return grammar.parse(instruction, self.count)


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

    A reply must parse and make sense (:func:`~anchor.planning.validate.parse_problem_reply`
    with the instruction: one ``holding`` at most, no ``near``/``aligned`` goals, short detector
    phrases, only objects the instruction names), and its goal must be reachable: ``planner``
    plans it from a state with an empty hand and nothing found yet. Any violation, or the
    planner's verdict, goes back to the model in the next prompt.

    Args:
        model: Any :class:`~anchor.interfaces.LanguageModel` (e.g. ``OpenAIChatModel``).
        max_attempts: How many replies to try; each retry includes the previous violations.
        example: The in-context example (instruction and reply).
        planner: Checks that the goal is reachable (default: the in-process
            :class:`~anchor.planning.search.ReferencePlanner`); ``None`` skips the check.
    """

    def __init__(
        self,
        model: LanguageModel,
        max_attempts: int = 3,
        example: str = IN_CONTEXT_EXAMPLE,
        planner: Planner | Literal["reference"] | None = "reference",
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
        self.planner: Planner | None = (
            ReferencePlanner(max_expansions=20_000, cache_size=0)
            if planner == "reference"
            else planner  # type: ignore[assignment]
        )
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
        text = clean_instruction(instruction)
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
                spec = parse_problem_reply(reply, instruction=text)
                violations = self._unreachable(spec)
            except ProblemValidationError as exc:
                violations = list(exc.violations)
            if violations:
                all_violations += [f"attempt {attempt}: {v}" for v in violations]
                prompt = self.prompt(text) + _RETRY.format(
                    reply=reply[:4000], violations="\n".join(f"- {v}" for v in violations)
                )
                continue
            return TaskSpec(spec.objects, spec.goal, text)
        raise ProblemValidationError(all_violations)

    def _unreachable(self, spec: TaskSpec) -> list[str]:
        """The planner's verdict when the goal cannot be reached from an empty-handed start."""
        if self.planner is None:
            return []
        start = SymbolicState.from_atoms([Atom("handempty", (ROBOT,))])
        result = self.planner.plan(spec, start)
        if result.solved:
            return []
        return [
            f"the planner finds no plan for this goal from a state with an empty hand "
            f"({result.status.value}: {result.message[:200]}); change the goal"
        ]
