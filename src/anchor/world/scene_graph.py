"""A hierarchical scene graph (room -> region -> object) with per-region target-existence belief.

The ``obj_find`` primitive (paper §III-D.1) scores exploration frontiers by combining the belief
that the target exists in a region with the travel cost, so regions already looked at without
seeing the target are down-weighted. The belief b = P(target in region | observations) is updated
per query phrase by Bayes' rule with a detector of detection probability ``p_d`` and false-alarm
probability ``p_fa``:

* region (partly) viewed, target not seen there, viewed fraction f of its area:
  ``b' = b (1 - p_d f) / (b (1 - p_d f) + (1 - b))`` (the detector only misses what it saw);
* target seen inside the region: ``b' = b p_d / (b p_d + (1 - b) p_fa)``, close to 1.

Regions are axis-aligned planar boxes in the world frame [m]; where regions overlap, the smallest
containing region answers point queries.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anchor.errors import AnchorValueError
from anchor.geometry import Box2, FloatArray

__all__ = [
    "ObjectNode",
    "Region",
    "Room",
    "SceneChange",
    "SceneGraph",
    "diff_nodes",
    "points_in_polygon",
]

_LATTICE_STEP_M = 0.05
"""Sample spacing [m] used to measure the viewed fraction of a region under a polygon."""


def _prob(name: str, value: float, *, open_interval: bool = False) -> float:
    value = float(value)
    ok = 0.0 < value < 1.0 if open_interval else 0.0 <= value <= 1.0
    if not (math.isfinite(value) and ok):
        bounds = "(0, 1)" if open_interval else "[0, 1]"
        raise AnchorValueError(f"{name} must be a probability in {bounds}, got {value!r}")
    return value


def _norm_query(query: str) -> str:
    if not isinstance(query, str) or not query.strip():
        raise AnchorValueError(f"query must be a non-empty phrase, got {query!r}")
    return " ".join(query.lower().split())


def _as_xy(xy: ArrayLike, name: str) -> FloatArray:
    arr = np.asarray(xy, dtype=np.float64)
    if arr.ndim == 1 and arr.size == 0:
        arr = arr.reshape(0, 2)
    if arr.ndim == 1 and arr.shape[0] in (2, 3):
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or arr.shape[1] < 2:
        raise AnchorValueError(f"{name} must be (P, 2) planar points [m], got shape {arr.shape}")
    arr = np.ascontiguousarray(arr[:, :2])
    if not np.all(np.isfinite(arr)):
        raise AnchorValueError(f"{name} has non-finite coordinates")
    return arr


def points_in_polygon(points_xy: ArrayLike, polygon_xy: ArrayLike) -> NDArray[np.bool_]:
    """Even-odd point-in-polygon test, vectorised over points.

    Args:
        points_xy: ``(P, 2)`` points [m].
        polygon_xy: ``(V, 2)`` vertices of a simple polygon (V >= 3), in order.

    Returns:
        ``(P,)`` booleans (points exactly on an edge may go either way).
    """
    pts = _as_xy(points_xy, "points_xy")
    poly = _as_xy(polygon_xy, "polygon_xy")
    if poly.shape[0] < 3:
        raise AnchorValueError(f"a polygon needs >= 3 vertices, got {poly.shape[0]}")
    x, y = pts[:, 0:1], pts[:, 1:2]
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    hits = crosses & (x < x_at)
    return np.asarray(np.count_nonzero(hits, axis=1) % 2 == 1)


@dataclass(frozen=True, slots=True)
class Room:
    """A room: a named container of regions."""

    name: str
    """Room name (e.g. ``"kitchen"``)."""
    box: Box2 | None = None
    """Planar extent [m], world frame, if known."""


@dataclass(frozen=True, slots=True)
class Region:
    """A region of a room (a table top, a shelf, a corner) with a planar extent."""

    room: str
    """Name of the room it belongs to."""
    name: str
    """Region name, unique in the graph (e.g. ``"kitchen/table"``)."""
    box: Box2
    """Planar extent [m], world frame."""
    prior: float = 0.5
    """Prior belief that a queried target is in this region, in [0, 1]."""


@dataclass(frozen=True, slots=True, eq=False)
class ObjectNode:
    """An object anchored to a region."""

    anchor_id: str
    """Id of the object's :class:`~anchor.world.anchors.ObjectAnchor`."""
    label: str
    """Open-vocabulary label."""
    xy: FloatArray
    """Planar position ``(2,)`` [m], world frame."""
    region: str | None
    """Region containing ``xy`` (``None`` when outside every region)."""


@dataclass(frozen=True, slots=True)
class SceneChange:
    """One difference between two scene-graph nodes of an object (:func:`diff_nodes`)."""

    kind: str
    """``"moved"`` (farther than the threshold), ``"gone"`` (no node now) or ``"appeared"``."""
    anchor_id: str
    """The object's anchor id (before, or now when it appeared)."""
    label: str
    """Its label (the detector phrase)."""
    distance_m: float = 0.0
    """How far it moved [m] (``"moved"`` only)."""
    region: str | None = None
    """The region it was in before (``None``: outside every region)."""
    belief: float | None = None
    """The belief that the label is still in that region, when known."""

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready mapping (failure evidence)."""
        return {
            "change": self.kind,
            "anchor_id": self.anchor_id,
            "label": self.label,
            "distance_m": self.distance_m,
            "region": self.region,
            "belief": self.belief,
        }


def diff_nodes(
    before: ObjectNode | None,
    after: ObjectNode | None,
    *,
    moved_m: float,
    belief: float | None = None,
) -> tuple[SceneChange, ...]:
    """The changes from node ``before`` to node ``after`` of one object (``None``: absent).

    Args:
        before: The node the plan was made with.
        after: The node now.
        moved_m: Displacements up to this are noise, not a move [m].
        belief: The current belief for the label in ``before``'s region, recorded in the change.
    """
    if not (math.isfinite(moved_m) and moved_m >= 0.0):
        raise AnchorValueError(f"moved_m must be a finite distance >= 0 [m], got {moved_m!r}")
    if before is None and after is None:
        return ()
    if before is None:
        assert after is not None
        return (SceneChange("appeared", after.anchor_id, after.label, region=after.region),)
    if after is None:
        return (SceneChange("gone", before.anchor_id, before.label, 0.0, before.region, belief),)
    distance = float(np.linalg.norm(after.xy - before.xy))
    if distance > moved_m:
        return (
            SceneChange("moved", before.anchor_id, before.label, distance, before.region, belief),
        )
    return ()


@dataclass(slots=True)
class _BeliefStore:
    values: dict[tuple[str, str], float] = field(default_factory=dict)


class SceneGraph:
    """Rooms, regions and objects, with a target-existence belief per (region, query).

    Args:
        detection_probability: p_d, the probability that the detector reports the target when
            the target is in the viewed area, in (0, 1).
        false_alarm_probability: p_fa, the probability of a detection in a region without the
            target, in (0, 1).
        outside_belief: Belief reported for points outside every region, in [0, 1].
    """

    def __init__(
        self,
        *,
        detection_probability: float = 0.8,
        false_alarm_probability: float = 0.01,
        outside_belief: float = 0.5,
    ) -> None:
        self.detection_probability = _prob(
            "detection_probability", detection_probability, open_interval=True
        )
        self.false_alarm_probability = _prob(
            "false_alarm_probability", false_alarm_probability, open_interval=True
        )
        self.outside_belief = _prob("outside_belief", outside_belief)
        self._rooms: dict[str, Room] = {}
        self._regions: dict[str, Region] = {}
        self._objects: dict[str, ObjectNode] = {}
        self._belief = _BeliefStore()
        self._lo = np.zeros((0, 2))
        self._hi = np.zeros((0, 2))
        self._area = np.zeros(0)
        self._names: list[str] = []
        self._lattices: dict[str, FloatArray] = {}
        self._last_view: tuple[int, bytes, dict[str, float]] | None = None
        """The last polygon's :meth:`viewed_fraction`: region count, polygon bytes, fractions."""

    # ------------------------------------------------------------------ structure
    @property
    def rooms(self) -> Mapping[str, Room]:
        """Rooms by name."""
        return dict(self._rooms)

    @property
    def regions(self) -> Mapping[str, Region]:
        """Regions by name, in insertion order."""
        return dict(self._regions)

    @property
    def objects(self) -> Mapping[str, ObjectNode]:
        """Object nodes by anchor id."""
        return dict(self._objects)

    def add_room(self, name: str, box: Box2 | None = None) -> Room:
        """Add a room (re-adding the same name replaces its extent)."""
        if not isinstance(name, str) or not name:
            raise AnchorValueError(f"room name must be a non-empty string, got {name!r}")
        room = Room(name, box)
        self._rooms[name] = room
        return room

    def add_region(self, room: str, name: str, box: Box2, prior: float = 0.5) -> Region:
        """Add a region to ``room``.

        Raises:
            AnchorValueError: Unknown room, duplicate region name, or a prior outside [0, 1].
        """
        if room not in self._rooms:
            raise AnchorValueError(
                f"unknown room {room!r}; add it first with add_room (known: {sorted(self._rooms)})"
            )
        if name in self._regions:
            raise AnchorValueError(f"region {name!r} already exists")
        if not isinstance(box, Box2):
            raise AnchorValueError(f"region {name!r}: box must be a Box2, got {type(box).__name__}")
        region = Region(room, name, box, _prob(f"prior of region {name!r}", prior))
        self._regions[name] = region
        self._names.append(name)
        self._lo = np.vstack([self._lo, box.lo[None, :]])
        self._hi = np.vstack([self._hi, box.hi[None, :]])
        self._area = np.append(self._area, box.area)
        for node in list(self._objects.values()):
            self._objects[node.anchor_id] = ObjectNode(
                node.anchor_id, node.label, node.xy, self.region_at(node.xy)
            )
        return region

    def regions_of(self, room: str) -> list[Region]:
        """The regions of ``room`` in insertion order."""
        if room not in self._rooms:
            raise AnchorValueError(f"unknown room {room!r} (known: {sorted(self._rooms)})")
        return [r for r in self._regions.values() if r.room == room]

    def _region_index(self, xy: FloatArray) -> NDArray[np.int64]:
        """Index of the smallest region containing each point, -1 when none, ``(P,)``."""
        if not self._names:
            return np.full(xy.shape[0], -1, dtype=np.int64)
        inside = np.all(
            (xy[:, None, :] >= self._lo[None, :, :]) & (xy[:, None, :] <= self._hi[None, :, :]),
            axis=2,
        )
        area = np.where(inside, self._area[None, :], np.inf)
        idx = np.argmin(area, axis=1).astype(np.int64)
        return np.where(np.any(inside, axis=1), idx, -1)

    def region_at(self, xy: ArrayLike) -> str | None:
        """Name of the smallest region containing the point ``(2,)``, or ``None``."""
        pts = _as_xy(xy, "xy")
        if pts.shape[0] != 1:
            raise AnchorValueError(f"region_at takes one (2,) point, got {pts.shape[0]}")
        i = int(self._region_index(pts)[0])
        return None if i < 0 else self._names[i]

    def add_object(self, anchor_id: str, label: str, xy: ArrayLike) -> ObjectNode:
        """Add or move an object node; it is attached to the region containing ``xy``."""
        pts = _as_xy(xy, f"position of object {anchor_id!r}")
        if pts.shape[0] != 1:
            raise AnchorValueError(f"object {anchor_id!r}: xy must be one (2,) point")
        node = ObjectNode(anchor_id, label, pts[0].copy(), self.region_at(pts[0]))
        self._objects[anchor_id] = node
        return node

    def remove_object(self, anchor_id: str) -> None:
        """Remove an object node (no-op when absent)."""
        self._objects.pop(anchor_id, None)

    def objects_in(self, region: str) -> list[ObjectNode]:
        """Objects attached to ``region``, by anchor id."""
        self._check_region(region)
        return sorted(
            (o for o in self._objects.values() if o.region == region), key=lambda o: o.anchor_id
        )

    def _check_region(self, region: str) -> None:
        if region not in self._regions:
            raise AnchorValueError(f"unknown region {region!r} (known: {self._names})")

    # ------------------------------------------------------------------ belief
    def belief(self, region: str, query: str) -> float:
        """P(target ``query`` is in ``region``); the region's prior until observed."""
        self._check_region(region)
        key = (region, _norm_query(query))
        return self._belief.values.get(key, self._regions[region].prior)

    def beliefs(self, query: str) -> dict[str, float]:
        """Belief of every region for ``query``."""
        return {name: self.belief(name, query) for name in self._names}

    def belief_at(self, xy: ArrayLike, query: str) -> FloatArray:
        """Belief ``(P,)`` of the smallest region containing each point ``(P, 2)`` [m].

        Points outside every region get ``outside_belief``.
        """
        pts = _as_xy(xy, "xy")
        q = _norm_query(query)
        table = np.array(
            [self._belief.values.get((n, q), self._regions[n].prior) for n in self._names]
            + [self.outside_belief]
        )
        idx = self._region_index(pts)
        return np.asarray(table[np.where(idx < 0, len(self._names), idx)], dtype=np.float64)

    def set_belief(self, region: str, query: str, value: float) -> None:
        """Overwrite a belief (e.g. from a language model's prior); value in [0, 1]."""
        self._check_region(region)
        self._belief.values[(region, _norm_query(query))] = _prob("belief", value)

    def hinted_regions(self, hint: str) -> list[str]:
        """Regions whose name or room name shares a word with ``hint``, in insertion order.

        ``"table"`` matches ``side_table_area``, ``"kitchen"`` matches ``kitchen_area``.
        """
        words = set(re.findall(r"[a-z0-9]+", hint.lower())) - {"area", "room", "the"}
        out = []
        for name, region in self._regions.items():
            names = set(re.findall(r"[a-z0-9]+", f"{name} {region.room}".lower()))
            if words & names:
                out.append(name)
        return out

    def apply_hint(self, query: str, hint: str, belief: float = 0.9) -> list[str]:
        """Raise the belief for ``query`` to ``belief`` in the regions the hint names.

        Only regions not yet observed for ``query`` are raised (evidence always wins over the
        instruction's "from the kitchen"). Returns the regions raised.
        """
        value = _prob("hint belief", belief)
        q = _norm_query(query)
        raised = []
        for name in self.hinted_regions(hint):
            key = (name, q)
            if key not in self._belief.values:
                self._belief.values[key] = max(value, self._regions[name].prior)
                raised.append(name)
        return raised

    def reset_beliefs(self, query: str | None = None) -> None:
        """Forget observations for ``query`` (all queries when ``None``)."""
        if query is None:
            self._belief.values.clear()
            return
        q = _norm_query(query)
        for key in [k for k in self._belief.values if k[1] == q]:
            del self._belief.values[key]

    def viewed_fraction(
        self,
        *,
        viewed_polygon_xy: ArrayLike | None = None,
        viewed_points_xy: ArrayLike | None = None,
        point_area_m2: float | None = None,
    ) -> dict[str, float]:
        """Fraction in [0, 1] of each region's area covered by the viewed area.

        Give either a polygon (e.g. the camera frustum's footprint on the floor), whose coverage
        is measured on a 5 cm lattice over each region, or sample points of the viewed area (e.g.
        the centres of the grid cells in view) each standing for ``point_area_m2``.
        """
        if (viewed_polygon_xy is None) == (viewed_points_xy is None):
            raise AnchorValueError("pass exactly one of viewed_polygon_xy or viewed_points_xy")
        out: dict[str, float] = {}
        if viewed_polygon_xy is not None:
            poly = _as_xy(viewed_polygon_xy, "viewed_polygon_xy")
            if poly.shape[0] < 3 and self._names:
                raise AnchorValueError(f"a polygon needs >= 3 vertices, got {poly.shape[0]}")
            # the same polygon over the same regions (one frame observed for several queries, a
            # camera that has not moved) has the same coverage: regions are only ever added
            key = poly.tobytes()
            last = self._last_view
            if last is not None and last[0] == len(self._names) and last[1] == key:
                return dict(last[2])
            p_lo, p_hi = poly.min(axis=0), poly.max(axis=0)
            for i, name in enumerate(self._names):
                # no lattice point of a region outside the polygon's bounding box is inside it
                if np.any(self._lo[i] > p_hi) or np.any(self._hi[i] < p_lo):
                    out[name] = 0.0
                    continue
                out[name] = float(np.mean(points_in_polygon(self._lattice(name), poly)))
            self._last_view = (len(self._names), key, dict(out))
            return out
        pts = _as_xy(np.zeros((0, 2)) if viewed_points_xy is None else viewed_points_xy, "viewed")
        if point_area_m2 is None or not (math.isfinite(point_area_m2) and point_area_m2 > 0.0):
            raise AnchorValueError(
                f"viewed_points_xy needs point_area_m2 > 0 (the area each point stands for, "
                f"e.g. resolution_m**2 of an occupancy grid), got {point_area_m2!r}"
            )
        # a point counts for every region containing it, not only the smallest
        inside = np.all(
            (pts[:, None, :] >= self._lo[None, :, :]) & (pts[:, None, :] <= self._hi[None, :, :]),
            axis=2,
        )
        counts = np.count_nonzero(inside, axis=0)
        for i, name in enumerate(self._names):
            area = max(self._area[i], point_area_m2)
            out[name] = float(min(1.0, counts[i] * point_area_m2 / area))
        return out

    def _lattice(self, name: str) -> FloatArray:
        """Cell centres ``(L, 2)`` of the ~5 cm lattice over region ``name`` [m] (cached)."""
        lattice = self._lattices.get(name)
        if lattice is None:
            box = self._regions[name].box
            ext = box.hi - box.lo
            nx = max(1, math.ceil(ext[0] / _LATTICE_STEP_M))
            ny = max(1, math.ceil(ext[1] / _LATTICE_STEP_M))
            gx = box.lo[0] + (np.arange(nx) + 0.5) * ext[0] / nx
            gy = box.lo[1] + (np.arange(ny) + 0.5) * ext[1] / ny
            mx, my = np.meshgrid(gx, gy)
            lattice = np.stack([mx.ravel(), my.ravel()], axis=1)
            self._lattices[name] = lattice
        return lattice

    def observe(
        self,
        query: str,
        *,
        viewed_polygon_xy: ArrayLike | None = None,
        viewed_points_xy: ArrayLike | None = None,
        point_area_m2: float | None = None,
        detections_xy: ArrayLike | Sequence[Sequence[float]] | None = None,
    ) -> dict[str, float]:
        """Update the belief for ``query`` from one view (see the module docstring for the rule).

        Args:
            query: The target phrase.
            viewed_polygon_xy: ``(V, 2)`` footprint of the viewed area [m], or
            viewed_points_xy: ``(P, 2)`` samples of it with ``point_area_m2`` each.
            point_area_m2: Area [m^2] each viewed point stands for.
            detections_xy: ``(D, 2|3)`` positions [m] where the target was detected (empty or
                ``None``: not seen).

        Returns:
            The updated beliefs of the regions that changed.

        Raises:
            AnchorValueError: Bad inputs; no belief is changed then.
        """
        q = _norm_query(query)
        fractions = self.viewed_fraction(
            viewed_polygon_xy=viewed_polygon_xy,
            viewed_points_xy=viewed_points_xy,
            point_area_m2=point_area_m2,
        )
        dets = (
            np.zeros((0, 2))
            if detections_xy is None
            else _as_xy(np.asarray(detections_xy, dtype=np.float64), "detections_xy")
        )
        seen: set[str] = set()
        for i in set(self._region_index(dets).tolist()) - {-1}:
            seen.add(self._names[int(i)])
        p_d, p_fa = self.detection_probability, self.false_alarm_probability
        updates: dict[str, float] = {}
        for name in self._names:
            b = self.belief(name, q)
            if name in seen:
                new = b * p_d / (b * p_d + (1.0 - b) * p_fa) if b > 0.0 else 0.0
            else:
                f = fractions.get(name, 0.0)
                if f <= 0.0:
                    continue
                miss = 1.0 - p_d * f
                denom = b * miss + (1.0 - b)
                new = b * miss / denom if denom > 0.0 else 0.0
            updates[name] = float(new)
        for name, value in updates.items():
            self._belief.values[(name, q)] = value
        return updates

    def sync_objects(self, anchors: Iterable[tuple[str, str, ArrayLike]]) -> None:
        """Replace the object nodes by ``(anchor_id, label, xy)`` triples."""
        items = [(i, lbl, _as_xy(xy, f"position of {i!r}")) for i, lbl, xy in anchors]
        self._objects = {
            i: ObjectNode(i, lbl, xy[0].copy(), self.region_at(xy[0])) for i, lbl, xy in items
        }
