"""The shell's quadric forms as exact polynomials of the chassis pose (the fused kernel's algebra).

A point's squared Mahalanobis distance d(p) to an ellipsoid posed at the chassis pose
(x, y, theta) is a quadratic polynomial in the point's coordinates (:func:`_monomials`, ten
monomials) whose coefficients are polynomials of degree <= 2 in (cos theta, sin theta) and in the
chassis position relative to the target. :class:`_Poly` derives, once per ellipsoid, the fixed
map from the pose features :data:`_POLY_BASIS` to those coefficients
(:func:`_quadric_features`), which :mod:`anchor.alignment.kernel` multiplies by the pose
products of a swarm. Also: the shell moved into the floor-level chassis frame (memoised).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from anchor.geometry import FloatArray, Pose3
from anchor.reachability.shell import DualEllipsoidShell


def _monomials(points_local: FloatArray, dtype: Any = np.float64) -> FloatArray:
    """The (10, N) features [x^2, y^2, z^2, xy, xz, yz, x, y, z, 1] of local points."""
    out = np.empty((10, points_local.shape[0]), dtype=dtype)
    out[6:9] = points_local.T  # one transposed copy; every product below is contiguous
    x, y, z = out[6], out[7], out[8]
    for row, (a, b) in enumerate(((x, x), (y, y), (z, z), (x, y), (x, z), (y, z))):
        np.multiply(a, b, out=out[row])
    out[9] = 1.0
    return out


def _chassis_features(points_local: FloatArray, dtype: Any = np.float64) -> FloatArray:
    """The (4, N) features [x^2 + y^2, x, y, 1] of local points (J_chassis, footprint)."""
    out = np.empty((4, points_local.shape[0]), dtype=dtype)
    out[1:3] = points_local[:, :2].T
    np.multiply(out[1], out[1], out=out[0])
    out[0] += out[2] * out[2]
    out[3] = 1.0
    return out


@dataclass(frozen=True, slots=True, eq=False)
class _ShellGeometry:
    """An ellipsoid in the floor-level chassis frame: (q - c)^T E (q - c)."""

    matrix: FloatArray
    center: FloatArray
    lambda_min: float
    """Smallest eigenvalue of :attr:`matrix` (the crop bound of :func:`_crop_masks`)."""


# ----------------------------------------------------------------------------- pose polynomials
_TRIG_BASIS = 5
"""Heading features ``[1, cos t, sin t, cos 2t, sin 2t]``."""
_POS_BASIS = 6
"""Position features ``[1, bx, by, bx^2, by^2, bx by]`` of the local chassis origin."""
_POLY_BASIS = _TRIG_BASIS * _POS_BASIS
"""Pose features: every product of a heading and a position feature (index 6 t + q)."""

_Mono = tuple[int, int, int, int]


class _Poly:
    """An exact polynomial in (c, s, bx, by) = (cos t, sin t, local chassis x, y) (kernel algebra).

    Used once per objective to turn the per-pose formulas of :meth:`Objective._coefficients` into a
    fixed ``(30, K)`` map from the pose features :data:`_POLY_BASIS` (exact: every coefficient has
    degree <= 2 in (c, s) and in (bx, by)).
    """

    __slots__ = ("terms",)

    def __init__(self, terms: dict[_Mono, float] | None = None) -> None:
        self.terms: dict[_Mono, float] = {} if terms is None else terms

    @staticmethod
    def const(value: float) -> _Poly:
        return _Poly({(0, 0, 0, 0): float(value)})

    def __add__(self, other: _Poly | float) -> _Poly:
        o = other if isinstance(other, _Poly) else _Poly.const(other)
        out = dict(self.terms)
        for k, v in o.terms.items():
            out[k] = out.get(k, 0.0) + v
        return _Poly(out)

    __radd__ = __add__

    def __neg__(self) -> _Poly:
        return _Poly({k: -v for k, v in self.terms.items()})

    def __sub__(self, other: _Poly | float) -> _Poly:
        return self + (-(other if isinstance(other, _Poly) else _Poly.const(other)))

    def __mul__(self, other: _Poly | float) -> _Poly:
        if not isinstance(other, _Poly):
            return _Poly({k: float(other) * v for k, v in self.terms.items()})
        out: dict[_Mono, float] = {}
        for (a, b, c, d), v in self.terms.items():
            for (e, f, g, h), w in other.terms.items():
                key = (a + e, b + f, c + g, d + h)
                out[key] = out.get(key, 0.0) + v * w
        return _Poly(out)

    __rmul__ = __mul__

    def __rsub__(self, other: float) -> _Poly:
        return _Poly.const(other) - self

    def features(self) -> FloatArray:
        """Coefficients ``(30,)`` on the pose features (uses c^2 + s^2 = 1 via the double angle)."""
        trig = {
            (0, 0): {0: 1.0},
            (1, 0): {1: 1.0},
            (0, 1): {2: 1.0},
            (2, 0): {0: 0.5, 3: 0.5},
            (0, 2): {0: 0.5, 3: -0.5},
            (1, 1): {4: 0.5},
        }
        pos = {(0, 0): 0, (1, 0): 1, (0, 1): 2, (2, 0): 3, (0, 2): 4, (1, 1): 5}
        vec = np.zeros(_POLY_BASIS)
        for (i, j, k, m), v in self.terms.items():
            if (i, j) not in trig or (k, m) not in pos:
                raise AssertionError(
                    f"pose polynomial term c^{i} s^{j} bx^{k} by^{m} off the basis"
                )
            for t, wt in trig[(i, j)].items():
                vec[t * _POS_BASIS + pos[(k, m)]] += wt * v
        return vec


def _expansion() -> FloatArray:
    """``(36, 30)``: each pose feature on the 36 products of trig and position monomials.

    Trig monomials ``[1, c, s, c^2, cs, s^2]``, position monomials ``[1, bx, by, bx^2, bx by,
    by^2]``. The kernel builds these 36 per-pose products with a few row operations (fewer numpy calls
    than the 30 features themselves); row ``6 i + k`` is trig monomial i times position
    monomial k.
    """
    trig = np.zeros((_TRIG_BASIS, 6))
    trig[0, 0] = 1.0
    trig[1, 1] = 1.0  # c
    trig[2, 2] = 1.0  # s
    trig[3, 3], trig[3, 5] = 1.0, -1.0  # cos 2t = c^2 - s^2
    trig[4, 4] = 2.0  # sin 2t = 2 c s
    pos = np.zeros((_POS_BASIS, 6))
    pos[0, 0] = 1.0
    pos[1, 1] = 1.0  # bx
    pos[2, 2] = 1.0  # by
    pos[3, 3] = 1.0  # bx^2
    pos[4, 5] = 1.0  # by^2
    pos[5, 4] = 1.0  # bx by
    full = np.einsum("ti,qk->iktq", trig, pos).reshape(36, _POLY_BASIS)
    return np.ascontiguousarray(full)


_EXPAND = _expansion()


def _quadric_polys(matrix: ArrayLike, center_xyz: ArrayLike, origin_z: float) -> list[_Poly]:
    """The 10 monomial coefficients of d(p) (as in :meth:`Objective._coefficients`) as polynomials."""
    E = [[float(v) for v in row] for row in np.asarray(matrix, dtype=np.float64)]
    center = [float(v) for v in np.asarray(center_xyz, dtype=np.float64)]
    c = _Poly({(1, 0, 0, 0): 1.0})
    s = _Poly({(0, 1, 0, 0): 1.0})
    bx = _Poly({(0, 0, 1, 0): 1.0})
    by = _Poly({(0, 0, 0, 1): 1.0})
    k0, k1, k2 = 0.5 * (E[0][0] + E[1][1]), 0.5 * (E[0][0] - E[1][1]), E[0][1]
    k3, k4 = 2.0 * E[0][2], 2.0 * E[1][2]
    c2 = c * c - s * s
    s2 = 2.0 * c * s
    u = [
        c * bx + s * by + center[0],
        c * by - s * bx + center[1],
        _Poly.const(center[2] - origin_z),
    ]
    Eu = [u[0] * E[i][0] + u[1] * E[i][1] + u[2] * E[i][2] for i in range(3)]
    return [
        k0 + k1 * c2 - k2 * s2,
        k0 - k1 * c2 + k2 * s2,
        _Poly.const(E[2][2]),
        2.0 * (k1 * s2 + k2 * c2),
        c * k3 - s * k4,
        s * k3 + c * k4,
        -2.0 * (c * Eu[0] - s * Eu[1]),
        -2.0 * (s * Eu[0] + c * Eu[1]),
        -2.0 * Eu[2],
        u[0] * Eu[0] + u[1] * Eu[1] + u[2] * Eu[2],
    ]


_CHASSIS_FEATURES = np.zeros((4, _POLY_BASIS))
"""rho^2 = |p - b|^2 on the chassis point features ``[|p|^2, px, py, 1]`` (rows) as pose features."""
_CHASSIS_FEATURES[0, 0] = 1.0
_CHASSIS_FEATURES[1, 1] = -2.0  # -2 bx
_CHASSIS_FEATURES[2, 2] = -2.0  # -2 by
_CHASSIS_FEATURES[3, 3] = 1.0  # bx^2
_CHASSIS_FEATURES[3, 4] = 1.0  # by^2

_QUADRIC_CACHE: dict[tuple[bytes, float, float], tuple[FloatArray, FloatArray, FloatArray]] = {}


def _quadric_features(geom: _ShellGeometry, origin_z: float) -> FloatArray:
    """The ``(10, 30)`` map from pose features to the monomial coefficients of d(p).

    The map is quadratic in ``w = c_z - origin_z`` (the ellipsoid centre's height above the local
    origin), so it is built once per ellipsoid at w = 0, +1, -1 with :class:`_Poly` and cached;
    any other height is the exact quadratic interpolation of the three.
    """
    key = (
        np.asarray(geom.matrix, dtype=np.float64).tobytes(),
        float(geom.center[0]),
        float(geom.center[1]),
    )
    parts = _QUADRIC_CACHE.get(key)
    if parts is None:
        at = [
            np.stack([p.features() for p in _quadric_polys(geom.matrix, [key[1], key[2], w], 0.0)])
            for w in (0.0, 1.0, -1.0)
        ]
        parts = (at[0], 0.5 * (at[1] - at[2]), 0.5 * (at[1] + at[2]) - at[0])
        if len(_QUADRIC_CACHE) > 64:
            _QUADRIC_CACHE.clear()
        _QUADRIC_CACHE[key] = parts
    w = float(geom.center[2]) - origin_z
    return parts[0] + w * parts[1] + (w * w) * parts[2]


_MOVED_CACHE: list[tuple[DualEllipsoidShell, Pose3, DualEllipsoidShell]] = []


def moved_shell(shell: DualEllipsoidShell, T_base_armbase: Pose3) -> DualEllipsoidShell:
    """``shell.transformed(T_base_armbase)``, memoised by identity (both are immutable)."""
    for s_, t_, moved in _MOVED_CACHE:
        if s_ is shell and t_ is T_base_armbase:
            return moved
    moved = shell.transformed(T_base_armbase)
    _MOVED_CACHE.insert(0, (shell, T_base_armbase, moved))
    del _MOVED_CACHE[8:]
    return moved


_FRAME_CACHE: list[
    tuple[DualEllipsoidShell, Pose3, tuple[_ShellGeometry, _ShellGeometry | None]]
] = []


def _geometry(ellipsoid: Any) -> _ShellGeometry:
    matrix = np.array(ellipsoid.matrix)
    return _ShellGeometry(matrix, np.array(ellipsoid.center), float(np.linalg.eigvalsh(matrix)[0]))


def _chassis_frame_shell(
    shell: DualEllipsoidShell, T_base_armbase: Pose3
) -> tuple[_ShellGeometry, _ShellGeometry | None]:
    """Both ellipsoids in the floor-level chassis frame, memoised by identity (immutable)."""
    for s_, t_, geoms in _FRAME_CACHE:
        if s_ is shell and t_ is T_base_armbase:
            return geoms
    moved = moved_shell(shell, T_base_armbase)
    geoms = (_geometry(moved.outer), None if moved.inner is None else _geometry(moved.inner))
    _FRAME_CACHE.insert(0, (shell, T_base_armbase, geoms))
    del _FRAME_CACHE[8:]
    return geoms
