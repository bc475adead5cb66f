"""Vectorised analytic ray casting against primitive shapes (boxes, cylinders, tubes, spheres).

All shapes are upright: boxes may be rotated about +z (yaw), cylinders and tubes have a vertical
axis. Every function takes rays ``(R, 3)`` (unit directions) from one origin ``(3,)`` or from
origins ``(R, 3)`` and returns hit distances ``(R, P)`` against ``P`` shapes (``inf`` for a miss).
Shapes that contain the ray origin are ignored (a camera touching a wall still sees the room).
This replaces a mesh BVH: a room has tens of shapes, and one ``(R, P)`` numpy expression per shape
kind beats per-ray traversal at these sizes (see ``benchmarks/bench_sim.py``).

:meth:`PrimitiveSet.cast` remembers its recent results keyed by the exact shape parameters: a robot
that looks again from where it stands (the base still, the arm re-aimed, or nothing moved at all)
casts the same rays from the same origin into the same scene, and gets the same hits back without
the cast.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from anchor.geometry import FloatArray

__all__ = ["PrimitiveSet", "RayHits", "ray_boxes", "ray_cylinders", "ray_spheres"]

_EPS = 1e-9
IntArray = NDArray[np.int64]
_CACHE_SIZE = 48
"""Casts remembered per :class:`PrimitiveSet` (least recently used dropped first)."""


def _rel(origins: FloatArray, centers: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    o = origins.reshape(-1, 1, 3)
    rel = o - centers[None, :, :]
    return rel[..., 0], rel[..., 1], rel[..., 2]


def ray_boxes(
    origins: FloatArray, dirs: FloatArray, centers: FloatArray, yaws: FloatArray, halves: FloatArray
) -> FloatArray:
    """Slab test against yawed boxes: centres ``(P, 3)``, yaws ``(P,)``, half extents ``(P, 3)``.

    Computed in float32 (the cost is memory traffic over ``(R, P)`` arrays; distances of a few
    metres keep sub-millimetre precision). Per axis the near/far slab distances are
    ``(-+h sign(d) - o) / d``, which avoids a min/max pair. A box is hit only at an entry
    farther than ``_EPS`` along the ray: from an origin inside a box, or on one of its faces
    (closer than ``_EPS``), that box is not seen.
    """
    f32 = np.float32
    c = np.cos(yaws).astype(f32)[None, :]
    s = np.sin(yaws).astype(f32)[None, :]
    ox, oy, oz = _rel(origins.astype(f32), centers.astype(f32))
    lx = c * ox + s * oy
    ly = -s * ox + c * oy
    d = dirs.astype(f32, copy=False)
    dx0, dy0 = d[:, 0:1], d[:, 1:2]
    # the same float32 operations in the same order as the expressions in the comments, with
    # the (R, P) temporaries reused in place (out=) instead of allocated per operation
    dx = c * dx0  # c * dx0 + s * dy0
    dx += s * dy0
    dy = -s * dx0  # -s * dx0 + c * dy0
    dy += c * dy0
    axes: tuple[tuple[Any, Any, Any, bool], ...] = (
        (lx, dx, halves[:, 0], True),
        (ly, dy, halves[:, 1], True),
        (oz, d[:, 2:3], halves[:, 2], False),
    )
    tnear: FloatArray | None = None
    tfar: FloatArray | None = None
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for lo, dd, h, own in axes:
            if own:  # safe = np.where(np.abs(dd) < _EPS, _EPS, dd); inv = 1 / safe
                np.copyto(dd, f32(_EPS), where=np.abs(dd) < _EPS)
                inv = np.divide(f32(1.0), dd, out=dd)
            else:
                inv = f32(1.0) / np.where(np.abs(dd) < _EPS, f32(_EPS), dd)
            # the slab ends (-h - lo) and (h - lo) depend on the shape only; scaled by 1/d the
            # smaller is the near distance (rounding is monotonic, so the same bits as picking
            # the end by the sign of d)
            h32 = h.astype(f32)[None, :]
            a = (-h32 - lo) * inv
            b = np.multiply(h32 - lo, inv, out=inv if inv.shape == a.shape else None)
            near = np.minimum(a, b)
            far = np.maximum(a, b, out=a)
            if tnear is None or tfar is None:
                tnear, tfar = near, far
            else:
                np.maximum(tnear, near, out=tnear)
                np.minimum(tfar, far, out=tfar)
    assert tnear is not None and tfar is not None
    # np.where((tfar >= tnear) & (tnear > _EPS), tnear, inf)
    hit = tfar >= tnear
    hit &= tnear > _EPS
    np.copyto(tnear, f32(np.inf), where=~hit)
    return tnear


def ray_cylinders(
    origins: FloatArray,
    dirs: FloatArray,
    centers: FloatArray,
    radii: FloatArray,
    half_heights: FloatArray,
    capped: NDArray[np.bool_],
) -> FloatArray:
    """Vertical cylinders (mid-height centres ``(P, 3)``); uncapped ones are open tubes.

    A tube (``capped[p] = False``) is its lateral surface only, hit from outside or inside.
    """
    # the same float64 operations in the same order as the expressions in the comments, with
    # the (R, P) temporaries reused in place (out=) instead of allocated per operation
    ox, oy, oz = _rel(origins, centers)
    dx, dy, dz = dirs[:, 0:1], dirs[:, 1:2], dirs[:, 2:3]
    a = dx * dx + dy * dy
    b = ox * dx  # 2.0 * (ox * dx + oy * dy)
    b += oy * dy
    np.multiply(2.0, b, out=b)
    cc = ox * ox + oy * oy - (radii * radii)[None, :]
    disc = b * b  # b * b - 4.0 * a * cc
    disc -= 4.0 * a * cc
    ok = disc >= 0.0
    ok &= a > _EPS
    np.copyto(disc, 0.0, where=~ok)  # sq = np.sqrt(np.where(ok, disc, 0.0))
    sq = np.sqrt(disc, out=disc)
    inv2a = np.where(a > _EPS, 0.5 / np.where(a > _EPS, a, 1.0), 0.0)
    hh = half_heights[None, :]
    best = np.full(b.shape, np.inf)
    inside_radius = cc < 0.0
    inside = inside_radius & (np.abs(oz) <= hh)
    t = np.empty(b.shape)
    w = np.empty(b.shape)
    valid = np.empty(b.shape, dtype=bool)
    cond = np.empty(b.shape, dtype=bool)
    for sign, allow in ((-1.0, ~inside_radius | ~capped[None, :]), (1.0, ~capped[None, :])):
        np.negative(b, out=t)  # t = (-b + sign * sq) * inv2a
        t += np.multiply(sign, sq, out=w)
        t *= inv2a
        np.multiply(t, dz, out=w)  # z = oz + t * dz
        z = np.add(oz, w, out=w)
        # valid = ok & allow & (t > _EPS) & (np.abs(z) <= hh)
        np.logical_and(ok, allow, out=valid)
        valid &= np.greater(t, _EPS, out=cond)
        valid &= np.less_equal(np.abs(z, out=z), hh, out=cond)
        valid &= np.less(t, best, out=cond)  # best = np.where(valid & (t < best), t, best)
        np.copyto(best, t, where=valid)
    with np.errstate(divide="ignore", invalid="ignore"):
        safe = np.where(np.abs(dz) < _EPS, _EPS, dz)
        r2max = (radii * radii)[None, :]
        px = np.empty(b.shape)
        for zc in (-hh, hh):
            np.divide(zc - oz, safe, out=t)  # t = (zc - oz) / safe
            np.multiply(t, dx, out=px)  # px = ox + t * dx
            np.add(ox, px, out=px)
            np.multiply(t, dy, out=w)  # py = oy + t * dy
            np.add(oy, w, out=w)
            np.multiply(px, px, out=px)  # r2 = px * px + py * py
            px += np.multiply(w, w, out=w)
            # valid = capped & (t > _EPS) & (r2 <= radii**2); best = where(valid & (t < best))
            np.logical_and(capped[None, :], np.greater(t, _EPS, out=cond), out=valid)
            valid &= np.less_equal(px, r2max, out=cond)
            valid &= np.less(t, best, out=cond)
            np.copyto(best, t, where=valid)
    # a capped cylinder containing the origin is ignored
    np.copyto(best, np.inf, where=inside & capped[None, :])
    return best


def ray_spheres(
    origins: FloatArray, dirs: FloatArray, centers: FloatArray, radii: FloatArray
) -> FloatArray:
    """Spheres: centres ``(P, 3)``, radii ``(P,)``.

    A sphere is hit only at an entry farther than ``_EPS`` along the ray, from an origin
    outside it (``c > 0``): from inside or on its surface it is not seen.
    """
    ox, oy, oz = _rel(origins, centers)
    b = ox * dirs[:, 0:1] + oy * dirs[:, 1:2] + oz * dirs[:, 2:3]
    c = ox * ox + oy * oy + oz * oz - (radii * radii)[None, :]
    disc = b * b - c
    t = -b - np.sqrt(np.where(disc >= 0.0, disc, 0.0))
    return np.where((disc >= 0.0) & (t > _EPS) & (c > 0.0), t, np.inf)


@dataclass(frozen=True, slots=True, eq=False)
class RayHits:
    """The nearest hit of each ray."""

    distance_m: FloatArray
    """Distance along each ray ``(R,)`` [m]; ``inf`` for no hit within range."""
    owner: IntArray
    """Owner index of the hit shape ``(R,)``; -1 for no hit."""
    unoccluded: dict[int, IntArray] = field(default_factory=dict)
    """For each requested owner, the rays ``(K,)`` that hit it ignoring every other owner."""


class PrimitiveSet:
    """A mutable collection of shapes, each tagged with an integer owner (object, wall, ...)."""

    def __init__(self) -> None:
        self._boxes: list[tuple[int, FloatArray, float, FloatArray]] = []
        self._cyls: list[tuple[int, FloatArray, float, float, bool]] = []
        self._spheres: list[tuple[int, FloatArray, float]] = []
        self._packed: dict[str, tuple[Any, ...]] | None = None
        self._scene_key = b""
        self._recent: OrderedDict[tuple[Any, ...], tuple[FloatArray, RayHits]] = OrderedDict()

    def _changed(self) -> None:
        self._packed = None

    def add_box(self, owner: int, center: FloatArray, yaw: float, size: FloatArray) -> None:
        """A box with full extents ``size`` ``(3,)`` [m] centred at ``center``, rotated by ``yaw``."""
        self._boxes.append(
            (owner, np.asarray(center, float), float(yaw), 0.5 * np.asarray(size, float))
        )
        self._changed()

    def add_cylinder(
        self, owner: int, center: FloatArray, radius: float, height: float, *, capped: bool = True
    ) -> None:
        """A vertical cylinder (or open tube when ``capped=False``) centred at ``center``."""
        self._cyls.append(
            (owner, np.asarray(center, float), float(radius), 0.5 * float(height), capped)
        )
        self._changed()

    def add_sphere(self, owner: int, center: FloatArray, radius: float) -> None:
        """A sphere."""
        self._spheres.append((owner, np.asarray(center, float), float(radius)))
        self._changed()

    def remove_owner(self, owner: int) -> None:
        """Drop every shape of ``owner``."""
        self._boxes = [b for b in self._boxes if b[0] != owner]
        self._cyls = [c for c in self._cyls if c[0] != owner]
        self._spheres = [s for s in self._spheres if s[0] != owner]
        self._changed()

    def __len__(self) -> int:
        return len(self._boxes) + len(self._cyls) + len(self._spheres)

    def _pack(self) -> dict[str, tuple[Any, ...]]:
        if self._packed is None:
            b, c, s = self._boxes, self._cyls, self._spheres
            self._packed = {
                "box": (
                    np.array([x[0] for x in b], dtype=np.int64),
                    np.array([x[1] for x in b]).reshape(-1, 3),
                    np.array([x[2] for x in b]),
                    np.array([x[3] for x in b]).reshape(-1, 3),
                ),
                "cyl": (
                    np.array([x[0] for x in c], dtype=np.int64),
                    np.array([x[1] for x in c]).reshape(-1, 3),
                    np.array([x[2] for x in c]),
                    np.array([x[3] for x in c]),
                    np.array([x[4] for x in c], dtype=bool),
                ),
                "sph": (
                    np.array([x[0] for x in s], dtype=np.int64),
                    np.array([x[1] for x in s]).reshape(-1, 3),
                    np.array([x[2] for x in s]),
                ),
            }
            # the shape counts, then every shape parameter in order: equal keys mean equal casts
            self._scene_key = np.array(
                [len(b), len(c), len(s)], dtype=np.int64
            ).tobytes() + b"".join(
                np.ascontiguousarray(a).tobytes()
                for kind in ("box", "cyl", "sph")
                for a in self._packed[kind]
            )
        return self._packed

    def cast(
        self,
        origin: FloatArray,
        dirs: FloatArray,
        max_range_m: float,
        *,
        track: tuple[int, ...] = (),
        cone: tuple[FloatArray, float] | None = None,
    ) -> RayHits:
        """Nearest hits of rays ``dirs`` ``(R, 3)`` (unit) from ``origin`` ``(3,)``.

        Args:
            origin: Common ray origin [m].
            dirs: Unit directions ``(R, 3)``.
            max_range_m: Hits farther than this are dropped [m].
            track: Owners whose occlusion-free hits to report in :attr:`RayHits.unoccluded`.
            cone: ``(axis (3,), half_angle_rad)`` containing every ray: shapes outside it are
                culled before the cast (a camera frustum).

        Returns:
            The hits (read-only arrays). A cast equal to a recent one (the same shapes in the
            same order, origin, directions bit for bit, range, tracked owners and cone) returns
            that cast's hits: the same values it would compute again.
        """
        origin = np.asarray(origin, dtype=np.float64).reshape(3)
        dirs = np.asarray(dirs)
        self._pack()
        key = (
            self._scene_key,
            origin.tobytes(),
            dirs.shape,
            dirs.dtype.str,
            float(max_range_m),
            tuple(int(o) for o in track),
            None
            if cone is None
            else (np.asarray(cone[0], dtype=np.float64).tobytes(), float(cone[1])),
        )
        recent = self._recent.get(key)
        if recent is not None and np.array_equal(recent[0], dirs):
            self._recent.move_to_end(key)
            return recent[1]
        hits = self._cast(origin, dirs, max_range_m, track, cone)
        for arr in (hits.distance_m, hits.owner, *hits.unoccluded.values()):
            arr.flags.writeable = False
        self._recent[key] = (dirs.copy(), hits)
        if len(self._recent) > _CACHE_SIZE:
            self._recent.popitem(last=False)
        return hits

    def _cast(
        self,
        origin: FloatArray,
        dirs: FloatArray,
        max_range_m: float,
        track: tuple[int, ...],
        cone: tuple[FloatArray, float] | None,
    ) -> RayHits:
        packed = self._pack()

        def visible(centers: FloatArray, radius: FloatArray) -> NDArray[np.bool_]:
            v = centers - origin
            dist = np.linalg.norm(v, axis=1)
            keep = dist - radius < max_range_m
            if cone is not None:
                axis, half = cone
                inside = dist <= radius
                cos_t = (v @ axis) / np.maximum(dist, 1e-12)
                theta = np.arccos(np.clip(cos_t, -1.0, 1.0))
                spread = np.arcsin(np.clip(radius / np.maximum(dist, 1e-12), 0.0, 1.0))
                keep &= inside | (theta - spread <= half)
            return np.asarray(keep)

        columns: list[FloatArray] = []
        owners: list[IntArray] = []
        b_own, b_c, b_yaw, b_h = packed["box"]
        if b_own.size:
            keep = visible(b_c, np.linalg.norm(b_h, axis=1))
            if np.any(keep):
                columns.append(ray_boxes(origin, dirs, b_c[keep], b_yaw[keep], b_h[keep]))
                owners.append(b_own[keep])
        c_own, c_c, c_r, c_hh, c_cap = packed["cyl"]
        if c_own.size:
            keep = visible(c_c, np.hypot(c_r, c_hh))
            if np.any(keep):
                columns.append(
                    ray_cylinders(origin, dirs, c_c[keep], c_r[keep], c_hh[keep], c_cap[keep])
                )
                owners.append(c_own[keep])
        s_own, s_c, s_r = packed["sph"]
        if s_own.size:
            keep = visible(s_c, s_r)
            if np.any(keep):
                columns.append(ray_spheres(origin, dirs, s_c[keep], s_r[keep]))
                owners.append(s_own[keep])
        n = dirs.shape[0]
        if not columns:
            return RayHits(np.full(n, np.inf), np.full(n, -1, dtype=np.int64), {})
        tmat = np.concatenate(columns, axis=1)
        own = np.concatenate(owners)
        idx = np.argmin(tmat, axis=1)
        dist = tmat[np.arange(n), idx]
        hit = dist <= max_range_m
        owner = np.where(hit, own[idx], -1)
        unoccluded = {}
        for o in track:
            cols = own == o
            if np.any(cols):
                unoccluded[o] = np.flatnonzero(np.any(tmat[:, cols] <= max_range_m, axis=1))
            else:
                unoccluded[o] = np.zeros(0, dtype=np.int64)
        return RayHits(np.where(hit, dist, np.inf), owner.astype(np.int64), unoccluded)
