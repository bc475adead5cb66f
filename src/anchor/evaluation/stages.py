"""Stage success and anomalies from the simulator's ground truth, beside each method's own view.

A method's trace says what the method believed (its SSR and RR, :func:`anchor.trace.metrics`);
this module says what happened in the world, from the end record's ``geometry.ground_truth``
(:func:`anchor.evaluation.methods.ground_truth`): the final :class:`~anchor.sim.SimState` and
the simulator's event log. It needs only the event vocabulary every backend logs:

* ``grasp`` when the fingers close: detail ``"<object id>: ... -> held"`` or ``"... -> missed"``
  when an object was between the fingers, anything else (``"closed on nothing"``) otherwise;
* ``released`` (the gripper opened on a held object), ``slipped`` and ``knocked`` (lost without
  opening), detail starting with the object id;
* ``disturbance`` (a scheduled Level-3 perturbation fired), ``collision`` (base contact) and
  ``arm_collision`` (arm contact).

Ground-truth stages of one episode with target T and container C (the paper's stage order;
each attempted only if the previous stage's physical precondition occurred):

* **Find**: attempted in every episode; succeeded when the fingers ever closed with T between
  them (the method located the real object and brought the gripper to it; a look-alike or a
  stale location closes on nothing or on another object).
* **Align**: attempted when the fingers closed at least once; succeeded when some closure had
  T between the fingers (the base stood where the arm reaches around the target).
* **Grasp**: attempted when some closure had T between the fingers; succeeded when T was held.
* **Place**: attempted when the gripper opened on T; succeeded when T ends in C, not held.

Ground-truth **anomalies** are the physical events that break the task's progress: a missed
grasp of T, T slipped or knocked from the gripper, T released outside C (a release not
followed by success before a re-grasp), every fired disturbance and every contact. One counts
as **recovered** when the episode still ends in ground-truth success.

:func:`disagreements` lists where a method's own verdict contradicts the ground truth (a
claimed placement miss that ended in C, a claimed success that did not, ...).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "ANOMALY_EVENTS",
    "EpisodeTruth",
    "disagreements",
    "episode_truth",
    "truth_of",
]

ANOMALY_EVENTS: tuple[str, ...] = (
    "grasp_missed",
    "slipped",
    "knocked",
    "release_outside",
    "disturbance",
    "collision",
    "arm_collision",
)
"""The ground-truth anomaly kinds counted by :func:`episode_truth`."""


@dataclass(frozen=True)
class EpisodeTruth:
    """Ground-truth stages and anomalies of one episode."""

    attempted: Mapping[str, bool]
    """Per stage (:data:`anchor.trace.STAGES`): whether its physical precondition occurred."""
    succeeded: Mapping[str, bool]
    """Per stage: whether it succeeded in the world (``False`` when not attempted)."""
    anomalies: Mapping[str, int] = field(default_factory=dict)
    """Count per kind of :data:`ANOMALY_EVENTS` (kinds that did not occur are left out)."""
    success: bool = False
    """The episode's ground-truth success (T in C, not held)."""

    @property
    def anomaly_total(self) -> int:
        """All anomalies of the episode."""
        return sum(self.anomalies.values())


def truth_of(trace: Sequence[Mapping[str, Any]]) -> Mapping[str, Any] | None:
    """The ``geometry.ground_truth`` of the trace's end record, ``None`` if it has none."""
    for rec in reversed(trace):
        if rec.get("kind") == "end":
            truth = (rec.get("geometry") or {}).get("ground_truth")
            return truth if isinstance(truth, Mapping) else None
    return None


def _names(detail: str, object_id: str) -> bool:
    return detail.split(":", 1)[0].split(" ", 1)[0] == object_id


def episode_truth(truth: Mapping[str, Any]) -> EpisodeTruth | None:
    """Stages and anomalies of one episode from its ground truth (module docstring).

    Returns ``None`` when ``truth`` carries no event log (a trace from before the log was
    stored, or from a real robot).
    """
    events = truth.get("events")
    if not isinstance(events, Sequence):
        return None
    target = str(truth.get("target_id"))
    success = bool(truth.get("in_container"))
    closures = 0
    on_target = 0
    held = 0
    released = 0
    anomalies: Counter[str] = Counter()
    pending_release = False
    for ev in events:
        kind = str(ev.get("event", ""))
        detail = str(ev.get("detail", ""))
        if kind == "grasp":
            closures += 1
            if _names(detail, target):
                on_target += 1
                if pending_release:
                    anomalies["release_outside"] += 1
                    pending_release = False
                if detail.rstrip().endswith("held"):
                    held += 1
                else:
                    anomalies["grasp_missed"] += 1
        elif kind == "released" and _names(detail, target):
            released += 1
            pending_release = True
        elif (kind in ("slipped", "knocked") and _names(detail, target)) or kind in (
            "disturbance",
            "collision",
            "arm_collision",
        ):
            anomalies[kind] += 1
    if pending_release and not success:
        anomalies["release_outside"] += 1
    attempted = {
        "find": True,
        "align": closures > 0,
        "grasp": on_target > 0,
        "place": released > 0,
    }
    succeeded = {
        "find": on_target > 0,
        "align": on_target > 0,
        "grasp": held > 0,
        "place": released > 0 and success,
    }
    return EpisodeTruth(attempted, succeeded, dict(anomalies), success)


def disagreements(trace: Sequence[Mapping[str, Any]]) -> list[str]:
    """Where the method's own view contradicts the ground truth, one line per kind.

    Kinds: ``claimed success, ground truth failure``; ``claimed failure, ground truth
    success``; ``claimed placement_miss, target in container`` (per claimed miss);
    ``claimed grasp, target never held``. Empty without ground truth.
    """
    truth = truth_of(trace)
    if truth is None:
        return []
    gt = episode_truth(truth)
    out: list[str] = []
    end: Mapping[str, Any] = next((r for r in reversed(trace) if r.get("kind") == "end"), {})
    claimed = (end.get("geometry") or {}).get("claimed_success")
    success = bool(truth.get("in_container"))
    if isinstance(claimed, bool) and claimed != success:
        out.append(
            "claimed success, ground truth failure"
            if claimed
            else "claimed failure, ground truth success"
        )
    grasp_claimed = False
    for rec in trace:
        if rec.get("kind") != "cycle":
            continue
        failure = rec.get("failure") or {}
        if success and failure.get("kind") == "placement_miss":
            out.append("claimed placement_miss, target in container")
        action = str(rec.get("action") or "")
        if action.strip("( ").startswith("grasp") and rec.get("outcome") == "succeeded":
            grasp_claimed = True
    if gt is not None and grasp_claimed and not gt.succeeded["grasp"]:
        out.append("claimed grasp, target never held")
    return out
