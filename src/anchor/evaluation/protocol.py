"""The paper's evaluation protocol (§IV-A/B): levels, methods, trials, seeds and the paper's numbers.

A trial is one episode ``(method, level, seed, scenario, category)``. :func:`trial_specs` lays
out the same ``(level, index) -> (seed, scenario, category)`` grid for every method, so every
method meets exactly the same episodes: trial ``i`` of level ``L`` alternates the two
environments (``lab``, ``home_office``) and cycles through the five object categories, and its
seed is derived from ``(base_seed, L, i)`` by :class:`numpy.random.SeedSequence`.

Seeds come in named sets (:data:`SEED_SETS`), each a base seed of that grid: ``calibration``
(studies of the simulator itself, e.g. the sensitivity sweep), ``dev`` (tracing and debugging
a method) and ``test`` (the reported numbers; the default of ``anchor bench paper``; never
traced while a method is being changed). Every method runs with the same simulator settings,
:class:`anchor.sim.SimSettings`' defaults (:func:`protocol_settings`), each justified in its
docstring; nothing in the protocol fits them to a method's results.
"""

from __future__ import annotations

import dataclasses
import enum
import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from anchor.errors import AnchorValueError

__all__ = [
    "CATEGORIES",
    "DEFAULT_SEED_SET",
    "DEFAULT_TRIALS",
    "LEVELS",
    "PAPER",
    "SCENARIOS",
    "SEED_SETS",
    "Method",
    "TrialSpec",
    "parse_levels",
    "parse_methods",
    "protocol_settings",
    "seed_set_base",
    "trial_seed",
    "trial_specs",
]

LEVELS: tuple[int, ...] = (1, 2, 3)
"""Level 1 (target in the initial field of view), 2 (out of sight: exploration and long-range
navigation), 3 (level 2 plus unannounced disturbances)."""

SCENARIOS: tuple[str, ...] = ("lab", "home_office")
"""The two environments of §IV-A."""

CATEGORIES: tuple[str, ...] = ("orange", "apple", "mug", "bottle", "block")
"""The five object categories of §IV-A (the simulator's target categories)."""

DEFAULT_TRIALS = 20
"""Trials per level (§IV-A)."""

SEED_SETS: dict[str, int] = {
    "calibration": 1000,
    "dev": 0,
    "test": 730_861,
}
"""Named seed sets: set name -> base seed of the trial grid (:func:`trial_seed`).

* ``calibration`` (1000): studies of the simulator (the sensitivity sweep's default). The
  simulator's settings are not fitted on it or on any other set.
* ``dev`` (0): where methods are traced and debugged (the seed of the earlier committed reports,
  whose failing trials were traced while the agent was being changed).
* ``test`` (730861): the reported numbers. Drawn once and not traced while a method is being
  changed; a trial of this set that is looked into is a reason to draw a new test set.
"""

DEFAULT_SEED_SET = "test"
"""The seed set ``anchor bench paper`` runs by default."""


def seed_set_base(name: str) -> int:
    """The base seed of the seed set ``name``.

    Raises:
        AnchorValueError: An unknown set name.
    """
    try:
        return SEED_SETS[name]
    except KeyError:
        raise AnchorValueError(
            f"unknown seed set {name!r}; choose from {sorted(SEED_SETS)}"
        ) from None


def protocol_settings(**overrides: Any) -> dict[str, Any]:
    """The simulator settings of the protocol as a JSON-ready mapping (stored in reports).

    Args:
        overrides: :class:`anchor.sim.SimSettings` fields to change (the sensitivity sweep's
            grid points); none for the protocol itself.

    Raises:
        AnchorValueError: An unknown field or an invalid value.
    """
    from anchor.sim.settings import SimSettings

    names = {f.name for f in dataclasses.fields(SimSettings)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise AnchorValueError(f"unknown SimSettings field(s) {unknown}; valid: {sorted(names)}")
    data = dataclasses.asdict(dataclasses.replace(SimSettings(), **overrides))
    return dict(json.loads(json.dumps(data)))


class Method(enum.Enum):
    """The compared methods (§IV-B, §IV-E)."""

    OKROBOT = "okrobot"
    """OK-Robot*: OK-Robot's endpoint rule, one grasp, no base refinement, no recovery."""
    ANCHOR = "anchor"
    """The full ANCHOR agent."""
    ANCHOR_NO_ALIGN = "anchor_no_align"
    """ANCHOR without operability-aware base alignment."""
    ANCHOR_NO_RECOVERY = "anchor_no_recovery"
    """ANCHOR without hierarchical recovery (terminates on the first anomaly)."""

    @property
    def label(self) -> str:
        """The row label the paper's tables use."""
        return _LABELS[self]


_LABELS = {
    Method.OKROBOT: "OK-Robot*",
    Method.ANCHOR: "ANCHOR",
    Method.ANCHOR_NO_ALIGN: "w/o Base Alignment",
    Method.ANCHOR_NO_RECOVERY: "w/o Hier. Recovery",
}


@dataclass(frozen=True, slots=True)
class TrialSpec:
    """One episode of the protocol (picklable, JSON-friendly)."""

    method: str
    """A :class:`Method` value."""
    level: int
    """Difficulty level, 1-3."""
    index: int
    """Trial number within the level, from 0."""
    seed: int
    """Episode seed (the same for every method)."""
    scenario: str
    """Environment name (:data:`SCENARIOS`)."""
    category: str
    """Target object category (:data:`CATEGORIES`)."""

    @property
    def key(self) -> str:
        """A unique, sortable id, e.g. ``"anchor-L2-007"``."""
        return f"{self.method}-L{self.level}-{self.index:03d}"


def trial_seed(base_seed: int, level: int, index: int) -> int:
    """The episode seed of trial ``index`` of ``level`` (a 32-bit int, method-independent)."""
    state = np.random.SeedSequence([int(base_seed), int(level), int(index)]).generate_state(1)
    return int(state[0])


def trial_specs(
    methods: Sequence[Method],
    levels: Sequence[int] = LEVELS,
    trials: int = DEFAULT_TRIALS,
    base_seed: int = 0,
) -> list[TrialSpec]:
    """All trials, ordered method-major, then level, then index.

    Raises:
        AnchorValueError: No methods, an unknown level, or ``trials < 1``.
    """
    if not methods:
        raise AnchorValueError("at least one method is required")
    if trials < 1:
        raise AnchorValueError(f"trials per level must be >= 1, got {trials}")
    for level in levels:
        if level not in LEVELS:
            raise AnchorValueError(f"unknown level {level!r}; valid levels are {list(LEVELS)}")
    specs = []
    for method in methods:
        for level in levels:
            for i in range(trials):
                specs.append(
                    TrialSpec(
                        method=method.value,
                        level=int(level),
                        index=i,
                        seed=trial_seed(base_seed, level, i),
                        scenario=SCENARIOS[i % len(SCENARIOS)],
                        category=CATEGORIES[(i // len(SCENARIOS)) % len(CATEGORIES)],
                    )
                )
    return specs


def parse_levels(text: str) -> tuple[int, ...]:
    """Parse ``"1,2,3"`` into levels.

    Raises:
        AnchorValueError: Empty, non-integer, duplicate or unknown levels.
    """
    parts = [p.strip() for p in text.split(",") if p.strip()]
    if not parts:
        raise AnchorValueError(f"no level given in {text!r}; use e.g. --levels 1,2,3")
    try:
        levels = tuple(int(p) for p in parts)
    except ValueError:
        raise AnchorValueError(f"levels must be integers like 1,2,3, got {text!r}") from None
    bad = [lv for lv in levels if lv not in LEVELS]
    if bad:
        raise AnchorValueError(f"unknown level(s) {bad}; valid levels are {list(LEVELS)}")
    if len(set(levels)) != len(levels):
        raise AnchorValueError(f"duplicate level in {text!r}")
    return levels


def parse_methods(items: Iterable[str]) -> tuple[Method, ...]:
    """Parse method names (values of :class:`Method`, comma- or space-separated).

    Raises:
        AnchorValueError: An unknown or duplicate name.
    """
    names = [n.strip() for item in items for n in item.split(",") if n.strip()]
    valid = [m.value for m in Method]
    out = []
    for name in names:
        try:
            out.append(Method(name))
        except ValueError:
            raise AnchorValueError(f"unknown method {name!r}; choose from {valid}") from None
    if not out:
        raise AnchorValueError(f"no method given; choose from {valid}")
    if len(set(out)) != len(out):
        raise AnchorValueError(f"duplicate method in {names}")
    return tuple(out)


PAPER: dict[str, dict[str, dict[str, float | str | None]]] = {
    "table2_sr_by_level": {
        "okrobot": {"1": 80.0, "2": 55.0, "3": 25.0, "overall": 53.3},
        "anchor": {"1": 85.0, "2": 75.0, "3": 55.0, "overall": 71.7},
    },
    "table3_overall": {
        "okrobot_orig": {"sr": 58.5, "rr": None, "steps": None, "time_min": None},
        "okrobot": {"sr": 53.3, "rr": None, "steps": 6.2, "time_min": 2.4},
        "anchor": {"sr": 71.7, "rr": 71.4, "steps": 8.5, "time_min": 3.1},
        "anchor_no_align": {"sr": 60.0, "rr": 60.0, "steps": 9.2, "time_min": 3.5},
        "anchor_no_recovery": {"sr": 55.0, "rr": 0.0, "steps": 7.1, "time_min": 2.8},
    },
    "table4_ssr": {
        "okrobot": {"find": 70.0, "align": None, "grasp": 69.2, "place": 88.9},
        "anchor": {"find": 70.0, "align": 92.8, "grasp": 80.0, "place": 100.0},
    },
    "table5_recovery": {
        "okrobot": {"l1": "0/17", "l2": "0/11", "total": "0/28", "rr": 0.0},
        "anchor": {"l1": "13/17", "l2": "7/11", "total": "20/28", "rr": 71.4},
    },
}
"""The paper's reported numbers (percentages; time in minutes), Tables II-V, for comparison."""
