"""The per-cycle trace of an episode: records, JSON Lines I/O and the paper's metrics (§IV-C).

One :class:`TraceRecord` per cycle of the closed loop (kind ``"cycle"``) and one closing record
per episode (kind ``"end"``). A cycle record holds S_t (true atoms and the evidence of every
evaluated atom), the problem hash, the plan, the dispatched action and its outcome, the failure
(if any), the recovery decision (if any), wall-clock timings and the geometry worth drawing
(base poses, refined pose, grasp pose, ...). :func:`write_jsonl` / :func:`read_jsonl` store them,
one JSON object per line; :func:`metrics` recomputes the report numbers from stored traces.

Counting rules used by :func:`metrics` (one *episode* = the records sharing an ``episode`` id):

* **SR**: episodes whose end record has ``success = true`` / episodes.
* **Stage** of an action: ``obj_find`` -> Find, ``align`` -> Align, ``grasp`` -> Grasp,
  ``place`` -> Place (other names are their own stage). A **stage attempt**: an episode in which at
  least one action of that stage was dispatched. A **stage success**: an attempted stage in which
  every distinct dispatched action instance of that stage (name and arguments, e.g.
  ``(obj_find robot orange)`` and ``(obj_find robot bowl)``) succeeded at least once. **SSR** per
  stage = stage successes / stage attempts (``None`` when never attempted, shown as "–").
* An **anomaly** (incident) is opened by the first failure recorded for an action instance that
  has no open incident; later failures of the same action instance join it. Failures whose minimum
  layer is *terminate* (target confirmed missing) are terminal outcomes, not anomalies. The
  incident's **layer** is the highest of the minimum recovery layers of its failures and the
  layers of the L1/L2 decisions taken on it: an anomaly escalated from L1 to L2 counts once, as L2.
  It is **recovered** when that action instance later succeeds, or the episode succeeds, before the
  episode ends (it was resolved without terminating the task); otherwise not.
* **RR** = recovered anomalies / anomalies (L1 and L2 together); ``L1 x/y`` and ``L2 x/y`` are
  recovered / total per layer (Table V).
* **Steps**: dispatched actions (primitive invocations, retries included) per episode.
* **Time**: robot time from the first record to the end record [s] (observation timestamps);
  **wall time** likewise from the host clock. Means are over all episodes.
* **Contacts** (ground truth): the entries of ``geometry.ground_truth.contacts`` on the end record
  (one per contact of the base or arm with the scene, written by the simulator's evaluation), over
  the episodes that carry that list (a trace from a real robot has none: ``None``). **Reported
  collisions**: the method's own view beside it, cycle failures of kind ``collision``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Protocol, runtime_checkable

from anchor.errors import AnchorParseError, AnchorValueError
from anchor.predicates.state import Evidence, SymbolicState
from anchor.recovery.failures import Failure, FailureKind, RecoveryLayer, _jsonable
from anchor.recovery.policy import RecoveryDecision

__all__ = [
    "STAGES",
    "TRACE_FORMAT",
    "HasTrace",
    "Metrics",
    "StageRate",
    "TraceRecord",
    "episode_contacts",
    "evidence_to_dict",
    "metrics",
    "read_jsonl",
    "split_episodes",
    "stage_of",
    "write_jsonl",
]

TRACE_FORMAT = "anchor.trace/1"
"""The ``format`` tag every trace line carries."""

STAGES = ("find", "align", "grasp", "place")
"""The paper's four stages, in task order (Table IV)."""

_STAGE_OF_ACTION = {"obj_find": "find", "align": "align", "grasp": "grasp", "place": "place"}


def stage_of(action: str) -> str:
    """The stage of an action string such as ``"(grasp robot orange)"`` (``""`` when empty)."""
    tokens = action.strip().strip("()").split()
    if not tokens:
        return ""
    name = tokens[0].lower()
    return _STAGE_OF_ACTION.get(name, name)


def evidence_to_dict(evidence: Evidence) -> dict[str, Any]:
    """A JSON-ready mapping of one atom's evidence."""
    return {
        "atom": str(evidence.atom),
        "holds": evidence.holds,
        "values": _jsonable(dict(evidence.values)),
        "thresholds": _jsonable(dict(evidence.thresholds)),
        "margin": _jsonable(evidence.margin),
        "anchors": list(evidence.anchors),
        "note": evidence.note,
    }


def _freeze(data: Mapping[str, Any] | None) -> Mapping[str, Any]:
    return MappingProxyType(_jsonable(dict(data or {})))


@dataclass(frozen=True, slots=True, eq=False)
class TraceRecord:
    """One line of the trace: a cycle of the loop, or the end of an episode."""

    kind: str
    """``"cycle"`` or ``"end"``."""
    episode: str
    """Episode id shared by all records of one run."""
    cycle: int
    """Cycle index t, from 0 (the end record repeats the number of cycles run)."""
    t: float
    """Robot time at the start of the cycle (end record: at the end) [s]."""
    atoms: tuple[str, ...] = ()
    """S_t: the true atoms, sorted, e.g. ``"(found orange)"``."""
    evidence: tuple[Mapping[str, Any], ...] = ()
    """Evidence of every evaluated atom (see :func:`evidence_to_dict`)."""
    problem_hash: str = ""
    """Hash of the rendered ``problem.pddl`` (empty when no planning happened this cycle)."""
    plan: tuple[str, ...] = ()
    """The plan the action came from, e.g. ``("(align robot orange)", "(grasp robot orange)")``."""
    mode: str = ""
    """How the action was chosen: ``"plan"`` (first action of a new plan) or ``"l1_retry"``."""
    action: str = ""
    """The dispatched action (empty when none, e.g. the goal already held)."""
    outcome: str = ""
    """``"succeeded"``, ``"failed"`` or empty when nothing was dispatched."""
    failure: Failure | None = None
    """The failure detected this cycle."""
    decision: RecoveryDecision | None = None
    """The recovery decision taken on it."""
    timings: Mapping[str, float] = field(default_factory=dict)
    """Wall-clock durations [s]: ``perceive_s``, ``plan_s``, ``execute_s``, ``cycle_s``."""
    geometry: Mapping[str, Any] = field(default_factory=dict)
    """World-frame geometry for plots [m, rad]: ``base_pose`` (at the cycle's S_t) and
    ``base_pose_after`` (x, y, theta); ``target_xyz``; ``obj_find``: ``paths`` (list of (K, 2)
    polylines driven), ``viewpoints``; ``align``: ``goal_pose``, ``refined_pose``, ``path_xy``;
    ``grasp``: ``grasp_position`` (3,), ``grasp_rotation`` (3, 3), ``grasp_score``; ``place``:
    ``drop_position``, ``container_xyz``. Keys appear only when the primitive produced them."""
    status: str = ""
    """End record: the episode status (:class:`anchor.agent.EpisodeStatus` value)."""
    success: bool | None = None
    """End record: whether the episode succeeded."""
    wall: float = 0.0
    """Host wall-clock time since the episode started [s]."""
    note: str = ""
    """Free text (the termination reason on the end record)."""

    def __post_init__(self) -> None:
        if self.kind not in ("cycle", "end"):
            raise AnchorValueError(f"TraceRecord.kind must be 'cycle' or 'end', got {self.kind!r}")
        if not (math.isfinite(self.t) and math.isfinite(self.wall)):
            raise AnchorValueError(f"TraceRecord times must be finite, got t={self.t}")
        object.__setattr__(self, "atoms", tuple(str(a) for a in self.atoms))
        object.__setattr__(self, "plan", tuple(str(a) for a in self.plan))
        object.__setattr__(self, "evidence", tuple(_freeze(e) for e in self.evidence))
        object.__setattr__(self, "timings", _freeze(self.timings))
        object.__setattr__(self, "geometry", _freeze(self.geometry))

    @property
    def stage(self) -> str:
        """The stage of the dispatched action (``""`` when none)."""
        return stage_of(self.action)

    @classmethod
    def cycle_record(
        cls, episode: str, cycle: int, t: float, state: SymbolicState | None, **fields: Any
    ) -> TraceRecord:
        """A cycle record with S_t's atoms and evidence filled in from ``state``."""
        atoms: tuple[str, ...] = ()
        evidence: tuple[Mapping[str, Any], ...] = ()
        if state is not None:
            atoms = tuple(str(a) for a in state.sorted_atoms())
            evidence = tuple(
                evidence_to_dict(state.evidence[a]) for a in sorted(state.evidence.keys())
            )
        return cls("cycle", episode, cycle, t, atoms, evidence, **fields)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready mapping (the line written by :func:`write_jsonl`)."""
        return {
            "format": TRACE_FORMAT,
            "kind": self.kind,
            "episode": self.episode,
            "cycle": self.cycle,
            "t": self.t,
            "wall": self.wall,
            "atoms": list(self.atoms),
            "evidence": [dict(e) for e in self.evidence],
            "problem_hash": self.problem_hash,
            "plan": list(self.plan),
            "mode": self.mode,
            "action": self.action,
            "outcome": self.outcome,
            "failure": None if self.failure is None else self.failure.to_dict(),
            "decision": None if self.decision is None else self.decision.to_dict(),
            "timings": dict(self.timings),
            "geometry": _jsonable(dict(self.geometry)),
            "status": self.status,
            "success": self.success,
            "note": self.note,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TraceRecord:
        """Inverse of :meth:`to_dict`.

        Raises:
            AnchorParseError: A wrong format tag, a missing field or a wrongly typed value.
        """
        if data.get("format") != TRACE_FORMAT:
            raise AnchorParseError(
                f"not an {TRACE_FORMAT} record (format={data.get('format')!r}); "
                "was it written by anchor.trace.write_jsonl?"
            )
        try:
            failure = data.get("failure")
            decision = data.get("decision")
            success = data.get("success")
            return cls(
                kind=str(data["kind"]),
                episode=str(data["episode"]),
                cycle=int(data["cycle"]),
                t=float(data["t"]),
                atoms=tuple(data.get("atoms", ())),
                evidence=tuple(data.get("evidence", ())),
                problem_hash=str(data.get("problem_hash", "")),
                plan=tuple(data.get("plan", ())),
                mode=str(data.get("mode", "")),
                action=str(data.get("action", "")),
                outcome=str(data.get("outcome", "")),
                failure=None if failure is None else Failure.from_dict(failure),
                decision=None if decision is None else RecoveryDecision.from_dict(decision),
                timings=dict(data.get("timings", {})),
                geometry=dict(data.get("geometry", {})),
                status=str(data.get("status", "")),
                success=None if success is None else bool(success),
                wall=float(data.get("wall", 0.0)),
                note=str(data.get("note", "")),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise AnchorParseError(f"malformed trace record: {exc!r}") from None


def write_jsonl(records: Iterable[TraceRecord], path: str | Path, *, append: bool = False) -> int:
    """Write ``records`` to ``path`` as JSON Lines; returns the number of lines written.

    Raises:
        AnchorValueError: An element is not a :class:`TraceRecord`.
    """
    lines = []
    for rec in records:
        if not isinstance(rec, TraceRecord):
            raise AnchorValueError(f"write_jsonl expects TraceRecords, got {type(rec).__name__}")
        lines.append(json.dumps(rec.to_dict(), allow_nan=False, sort_keys=True))
    with Path(path).open("a" if append else "w", encoding="utf-8") as fh:
        for line in lines:
            fh.write(line + "\n")
    return len(lines)


def read_jsonl(path: str | Path) -> list[TraceRecord]:
    """Read every record of a JSON Lines trace (blank lines are skipped).

    Raises:
        AnchorParseError: A line is not JSON or not a trace record; the message names the line.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise AnchorParseError(f"cannot read trace {p}: {exc}") from exc
    out: list[TraceRecord] = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            data = json.loads(line)
        except json.JSONDecodeError as exc:
            raise AnchorParseError(f"{p}:{number}: not JSON: {exc}") from None
        if not isinstance(data, dict):
            raise AnchorParseError(f"{p}:{number}: expected a JSON object, got {data!r:.60}")
        try:
            out.append(TraceRecord.from_dict(data))
        except AnchorParseError as exc:
            raise AnchorParseError(f"{p}:{number}: {exc}") from None
    return out


def split_episodes(records: Iterable[TraceRecord]) -> list[list[TraceRecord]]:
    """Group records by episode id, in order of first appearance."""
    groups: dict[str, list[TraceRecord]] = {}
    for rec in records:
        groups.setdefault(rec.episode, []).append(rec)
    return list(groups.values())


@runtime_checkable
class HasTrace(Protocol):
    """Anything carrying an episode's trace (e.g. :class:`anchor.agent.EpisodeResult`)."""

    @property
    def trace(self) -> Sequence[TraceRecord]:
        """The episode's records."""


@dataclass(frozen=True, slots=True)
class StageRate:
    """Step-wise success of one stage."""

    attempted: int
    """Episodes in which the stage was attempted."""
    succeeded: int
    """Episodes in which the stage succeeded."""

    @property
    def rate(self) -> float | None:
        """The rate succeeded / attempted, ``None`` when never attempted."""
        return None if self.attempted == 0 else self.succeeded / self.attempted


@dataclass(frozen=True, slots=True)
class _Incident:
    layer: RecoveryLayer
    recovered: bool


_RANK = {RecoveryLayer.L1: 1, RecoveryLayer.L2: 2}


def _incidents(records: Sequence[TraceRecord]) -> list[_Incident]:
    open_: dict[str, RecoveryLayer] = {}
    closed: list[_Incident] = []
    episode_success = any(r.kind == "end" and r.success for r in records)
    for rec in records:
        if rec.kind != "cycle":
            continue
        action = rec.action or (rec.failure.action if rec.failure is not None else "")
        if rec.failure is not None:
            minimum = rec.failure.minimum_recovery
            if minimum in _RANK:
                layer = open_.get(action, minimum)
                if _RANK[minimum] > _RANK[layer]:
                    layer = minimum
                open_[action] = layer
        if rec.decision is not None and rec.decision.layer in _RANK:
            key = rec.decision.action or action
            if key in open_ and _RANK[rec.decision.layer] > _RANK[open_[key]]:
                open_[key] = rec.decision.layer
        if rec.outcome == "succeeded" and rec.action in open_:
            closed.append(_Incident(open_.pop(rec.action), True))
    closed.extend(_Incident(layer, episode_success) for layer in open_.values())
    return closed


@dataclass(frozen=True, slots=True)
class Metrics:
    """The paper's metrics over a set of episodes (§IV-C, Tables III-V)."""

    episodes: int
    """Number of episodes."""
    successes: int
    """Episodes that succeeded."""
    stages: Mapping[str, StageRate]
    """Step-wise success per stage (``find``, ``align``, ``grasp``, ``place``, others)."""
    l1_recovered: int
    """L1 anomalies recovered."""
    l1_total: int
    """L1 anomalies."""
    l2_recovered: int
    """L2 anomalies recovered."""
    l2_total: int
    """L2 anomalies."""
    mean_steps: float
    """Mean dispatched actions per episode (nan without episodes)."""
    mean_time_s: float
    """Mean robot time per episode [s] (nan without episodes)."""
    mean_wall_s: float
    """Mean host wall-clock time per episode [s] (nan without episodes)."""
    contacts: int | None = None
    """Ground-truth contacts of the base or arm with the scene over the episodes that record them
    (``None`` when none does)."""
    contact_episodes: int = 0
    """Episodes whose end record carries the ground-truth contact list."""
    reported_collisions: int = 0
    """Failures of kind ``collision`` the method itself detected (its own view of contacts)."""

    @property
    def sr(self) -> float | None:
        """Success rate, ``None`` without episodes."""
        return None if self.episodes == 0 else self.successes / self.episodes

    @property
    def ssr(self) -> dict[str, float | None]:
        """SSR per stage."""
        return {name: rate.rate for name, rate in self.stages.items()}

    @property
    def rr(self) -> float | None:
        """Recovery rate over L1 and L2 anomalies, ``None`` without anomalies."""
        total = self.l1_total + self.l2_total
        return None if total == 0 else (self.l1_recovered + self.l2_recovered) / total

    @property
    def contacts_per_episode(self) -> float | None:
        """Ground-truth contacts per episode that records them, ``None`` without such episodes."""
        if self.contacts is None or self.contact_episodes == 0:
            return None
        return self.contacts / self.contact_episodes

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready summary."""
        return {
            "episodes": self.episodes,
            "successes": self.successes,
            "sr": self.sr,
            "ssr": self.ssr,
            "stages": {
                k: {"attempted": v.attempted, "succeeded": v.succeeded}
                for k, v in self.stages.items()
            },
            "l1": [self.l1_recovered, self.l1_total],
            "l2": [self.l2_recovered, self.l2_total],
            "rr": self.rr,
            "mean_steps": _jsonable(self.mean_steps),
            "mean_time_s": _jsonable(self.mean_time_s),
            "mean_wall_s": _jsonable(self.mean_wall_s),
            "contacts": self.contacts,
            "contact_episodes": self.contact_episodes,
            "contacts_per_episode": self.contacts_per_episode,
            "reported_collisions": self.reported_collisions,
        }


def _episode_records(item: Any) -> Sequence[TraceRecord]:
    if isinstance(item, HasTrace) and not isinstance(item, Sequence):
        return item.trace
    if isinstance(item, Sequence) and all(isinstance(r, TraceRecord) for r in item):
        return item
    raise AnchorValueError(
        "metrics() expects a sequence of episodes, each a sequence of TraceRecords or an "
        f"EpisodeResult; got an element of type {type(item).__name__}"
    )


def episode_contacts(records: Sequence[TraceRecord]) -> list[Mapping[str, Any]] | None:
    """The ground-truth contacts on an episode's end record, ``None`` when it records none.

    Raises:
        AnchorValueError: ``geometry.ground_truth.contacts`` is present but not a list of
            mappings.
    """
    for rec in records:
        if rec.kind != "end":
            continue
        truth = rec.geometry.get("ground_truth")
        if not isinstance(truth, Mapping) or "contacts" not in truth:
            return None
        found = truth["contacts"]
        if not isinstance(found, Sequence) or not all(isinstance(c, Mapping) for c in found):
            raise AnchorValueError(
                f"episode {rec.episode!r}: ground_truth.contacts must be a list of "
                f"{{t, part, with}} objects, got {found!r:.80}"
            )
        return list(found)
    return None


def metrics(traces: Sequence[Sequence[TraceRecord]] | Sequence[HasTrace]) -> Metrics:
    """SR, SSR, RR (L1 x/y, L2 x/y), steps, time and contacts, by the module docstring's rules.

    Args:
        traces: One element per episode: its records, or an object with a ``trace`` attribute
            (an :class:`~anchor.agent.EpisodeResult`). Use :func:`split_episodes` on a flat list.

    Raises:
        AnchorValueError: An element is neither; an episode has no end record.
    """
    episodes = [_episode_records(item) for item in traces]
    successes = 0
    attempted = {s: 0 for s in STAGES}
    succeeded = {s: 0 for s in STAGES}
    l1 = [0, 0]
    l2 = [0, 0]
    steps: list[float] = []
    times: list[float] = []
    walls: list[float] = []
    contacts: int | None = None
    contact_episodes = 0
    reported = 0
    for records in episodes:
        ends = [r for r in records if r.kind == "end"]
        if len(ends) != 1:
            first = records[0].episode if records else "<empty>"
            raise AnchorValueError(
                f"episode {first!r} has {len(ends)} end records, expected exactly 1 "
                "(was the trace truncated, or are several episodes mixed? use split_episodes)"
            )
        end = ends[0]
        successes += int(bool(end.success))
        cycles = [r for r in records if r.kind == "cycle"]
        instances: dict[str, dict[str, bool]] = {}
        for rec in cycles:
            if rec.action:
                done = instances.setdefault(rec.stage, {})
                done[rec.action] = done.get(rec.action, False) or rec.outcome == "succeeded"
        for stage, done in instances.items():
            attempted[stage] = attempted.get(stage, 0) + 1
            succeeded[stage] = succeeded.get(stage, 0) + int(all(done.values()))
        for incident in _incidents(records):
            tally = l1 if incident.layer is RecoveryLayer.L1 else l2
            tally[1] += 1
            tally[0] += int(incident.recovered)
        found = episode_contacts(records)
        if found is not None:
            contacts = (contacts or 0) + len(found)
            contact_episodes += 1
        reported += sum(
            1 for r in cycles if r.failure is not None and r.failure.kind is FailureKind.COLLISION
        )
        steps.append(float(sum(1 for r in cycles if r.action)))
        start_t = records[0].t
        times.append(end.t - start_t)
        walls.append(end.wall - records[0].wall)
    n = len(episodes)
    return Metrics(
        episodes=n,
        successes=successes,
        stages=MappingProxyType(
            {s: StageRate(attempted[s], succeeded.get(s, 0)) for s in attempted}
        ),
        l1_recovered=l1[0],
        l1_total=l1[1],
        l2_recovered=l2[0],
        l2_total=l2[1],
        mean_steps=math.fsum(steps) / n if n else math.nan,
        mean_time_s=math.fsum(times) / n if n else math.nan,
        mean_wall_s=math.fsum(walls) / n if n else math.nan,
        contacts=contacts,
        contact_episodes=contact_episodes,
        reported_collisions=reported,
    )
