"""Checks before manipulating: has the scene changed, and is the target ambiguous (§III-C, §IV-E)?

Two perception failures the attribution table routes to their own recovery:

* ``SCENE_CHANGED`` (L2): the scene graph's node of an object the plan depends on differs from
  the one the plan was made with - a container moved by more than ``moved_m`` from its anchored
  position x̂, or an object not seen where it was anchored while the belief of the region
  containing x̂ has collapsed below ``collapse_belief`` (the region was looked at and emptied).
  :func:`scene_change` compares the two nodes with :func:`anchor.world.scene_graph.diff_nodes`.
* ``AMBIGUOUS_TARGET`` (L1, then L2): another track answers the target's phrase in the same
  frame, at least ``separation_m`` away, with a confidence within ``confidence_margin`` of the
  target's (a look-alike, paper failure mode (i)). :func:`rivals` finds them;
  :func:`disambiguate` is the L1 remedy: a closer look (the wrist camera aimed at the target)
  and ``frames`` more frames, after which the track seen in clearly more of them wins.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from anchor.geometry import FloatArray, Pose3
from anchor.primitives.context import Deadline, WorldModel
from anchor.primitives.look import point_camera_at
from anchor.world.anchors import ObjectAnchor
from anchor.world.scene_graph import ObjectNode, SceneChange, diff_nodes

__all__ = ["SceneChange", "VerifyConfig", "disambiguate", "rivals", "scene_change"]


@dataclass(frozen=True, slots=True)
class VerifyConfig:
    """Thresholds of the scene-change and ambiguity checks."""

    moved_m: float = 0.3
    """A container whose centroid is farther than this plus half its planar extent from its
    anchored position x̂ has moved [m] (the same distance as ``PrimitiveConfig.displaced_m``
    for items)."""
    collapse_belief: float = 0.05
    """An object unseen at x̂ whose region's belief fell below this is gone (probability; two
    full views without a detection take a 0.5 prior to 0.04 with p_d = 0.8)."""
    confidence_margin: float = 0.15
    """Two tracks of one phrase closer than this in confidence are ambiguous (the simulated
    look-alike's confidence is 0.85 of a true match's; detector noise sd is 0.05-0.1)."""
    separation_m: float = 0.1
    """Tracks closer than this are one object seen twice, not two candidates [m]."""
    frames: int = 6
    """Frames observed by the L1 disambiguation (twice the grasp's ``confirm_frames``)."""
    win_by: int = 2
    """The winning track must be seen in at least this many more of those frames."""


def _node(anchor_id: str, label: str, xyz: FloatArray, world: WorldModel) -> ObjectNode:
    xy = np.asarray(xyz, dtype=np.float64)[:2].copy()
    return ObjectNode(anchor_id, label, xy, world.scene_graph.region_at(xy))


def scene_change(
    world: WorldModel, name: str, config: VerifyConfig, *, container: bool
) -> SceneChange | None:
    """How the scene graph's node of ``name`` changed since it was anchored, if it matters.

    Args:
        world: The episode's world model (after a fresh perception).
        name: The task object.
        config: Thresholds.
        container: Whether ``name`` is the container of a ``place`` (a moved container changes
            the plan; a moved item is ``TARGET_DISPLACED``, checked by ``grasp``).

    Returns:
        The change (``moved`` or ``gone``), or ``None`` when nothing the plan depends on changed.
    """
    expected = world.expected.get(name)
    if expected is None:
        return None
    label = world.phrase(name)
    before = _node(world.grounded.get(name, name), label, expected, world)
    anchor = world.anchor_of(name)
    seen = anchor is not None and world.seen_now(anchor)
    after = _node(anchor.id, label, anchor.centroid, world) if anchor is not None and seen else None
    belief = (
        float(world.scene_graph.belief(before.region, label)) if before.region is not None else 1.0
    )
    moved_m = config.moved_m
    if anchor is not None:  # a partial view shifts a large container's centroid: not a move
        moved_m += 0.5 * float(np.max(anchor.aabb.extent[:2]))
    for change in diff_nodes(before, after, moved_m=moved_m, belief=belief):
        if change.kind == "moved" and container:
            return change
        if change.kind == "gone" and belief < config.collapse_belief:
            return change
    return None


def rivals(
    world: WorldModel, name: str, anchor: ObjectAnchor, config: VerifyConfig
) -> list[ObjectAnchor]:
    """Other tracks seen now that answer ``name``'s phrase about as confidently as ``anchor``.

    None when another task object has the same phrase ("both apples"): any of them will do.
    """
    phrase = world.phrase(name)
    if world.anchors is None or sum(o.phrase == phrase for o in world.spec.objects) > 1:
        return []
    out = []
    for other in world.anchors.with_label(phrase):
        if other.id == anchor.id or not world.seen_now(other):
            continue
        if float(np.linalg.norm(other.centroid - anchor.centroid)) < config.separation_m:
            continue
        if abs(other.confidence - anchor.confidence) <= config.confidence_margin:
            out.append(other)
    return out


def disambiguate(
    world: WorldModel,
    name: str,
    anchor: ObjectAnchor,
    config: VerifyConfig,
    deadline: Deadline,
    ik_check: Callable[[Pose3], bool] | None = None,
) -> tuple[ObjectAnchor | None, dict[str, int]]:
    """L1 disambiguation: look closer at the target, observe more frames, keep the clear winner.

    Returns:
        The winning anchor (now the grounding of ``name``, with x̂ at its centroid) or ``None``
        when no track was seen in ``win_by`` more frames than every other; and the hit count of
        each candidate track.
    """
    candidates = {a.id: a for a in [anchor, *rivals(world, name, anchor, config)]}
    point_camera_at(world, anchor.centroid, ik_check or (lambda T: True))
    hits = dict.fromkeys(candidates, 0)
    for _ in range(config.frames):
        deadline.check()
        world.perceive()
        if world.anchors is None:
            continue
        for current in world.anchors.with_label(world.phrase(name)):
            if current.id in hits and world.seen_now(current):
                hits[current.id] += 1
                candidates[current.id] = current
    ranked = sorted(hits, key=lambda i: (-hits[i], i))
    best = ranked[0]
    runner_up = hits[ranked[1]] if len(ranked) > 1 else 0
    if hits[best] - runner_up < config.win_by:
        return None, hits
    winner = candidates[best]
    world.grounded[name] = winner.id
    world.expected[name] = np.asarray(winner.centroid, dtype=np.float64).copy()
    return winner, hits
