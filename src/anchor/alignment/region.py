"""The refinement's search region: the reach annulus, its polar coordinates and its SE(2) grid.

The *reach annulus* (:func:`reach_annulus`) holds every chassis pose from which the target can lie
inside the shell's outer ellipsoid, so it holds every feasible pose. Stage 1 searches it in polar
coordinates (r, phi, psi): the chassis origin at distance r and bearing phi from the target,
heading ``theta = phi + pi + psi`` (psi = 0 faces the target). :func:`grid_poses` lays the
5 cm x 5 deg grid over it (the grid the refiner is complete on), and a
:class:`FeasibilityCertificate` says, per bearing sector, why none of its grid poses is feasible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from anchor.alignment.quadrics import moved_shell
from anchor.geometry import FloatArray, Pose3
from anchor.reachability.shell import DualEllipsoidShell

__all__ = [
    "FeasibilityCertificate",
    "ReachAnnulus",
    "SectorReasons",
    "grid_poses",
    "reach_annulus",
]


@dataclass(frozen=True, slots=True)
class SectorReasons:
    """Grid poses of one bearing sector of the search region, by the first hard check they fail."""

    bearing_min_rad: float
    """Sector start: bearing of the chassis origin seen from the target [rad], world frame."""
    bearing_max_rad: float
    """Sector end [rad]."""
    poses: int
    """Grid poses in the sector (annulus positions x headings)."""
    outside_shell: int
    """Poses with the target outside the shell (outer ellipsoid or inner core)."""
    footprint: int
    """Target in the shell, but an obstacle point inside the (checked) footprint."""
    floor: int
    """Footprint clear of cloud points, but not known free in the occupancy grid."""
    unknown_floor: int
    """Of :attr:`floor`, footprints with no occupied cell, only floor not observed yet (counted
    when the occupancy offers ``traversable_at(xy, radius, allow_unknown=True)``, else 0)."""
    feasible: int
    """Poses passing every check (0 in a certificate of infeasibility)."""

    @property
    def reason(self) -> str:
        """The check that rejects most of the sector's poses that reach the target."""
        if self.poses == 0:
            return "no grid pose"
        if self.feasible:
            return "feasible"
        if self.footprint + self.floor == 0:
            return "shell"
        counts = {
            "footprint": self.footprint,
            "occupied floor": self.floor - self.unknown_floor,
            "unknown floor": self.unknown_floor,
        }
        return max(counts, key=lambda k: counts[k])


@dataclass(frozen=True, slots=True)
class FeasibilityCertificate:
    """Why no pose of the search region's grid is feasible (or how many are), per bearing sector."""

    step_m: float
    """Grid step of the chassis position [m]."""
    step_rad: float
    """Grid step of the heading [rad]."""
    r_min_m: float
    """Inner radius of the search region (the reach annulus) [m]."""
    r_max_m: float
    """Outer radius [m]."""
    sectors: tuple[SectorReasons, ...]
    """Per bearing sector, counter-clockwise from bearing -pi."""

    @property
    def poses(self) -> int:
        """Grid poses checked."""
        return sum(s.poses for s in self.sectors)

    @property
    def feasible(self) -> int:
        """Grid poses passing every hard check."""
        return sum(s.feasible for s in self.sectors)

    def summary(self) -> str:
        """One line: the totals, then each sector's dominant reason."""
        tot = {
            k: sum(getattr(s, k) for s in self.sectors)
            for k in ("outside_shell", "footprint", "floor", "unknown_floor")
        }
        parts = (
            f"{tot['outside_shell']} target outside the shell, {tot['footprint']} obstacle "
            f"point in the footprint, {tot['floor']} footprint not known free "
            f"({tot['unknown_floor']} of them only unobserved floor)"
        )
        sectors = "; ".join(
            f"{math.degrees(s.bearing_min_rad):.0f}..{math.degrees(s.bearing_max_rad):.0f} deg: "
            f"{s.reason}"
            for s in self.sectors
        )
        return (
            f"{self.feasible} of {self.poses} grid poses ({100 * self.step_m:.0f} cm x "
            f"{math.degrees(self.step_rad):.0f} deg, r {self.r_min_m:.2f}-{self.r_max_m:.2f} m) "
            f"feasible; rejected: {parts}; by sector: {sectors}"
        )


def grid_poses(
    annulus: ReachAnnulus, target_xy: FloatArray, step_m: float, step_rad: float
) -> FloatArray:
    """``(P, 3)`` poses of the SE(2) grid over the annulus that can hold the target.

    Positions on the world-aligned grid ``target_xy - r_max + k step_m`` (both axes) whose distance
    to the target lies in ``[r_min, r_max]``; headings ``-pi + j step_rad``, kept when their offset
    psi from facing the target lies in the annulus' psi range (every pose from which the target can
    be inside the outer ellipsoid does).
    """
    positions, which, heads = _grid_layout(annulus, target_xy, step_m, step_rad)
    return np.column_stack([positions[which], heads])


def _grid_layout(
    annulus: ReachAnnulus, target_xy: FloatArray, step_m: float, step_rad: float
) -> tuple[FloatArray, NDArray[np.int64], FloatArray]:
    """:func:`grid_poses` as positions ``(M, 2)``, each pose's position index and its heading."""
    r_max, r_min = annulus.r_max_m, annulus.r_min_m
    k = np.arange(0.0, 2.0 * r_max + 1e-9, step_m) - r_max
    gx, gy = np.meshgrid(k, k, indexing="ij")
    d2 = gx * gx + gy * gy
    keep = (d2 <= r_max * r_max + 1e-12) & (d2 >= r_min * r_min - 1e-12)
    dx, dy = gx[keep], gy[keep]
    heads = -math.pi + step_rad * np.arange(round(2.0 * math.pi / step_rad))
    phi = np.arctan2(dy, dx)
    theta = np.broadcast_to(heads[None, :], (dx.size, heads.size))
    if annulus.psi_periodic:
        ok = np.ones(theta.shape, dtype=bool)
    else:
        psi = np.mod(theta - phi[:, None], 2.0 * math.pi) - math.pi  # theta - phi - pi, wrapped
        ok = (psi >= annulus.psi_min_rad) & (psi <= annulus.psi_max_rad)
    rows, cols = np.nonzero(ok)
    positions = np.column_stack([dx + float(target_xy[0]), dy + float(target_xy[1])])
    return positions, rows.astype(np.int64), heads[cols]


@dataclass(frozen=True, slots=True)
class ReachAnnulus:
    """Chassis poses that can hold the target in the outer ellipsoid (floor plane, target-centred)."""

    r_min_m: float
    """Smallest chassis-origin-to-target horizontal distance [m]."""
    r_max_m: float
    """Largest chassis-origin-to-target horizontal distance [m]."""
    psi_min_rad: float
    """Smallest heading offset psi from facing the target [rad]."""
    psi_max_rad: float
    """Largest heading offset psi [rad]."""
    psi_periodic: bool
    """Whether every heading is possible (psi spans [-pi, pi))."""
    center_r_m: float = 0.0
    """Distance [m] from the chassis origin to the slice centre (the most central reach)."""
    center_psi_rad: float = 0.0
    """psi that puts the target on the slice centre's bearing [rad]."""


_CIRCLES: dict[int, FloatArray] = {}


def _unit_circle(samples: int) -> FloatArray:
    """``(2, samples)`` rows (cos phi, sin phi) at ``samples`` even angles from 0 (cached)."""
    circle = _CIRCLES.get(samples)
    if circle is None:
        phi = np.linspace(0.0, 2.0 * math.pi, samples, endpoint=False)
        circle = np.stack([np.cos(phi), np.sin(phi)])
        circle.flags.writeable = False
        if len(_CIRCLES) > 16:
            _CIRCLES.clear()
        _CIRCLES[samples] = circle
    return circle


_SliceConstants = tuple[FloatArray, FloatArray, FloatArray, float, float, FloatArray, FloatArray]
_SLICE_CACHE: list[tuple[Any, _SliceConstants]] = []


def _slice_constants(outer: Any) -> _SliceConstants:
    """Height-independent parts of :func:`reach_annulus`, memoised by ellipsoid identity.

    For one (immutable) chassis-frame ellipsoid: ``(A, c, A^-1 e, E_zz, e . A^-1 e, eigenvalues
    of A, eigenvectors of A)``.
    """
    for key, consts in _SLICE_CACHE:
        if key is outer:
            return consts
    E, c = outer.matrix, outer.center
    A, e = E[:2, :2], E[:2, 2]
    A_inv_e = np.linalg.solve(A, e)
    lam, V = np.linalg.eigh(A)
    consts = (A, c, A_inv_e, E[2, 2], float(e @ A_inv_e), lam, V)
    _SLICE_CACHE.insert(0, (outer, consts))
    del _SLICE_CACHE[8:]
    return consts


def reach_annulus(
    shell: DualEllipsoidShell, T_base_armbase: Pose3, target_height_m: float, samples: int = 720
) -> ReachAnnulus | None:
    """The (r, psi) ranges of chassis poses whose outer ellipsoid contains a target at a height.

    Slices the outer ellipsoid, expressed in the floor-level chassis frame, at ``z = target_height_m``
    and measures that ellipse from the chassis origin. Returns ``None`` when the slice is empty.
    """
    A, c, A_inv_e, E22, eAe, lam_A, V = _slice_constants(moved_shell(shell, T_base_armbase).outer)
    w = float(target_height_m) - float(c[2])
    k = 1.0 - E22 * w * w + w * w * eAe
    if k <= 0.0:
        return None
    q0 = c[:2] - w * A_inv_e
    lam = lam_A / k  # the eigenvalues of A / k (same eigenvectors)
    # Boundary points as two contiguous rows (x, y).
    bx, by = q0[:, None] + V @ (_unit_circle(samples) / np.sqrt(lam)[:, None])
    radii = np.sqrt(bx * bx + by * by)
    pad = 0.01
    r_max = float(radii.max()) * 1.001 + pad
    r_center = float(np.hypot(q0[0], q0[1]))
    psi_center = -math.atan2(float(q0[1]), float(q0[0])) if r_center > 1e-9 else 0.0
    origin_inside = float(q0 @ (A / k) @ q0) <= 1.0
    if origin_inside:
        return ReachAnnulus(0.0, r_max, -math.pi, math.pi, True, r_center, psi_center)
    r_min = max(float(radii.min()) - pad, 0.0)
    ref = math.atan2(float(q0[1]), float(q0[0]))
    bearing = np.mod(np.arctan2(by, bx) - ref + math.pi, 2 * math.pi)
    bearing = bearing - math.pi + ref
    # psi = -(target bearing in the chassis frame); pad by 2 degrees.
    lo = -float(bearing.max()) - math.radians(2.0)
    hi = -float(bearing.min()) + math.radians(2.0)
    return ReachAnnulus(r_min, r_max, lo, hi, False, r_center, psi_center)


def _polar_to_poses(R: FloatArray, target_xy: FloatArray) -> FloatArray:
    r, phi = R[:, 0], R[:, 1]
    X = np.empty_like(R)
    np.cos(phi, out=X[:, 0])
    X[:, 0] *= r
    X[:, 0] += target_xy[0]
    np.sin(phi, out=X[:, 1])
    X[:, 1] *= r
    X[:, 1] += target_xy[1]
    np.add(phi, R[:, 2], out=X[:, 2])  # theta = phi + pi + psi, wrapped into [-pi, pi)
    np.mod(X[:, 2], 2 * math.pi, out=X[:, 2])
    X[:, 2] -= math.pi
    return X


def _poses_to_polar(X: FloatArray, target_xy: FloatArray) -> FloatArray:
    dx, dy = X[:, 0] - target_xy[0], X[:, 1] - target_xy[1]
    phi = np.arctan2(dy, dx)
    psi = np.mod(X[:, 2] - phi - math.pi + math.pi, 2 * math.pi) - math.pi
    return np.stack([np.hypot(dx, dy), phi, psi], axis=1)
