"""One rule per predicate (paper §III-A.2), vectorised over objects and object pairs.

Each built-in rule is a pure numpy function of the anchors' geometry, the thresholds and the
previous cycle's verdicts (for hysteresis, see :mod:`anchor.predicates.thresholds`):

* ``near(r, o)``: ``||pi_xy(x_r - x_o)|| <= eps_near`` (chassis origin to object centroid).
* ``aligned(r, o)``: ``near(r, o)`` and the target is stably segmented (stable track with at
  least ``stability_min_points`` points) and its centroid, in the arm-base frame, lies inside the
  reachability shell with ``shell_margin_m`` to spare. Hence aligned => near by construction.
* ``holding(r, o)``: the gripper is closed with current >= ``loaded_current_a`` and width
  >= ``min_closed_width_m`` (a loaded grasp), and >= ``min_roi_points`` wrist-ROI points fall on
  the object's box. At most one object is held: the one with the most ROI points.
* ``handempty(r)``: no loaded grasp (gripper evidence only).
* ``in(o, c)``: ``phi_xy(o, c) >= eps_in`` (Eq. 2), the object's bottom inside the container's
  height band (optional), and ``o`` not held.
* ``found(o)``: the grounded anchor exists and its track is stable.

Held objects: ``near(r, o)`` is true for the held object (it is in the gripper),
``aligned(r, o)`` is false (a held object is no grasp target) and ``in(o, c)`` is false for every
container (an object carried over a bowl is not in it).

User rules (e.g. ``open(drawer)``) subclass :class:`Rule` and are added with
:meth:`anchor.predicates.PredicateEvaluator.register`.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import ClassVar, Literal, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from anchor.geometry import Box2, FloatArray, Pose3
from anchor.predicates.grounding import Grounding
from anchor.predicates.state import Atom
from anchor.predicates.thresholds import Thresholds
from anchor.world.anchors import Anchors, ObjectAnchor

__all__ = [
    "ParameterKind",
    "Rule",
    "RuleContext",
    "ShellLike",
    "Verdict",
    "aligned_rule",
    "holding_rule",
    "in_rule",
    "loaded_grasp",
    "near_rule",
    "overlap_ratio",
    "phi_xy",
    "roi_counts",
    "shell_rule",
]

BoolArray = NDArray[np.bool_]

_PROBE_DIRECTIONS = np.vstack([np.zeros(3), np.eye(3), -np.eye(3)])
"""Centroid plus the six axis directions used to test the shell margin, ``(7, 3)``."""


@runtime_checkable
class ShellLike(Protocol):
    """Anything that tells whether arm-base-frame points are reachable (a reachability shell)."""

    def contains(self, points: FloatArray) -> BoolArray:
        """``(N,)`` membership of ``(N, 3)`` points in the arm-base frame [m]."""
        ...


# ---------------------------------------------------------------------------- built-in kernels
def near_rule(
    base_xy: FloatArray, centroids_xy: FloatArray, previous: BoolArray, th: Thresholds
) -> tuple[BoolArray, FloatArray, FloatArray]:
    """``near`` for K objects.

    Args:
        base_xy: Chassis origin ``(2,)`` [m], world frame.
        centroids_xy: Object centroids ``(K, 2)`` [m], world frame.
        previous: ``(K,)`` verdicts of the previous cycle (hysteresis).
        th: Thresholds.

    Returns:
        ``(holds (K,), distance_m (K,), threshold_m (K,))``.
    """
    d = np.hypot(centroids_xy[:, 0] - base_xy[0], centroids_xy[:, 1] - base_xy[1])
    thr = np.where(previous, th.eps_near_m + th.near_band_m, th.eps_near_m)
    return np.asarray(d <= thr), np.asarray(d, dtype=np.float64), np.asarray(thr)


def shell_rule(
    T_world_armbase: Pose3,
    centroids_world: FloatArray,
    previous: BoolArray,
    shell: ShellLike | None,
    th: Thresholds,
) -> tuple[BoolArray, FloatArray, FloatArray]:
    """Whether each centroid lies inside the shell with the margin (or within reach).

    Returns:
        ``(inside (K,), probes_inside (K,) fraction of the 7 margin probes inside,
        centroids_armbase (K, 3))``. Without a shell, the probes are tested against a ball of
        ``max_reach_m`` about the arm-base origin.
    """
    T_ab_w = T_world_armbase.inverse()
    p = centroids_world @ T_ab_w.rotation.T + T_ab_w.translation
    k = p.shape[0]
    probes = (p[:, None, :] + th.shell_margin_m * _PROBE_DIRECTIONS[None, :, :]).reshape(-1, 3)
    if shell is None:
        ok = np.einsum("ij,ij->i", probes, probes) <= th.max_reach_m**2
    else:
        ok = np.asarray(shell.contains(probes), dtype=bool).reshape(-1)
    ok = ok.reshape(k, 7)
    inside = np.where(previous, ok[:, 0], np.all(ok, axis=1))
    return np.asarray(inside), np.asarray(ok.mean(axis=1), dtype=np.float64), p


def aligned_rule(
    near: BoolArray, segmented: BoolArray, in_shell: BoolArray, held: BoolArray
) -> BoolArray:
    """``aligned`` = near ∧ stably segmented ∧ in shell ∧ not held (so aligned => near)."""
    return np.asarray(near & segmented & in_shell & ~held)


def loaded_grasp(
    width_m: float, current_a: float, closed: bool, previous: bool, th: Thresholds
) -> tuple[bool, float, float]:
    """Whether the gripper reports a closed, loaded grasp.

    Returns:
        ``(loaded, current_threshold_a, width_threshold_m)`` (thresholds after hysteresis).
    """
    thr_c = th.loaded_current_a - (th.current_band_a if previous else 0.0)
    thr_w = th.min_closed_width_m - (th.width_band_m if previous else 0.0)
    return bool(closed and current_a >= thr_c and width_m >= thr_w), thr_c, thr_w


def roi_counts(
    roi_points: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    margin_m: float,
    mask: BoolArray | None = None,
) -> NDArray[np.int64]:
    """Count the wrist-ROI points ``(M, 3)`` inside each box (lo, hi ``(K, 3)``) grown by a margin.

    Only boxes selected by ``mask`` ``(K,)`` (default: all) that overlap the ROI's bounding box
    are tested point by point; the others count 0.

    Returns:
        ``(K,)`` counts.
    """
    k = lo.shape[0]
    out = np.zeros(k, dtype=np.int64)
    if roi_points.shape[0] == 0 or k == 0:
        return out
    lo_m = lo - margin_m
    hi_m = hi + margin_m
    r_lo = roi_points.min(axis=0)
    r_hi = roi_points.max(axis=0)
    cand = np.all((lo_m <= r_hi) & (hi_m >= r_lo), axis=1)
    if mask is not None:
        cand &= mask
    idx = np.flatnonzero(cand)
    if idx.size == 0:
        return out
    inside = np.ones((idx.size, roi_points.shape[0]), dtype=bool)
    for axis in range(3):
        coord = roi_points[:, axis][None, :]
        inside &= (coord >= lo_m[idx, axis][:, None]) & (coord <= hi_m[idx, axis][:, None])
    out[idx] = np.count_nonzero(inside, axis=1)
    return out


def holding_rule(
    loaded: bool,
    counts: NDArray[np.int64],
    candidate: BoolArray,
    previous: BoolArray,
    th: Thresholds,
) -> tuple[BoolArray, NDArray[np.int64]]:
    """``holding`` over K objects: at most one, the candidate with the most ROI points.

    Args:
        loaded: Whether the gripper reports a loaded grasp.
        counts: ``(K,)`` ROI points on each object.
        candidate: ``(K,)`` which objects may be held (present items).
        previous: ``(K,)`` previous verdicts.
        th: Thresholds.

    Returns:
        ``(holds (K,), count_threshold (K,))``.
    """
    thr = np.where(previous, th.min_roi_points - th.roi_points_band, th.min_roi_points)
    ok = candidate & (counts >= thr)
    holds = np.zeros(counts.shape[0], dtype=bool)
    if loaded and np.any(ok):
        score = np.where(ok, counts, -1)
        holds[int(np.argmax(score))] = True  # first index among ties: grounding order
    return holds, np.asarray(thr, dtype=np.int64)


def phi_xy(lo_o: FloatArray, hi_o: FloatArray, lo_c: FloatArray, hi_c: FloatArray) -> FloatArray:
    """Planar overlap ratio φ_xy (Eq. 2) of I object boxes against C container boxes.

    ``phi = area(B_o ∩ B_c) / area(B_o)`` in [0, 1]. An object box of zero area (a point or a
    segment) gets 1 when it lies inside the container box and 0 otherwise.

    Args:
        lo_o: Object box lower corners ``(I, 2)`` [m]; ``hi_o`` the upper corners.
        hi_o: ``(I, 2)``.
        lo_c: Container box lower corners ``(C, 2)`` [m]; ``hi_c`` the upper corners.
        hi_c: ``(C, 2)``.

    Returns:
        ``(I, C)`` ratios.
    """
    ext = np.clip(
        np.minimum(hi_o[:, None, :], hi_c[None, :, :]) - np.maximum(lo_o[:, None, :], lo_c[None]),
        0.0,
        None,
    )
    inter = ext[..., 0] * ext[..., 1]
    area = (hi_o[:, 0] - lo_o[:, 0]) * (hi_o[:, 1] - lo_o[:, 1])
    degenerate = area <= 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = np.where(degenerate[:, None], 0.0, inter / np.where(degenerate, 1.0, area)[:, None])
    if np.any(degenerate):
        contained = np.all(
            (lo_o[:, None, :] >= lo_c[None, :, :]) & (hi_o[:, None, :] <= hi_c[None, :, :]), axis=2
        )
        phi = np.where(degenerate[:, None], contained.astype(np.float64), phi)
    return np.asarray(np.clip(phi, 0.0, 1.0), dtype=np.float64)


def overlap_ratio(box_o: Box2, box_c: Box2) -> float:
    """φ_xy (Eq. 2) of one object box against one container box."""
    return float(
        phi_xy(box_o.lo[None, :], box_o.hi[None, :], box_c.lo[None, :], box_c.hi[None, :])[0, 0]
    )


def in_rule(
    phi: FloatArray,
    bottom_o_z: FloatArray,
    lo_c_z: FloatArray,
    hi_c_z: FloatArray,
    previous: BoolArray,
    held: BoolArray,
    th: Thresholds,
) -> tuple[BoolArray, BoolArray, FloatArray]:
    """``in`` over I objects x C containers.

    Args:
        phi: ``(I, C)`` overlap ratios.
        bottom_o_z: ``(I,)`` lowest z of each object [m].
        lo_c_z: ``(C,)`` lowest z of each container [m].
        hi_c_z: ``(C,)`` highest z of each container [m].
        previous: ``(I, C)`` previous verdicts.
        held: ``(I,)`` whether each object is held.
        th: Thresholds.

    Returns:
        ``(holds (I, C), vertical_ok (I, C), threshold (I, C))``.
    """
    thr = np.where(previous, th.eps_in - th.in_band, th.eps_in)
    if th.in_vertical_check:
        tol = th.in_vertical_tolerance_m
        vertical = (bottom_o_z[:, None] >= lo_c_z[None, :] - tol) & (
            bottom_o_z[:, None] <= hi_c_z[None, :] + tol
        )
    else:
        vertical = np.ones(phi.shape, dtype=bool)
    holds = (phi >= thr) & vertical & ~held[:, None]
    return np.asarray(holds), np.asarray(vertical), np.asarray(thr, dtype=np.float64)


# ---------------------------------------------------------------------------- user rules
ParameterKind = Literal["robot", "item", "container", "thing"]
"""Parameter types of a rule: the robot, an item, a container, or either (``thing``)."""


@dataclass(frozen=True, slots=True)
class Verdict:
    """What a rule found for one ground atom (the evaluator turns it into ``Evidence``)."""

    holds: bool
    """The verdict (after the rule's own hysteresis, if any)."""
    values: Mapping[str, float] = field(default_factory=dict)
    """Measured quantities with units in the key (``"opening_m"``)."""
    thresholds: Mapping[str, float] = field(default_factory=dict)
    """Thresholds compared against."""
    margin: float = 0.0
    """Signed distance to the decision boundary, positive when it holds."""
    anchors: tuple[str, ...] = ()
    """Anchor ids used."""
    note: str = ""
    """Which conjunct decided, in words."""


@dataclass(frozen=True, slots=True, eq=False)
class RuleContext:
    """What a user rule may look at: this cycle's anchors, groundings and built-in verdicts."""

    anchors: Anchors
    """A_t."""
    thresholds: Thresholds
    """The evaluator's thresholds."""
    groundings: Mapping[str, Grounding]
    """Groundings by PDDL name."""
    builtin_atoms: frozenset[Atom]
    """Built-in atoms that hold this cycle (closed world: the others are false)."""
    previous: frozenset[Atom]
    """Atoms that held in the previous cycle (for hysteresis)."""

    def anchor(self, name: str) -> ObjectAnchor | None:
        """The anchor grounding PDDL object ``name``, or ``None`` when not found."""
        g = self.groundings.get(name)
        if g is None or g.anchor_id is None:
            return None
        return self.anchors.objects.get(g.anchor_id)

    def holds(self, predicate: str, *args: str) -> bool:
        """Whether the built-in atom ``(predicate args...)`` holds this cycle."""
        return Atom(predicate, args) in self.builtin_atoms

    def was_true(self, predicate: str, *args: str) -> bool:
        """Whether ``(predicate args...)`` held in the previous cycle."""
        return Atom(predicate, args) in self.previous


class Rule(abc.ABC):
    """A user-defined predicate rule.

    Subclasses set :attr:`predicate` and :attr:`parameters` and implement :meth:`evaluate`. The
    evaluator calls it for every tuple of distinct grounded names matching ``parameters``
    (``"robot"`` is always :data:`~anchor.predicates.state.ROBOT`) after the built-in rules, so a
    rule may use their verdicts through the context. Example::

        class Open(Rule):
            predicate = "open"
            parameters = ("container",)

            def evaluate(self, context, args):
                drawer = context.anchor(args[0])
                depth = 0.0 if drawer is None else float(drawer.aabb.extent[0])
                return Verdict(depth >= 0.15, {"depth_m": depth}, {"min_depth_m": 0.15},
                               depth - 0.15)
    """

    predicate: ClassVar[str]
    """Predicate name (PDDL-safe, not a built-in name)."""
    parameters: ClassVar[tuple[ParameterKind, ...]]
    """Parameter kinds in order."""

    @abc.abstractmethod
    def evaluate(self, context: RuleContext, args: tuple[str, ...]) -> Verdict:
        """The verdict for ``(predicate args...)``; expected outcomes are verdicts, not errors."""
