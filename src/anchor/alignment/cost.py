"""The base-pose objective J of paper Eqs. (7)-(10), plus a target-reachability term.

For a floor-level chassis pose x = (x, y, theta) in the world frame (floor = the plane z = 0),

``J(x) = w_a J_align + w_s J_shell + w_c J_chassis + w_r J_reach``

* ``J_align = 1 - d_base . d_ee`` (Eq. 8): ``d_base = (cos theta, sin theta)`` is the chassis
  heading, ``d_ee`` the end-effector approach direction projected on the floor and normalised.
  When the approach has no horizontal component (a top-down grasp) ``d_ee`` is the horizontal
  direction from the candidate base to the target ("face the target").
* ``J_shell = 1/|P| sum_p sigma(alpha (1 - d_out(p))) sigma(alpha (d_in(p) - 1))`` (Eq. 9) over the
  obstacle points expressed in the candidate's arm-base frame.
* ``J_chassis = 1/|P| sum_p softplus(beta ((r_b + delta) - ||p_xy - c_b||))`` (Eq. 10), with
  ``c_b = (x, y)``, the stable softplus ``max(z, 0) + log1p(exp(-|z|))`` and a sharpness
  ``beta`` [1/m] (``beta = 1`` is the literal Eq. 10). Since ``rho >= 0`` bounds
  ``z <= beta (r_b + delta)``, the kernel uses ``log1p(exp(z))`` (same value to rounding, no
  overflow, a third of the passes) whenever that bound is <= 60, else the stable form.
* ``J_reach = softplus(kappa (d_out(t) - 1)) + softplus(kappa (1 - d_in(t)))`` for the target t:
  near zero deep inside the shell, ``ln 2`` on its boundary, growing linearly outside, so the swarm
  is pulled towards poses that reach the target. The hard counterpart is
  :meth:`Objective.target_in_shell` (``d_out(t) <= 1 and d_in(t) >= 1``).

Which points count (documented semantics):

* the obstacle set P is the cloud minus floor points (``z < ground_clearance_m``) minus the
  target's own points (cloud points within ``target_points_tolerance_m`` of ``target_points_world``,
  or, without those, within ``target_radius_m`` of the target position);
* J_shell additionally ignores the target's support surface: points within ``support_radius_m``
  horizontally of the target and at most ``support_depth_m`` below it (the table top under the
  object), because the gripper must approach the object over its support;
* J_chassis only counts points up to ``chassis_height_m`` (the chassis cannot pass under them);
* ``|P|`` is the (weighted) size of the obstacle set before cropping, the same for both terms.

Speed: a point's squared Mahalanobis distance to a posed ellipsoid is a quadratic polynomial in
its world coordinates, so the whole swarm x points grid is one ``(2P, 10) @ (10, N)`` product over
precomputed monomial features (coordinates relative to the target to avoid cancellation); the
sigmoid is evaluated as ``(1 + tanh(z / 2)) / 2`` (several times faster than ``expit``). Points that
cannot contribute more than ``crop_epsilon`` (1e-5) for any candidate in the search region are
dropped beforehand, and the kernel runs in float32 or float64.

The swarm path (``Objective.__call__`` and :meth:`Objective.evaluator`) is one fused kernel: the
per-pose coefficients (both ellipsoids' tanh arguments, beta^2 rho^2, the reach arguments and
w_a J_align) are polynomials of degree <= 2 in (cos theta, sin theta) and in the local chassis
position, so one small float64 product of 36 pose monomials with a fixed map gives all of them
(the map is derived exactly, once per ellipsoid, with a tiny polynomial algebra). J_chassis clips
beta rho at beta (r_b + delta) + 80 so that ``exp`` never produces float32 subnormals (10-60x
slower per element); that changes a point's term by < e^-80. :meth:`Objective.terms` keeps the
plain per-term path the reference tests check.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from anchor.errors import AnchorValueError
from anchor.geometry import FloatArray, Pose3, as_points
from anchor.reachability.shell import DualEllipsoidShell
from anchor.types import FootprintBox

if TYPE_CHECKING:
    from anchor.alignment.refine import RefinerConfig

__all__ = [
    "TERM_NAMES",
    "CropRegion",
    "Objective",
    "PreparedCloud",
    "build_objective",
    "prepare_cloud",
    "softplus",
]

_BRUTE_FORCE_PAIRS = 65536
"""Up to this many (near cloud point, target point) pairs the target test is brute force."""

TERM_NAMES = ("align", "shell", "chassis", "reach")
"""Keys of :meth:`Objective.terms`, in the order of Eq. (7) plus the reachability term."""


def softplus(z: NDArray[Any], out: NDArray[Any] | None = None) -> NDArray[Any]:
    """The numerically stable softplus ``max(z, 0) + log1p(exp(-|z|))``, dtype preserving."""
    z = np.asarray(z)
    tmp = np.abs(z)
    np.negative(tmp, out=tmp)
    np.exp(tmp, out=tmp)
    np.log1p(tmp, out=tmp)
    res: NDArray[Any] = np.maximum(z, 0, out=out)
    res += tmp
    return res


@dataclass(frozen=True, slots=True)
class CropRegion:
    """Where the candidate chassis origins may lie: a disc in the floor plane (world frame)."""

    center_xy: tuple[float, float]
    """Disc centre (x, y) [m], world frame."""
    radius_m: float
    """Disc radius [m]; every candidate chassis origin is within it."""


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


def _weighted_voxels(
    points: FloatArray, weights: FloatArray, voxel_m: float, planar: bool = False
) -> tuple[FloatArray, FloatArray]:
    """Weighted voxel centroids: one point per occupied voxel carrying the summed weight.

    Voxels come out in increasing order of their linear key (one sort, then segment sums).
    ``planar``: merge in floor-plane cells instead (the points' z ignored, the centroids at
    z = 0), the same as voxels of the points with z set to 0. Weights must be > 0.
    """
    w_in = np.asarray(weights, dtype=np.float64)
    if points.shape[0] == 0:
        if planar:
            points = points.copy()
            points[:, 2] = 0.0
        return points, w_in
    rows = 2 if planar else 3
    # Column-major copy: numpy's axis-0 reductions of an (N, 3) array are ~30x slower.
    cols = np.ascontiguousarray(points[:, :rows].T)
    q = cols * (1.0 / voxel_m)
    q -= np.floor(q.min(axis=1))[:, None]
    idx = q.astype(np.int64)  # q >= 0: truncation is floor
    dims = [int(v) + 1 for v in idx.max(axis=1)]
    n_keys = math.prod(dims)  # Python ints: no overflow
    if n_keys >= 2**62:  # keys would overflow int64: sort the voxel indices lexicographically
        order = np.lexsort(idx[::-1])
        srt = np.take(idx, order, axis=1)
        change = np.any(srt[:, 1:] != srt[:, :-1], axis=0)
        start = np.flatnonzero(np.concatenate(([True], change)))
        wp = w_in.take(order)
        w = np.add.reduceat(wp, start)
        sums = np.add.reduceat(np.take(cols, order, axis=1) * wp, start, axis=1)
        sums /= w
    else:
        keys = idx[0] * dims[1] + idx[1]
        if not planar:
            keys *= dims[2]
            keys += idx[2]
        if n_keys <= 4 * keys.size + 4096:
            # Few possible voxels: sum by key directly (no sort), keep the occupied ones (the
            # weights are > 0, so a voxel is occupied exactly when its weight sum is).
            w_all = np.bincount(keys, weights=w_in, minlength=n_keys)
            occupied = np.flatnonzero(w_all)
            w = np.asarray(w_all.take(occupied), dtype=np.float64)
            out = np.zeros((occupied.size, 3))
            for axis in range(rows):
                sums = np.bincount(keys, weights=cols[axis] * w_in, minlength=n_keys)
                out[:, axis] = sums.take(occupied) / w
            return out, w
        order = np.argsort(keys)
        k = keys.take(order)
        start = np.flatnonzero(np.concatenate(([True], k[1:] != k[:-1])))
        wp = w_in.take(order)
        w = np.add.reduceat(wp, start)
        sums = np.add.reduceat(np.take(cols, order, axis=1) * wp, start, axis=1)
        sums /= w
    out = np.zeros((w.size, 3))
    out[:, :rows] = sums.T
    return out, w


def _merge_points(
    shell_local: FloatArray,
    shell_w: FloatArray,
    chassis_local: FloatArray,
    chassis_w: FloatArray,
    voxel_m: float | None,
    chassis_pixel_m: float | None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The coarse point sets: J_shell points in voxels, J_chassis points in floor cells."""
    if voxel_m is not None:
        shell_local, shell_w = _weighted_voxels(shell_local, shell_w, voxel_m)
    if chassis_pixel_m is not None:  # J_chassis ignores height: merge on the floor plane
        chassis_local, chassis_w = _weighted_voxels(
            chassis_local, chassis_w, chassis_pixel_m, planar=True
        )
    elif voxel_m is not None:
        chassis_local, chassis_w = _weighted_voxels(chassis_local, chassis_w, voxel_m)
    return shell_local, shell_w, chassis_local, chassis_w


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


def _monomials6(rows3: FloatArray) -> FloatArray:
    """``(6, P)`` rows ``[1, u, v, u^2, u v, v^2]`` from ``rows3 = [1, u, v]`` ``(3, P)``."""
    out = np.empty((6, rows3.shape[1]))
    out[:3] = rows3
    u, v = rows3[1], rows3[2]
    np.multiply(u, u, out=out[3])
    np.multiply(u, v, out=out[4])
    np.multiply(v, v, out=out[5])
    return out


def _pose_products(trig3: FloatArray, pos3: FloatArray, work: _Work | None = None) -> FloatArray:
    """``(36, P)`` products of ``trig3 = [1, c, s]`` and ``pos3 = [1, bx, by]`` monomials.

    Both ``(3, P)``; row order as in :func:`_expansion`. Particles run along the last axis so
    every numpy inner loop is P long (a (P, 6, 6) layout is several times slower). With
    ``work``, ``trig3`` and ``pos3`` must be its rows ``trig6[:3]`` and ``pos6[:3]``; the
    products are written into its buffers (same values).
    """
    n = trig3.shape[1]
    if work is None:
        t = _monomials6(trig3)
        q = _monomials6(pos3)
        return np.multiply(t[:, None, :], q[None, :, :]).reshape(36, n)
    t, q = work.trig6, work.pos6
    for m in (t, q):
        np.multiply(m[1], m[1], out=m[3])
        np.multiply(m[1], m[2], out=m[4])
        np.multiply(m[2], m[2], out=m[5])
    np.multiply(t[:, None, :], q[None, :, :], out=work.products)
    return work.products.reshape(36, n)


class _Work:
    """Work buffers of one evaluator for one swarm size P (reused across calls)."""

    __slots__ = ("chassis", "pos6", "products", "shell", "shell_coef", "trig6")

    def __init__(self, p: int, g: int, n_shell: int, n_chassis: int, dtype: np.dtype[Any]):
        self.trig6 = np.empty((6, p))
        """Heading monomials ``[1, c, s, c^2, c s, s^2]``; row 0 stays 1."""
        self.pos6 = np.empty((6, p))
        """Position monomials ``[1, bx, by, bx^2, bx by, by^2]``; row 0 stays 1."""
        self.trig6[0] = 1.0
        self.pos6[0] = 1.0
        self.products = np.empty((6, 6, p))
        """The 36 pose products (:func:`_pose_products`)."""
        self.shell_coef = np.empty((g * p, 10), dtype=dtype)
        """Per-pose monomial coefficients of the tanh arguments, outer rows then inner rows."""
        self.shell = np.empty((g * p, n_shell), dtype=dtype) if n_shell else None
        """Pose x J_shell point values."""
        self.chassis = np.empty((p, n_chassis), dtype=dtype) if n_chassis else None
        """Pose x J_chassis point values."""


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


class Objective:
    """The batched cost J over chassis poses ``X (P, 3)`` = (x [m], y [m], theta [rad]), world frame.

    Built by :func:`build_objective`; immutable. ``objective(X)`` returns the total ``(P,)`` in
    float64 whatever the kernel dtype, :meth:`terms` the unweighted terms of :data:`TERM_NAMES`.
    """

    def __init__(
        self,
        *,
        origin_world: FloatArray,
        target_local: FloatArray,
        d_ee: FloatArray | None,
        outer: _ShellGeometry,
        inner: _ShellGeometry | None,
        footprint_radius_m: float,
        weights: tuple[float, float, float, float],
        alpha: float,
        chassis_sharpness: float,
        reach_sharpness: float,
        delta_m: float,
        shell_points_local: FloatArray,
        shell_weights: FloatArray,
        chassis_points_local: FloatArray,
        chassis_weights: FloatArray,
        normalizer: float,
        region: CropRegion | None,
        dtype: type[np.floating[Any]],
        stats: dict[str, int],
        features64: tuple[FloatArray, FloatArray] | None = None,
        template: Objective | None = None,
        footprint_box: FootprintBox | None = None,
    ) -> None:
        self._origin = origin_world
        self._target = target_local
        self._d_ee = d_ee
        self._outer = outer
        self._inner = inner
        self._geom_full: FloatArray
        self._geom_k: FloatArray
        if template is not None:  # same shell and target: share the pose-only constants
            self._geom_full = template._geom_full
            self._geom_k = template._geom_k
        else:
            geoms = [outer] if inner is None else [outer, inner]
            centers = np.array([q.center for q in geoms])
            self._geom_full = E = np.array([q.matrix for q in geoms])
            self._geom_k = np.stack(
                [
                    0.5 * (E[:, 0, 0] + E[:, 1, 1]),
                    0.5 * (E[:, 0, 0] - E[:, 1, 1]),
                    E[:, 0, 1],
                    2.0 * E[:, 0, 2],
                    2.0 * E[:, 1, 2],
                    centers[:, 0],
                    centers[:, 1],
                    centers[:, 2] - origin_world[2],
                ]
            )[:, :, None]
        self.footprint_radius_m = footprint_radius_m
        """Footprint radius r_b [m]."""
        self.footprint_box = footprint_box
        """The chassis rectangle of the hard footprint check (``None``: the disc r_b)."""
        self._chassis_xy1: FloatArray | None = None  # [x; y; 1] of the J_chassis points, lazily
        self.weights = weights
        """(w_a, w_s, w_c, w_r)."""
        self.alpha = alpha
        """Sigmoid sharpness alpha of Eq. (9) (on the dimensionless quadratic forms)."""
        self.chassis_sharpness = chassis_sharpness
        """Softplus sharpness beta of Eq. (10) [1/m]."""
        self.reach_sharpness = reach_sharpness
        """Softplus sharpness kappa of the reachability term."""
        self.delta_m = delta_m
        """Footprint margin delta [m]."""
        self.region = region
        """The candidate region the point sets were cropped for (``None``: not cropped)."""
        self.normalizer = normalizer
        """|P| of Eqs. (9)-(10): weighted obstacle count before cropping (>= 1)."""
        self.stats = dict(stats)
        """Point counts: cloud, floor, target, obstacles, support, shell, chassis (after crop)."""
        self._shell_pts = shell_points_local
        self._shell_w = shell_weights
        self._chassis_pts = chassis_points_local
        self._chassis_w = chassis_weights
        self.dtype = np.dtype(dtype)
        """Kernel dtype (float32 or float64)."""
        # Features from the float64 points (shared with with_dtype twins), rounded once to the
        # kernel dtype.
        if features64 is None:
            features64 = (_monomials(shell_points_local), _chassis_features(chassis_points_local))
        self._features64 = features64
        self._shell_feat = features64[0].astype(dtype, copy=False)
        self._shell_wk = np.ascontiguousarray(shell_weights, dtype=dtype)
        self._chassis_feat = features64[1].astype(dtype, copy=False)
        self._chassis_wk = np.ascontiguousarray(chassis_weights, dtype=dtype)
        self._chassis_plain_softplus = chassis_sharpness * (footprint_radius_m + delta_m) <= 60.0
        self._setup_fused(template)

    _MAP_ATTRS = ("_n_geom", "_k_chassis", "_k_reach", "_k_align", "_reach_w", "_fused_map_t")

    def _setup_fused(self, template: Objective | None = None) -> None:
        """Constants of the fused kernel :meth:`_fused_local`.

        A ``(K, 36)`` map from pose products to every per-pose coefficient (tanh arguments of
        both ellipsoids, beta^2 rho^2, reach arguments, w_a J_align), point-independent and so
        shared with ``template`` (an objective with the same shell, target and weights), and the
        point weights with the term weights and 1/|P| folded in.
        """
        if template is not None:
            for name in self._MAP_ATTRS:
                setattr(self, name, getattr(template, name))
        else:
            self._setup_map()
        w_s, w_c = self.weights[1], self.weights[2]
        scale = (0.25 if self._inner is not None else 0.5) * w_s / self.normalizer
        self._shell_wf = np.ascontiguousarray(self._shell_w * scale, dtype=self.dtype)
        self._chassis_wf = np.ascontiguousarray(
            self._chassis_w * (w_c / self.normalizer), dtype=self.dtype
        )
        beta_r = self.chassis_sharpness * (self.footprint_radius_m + self.delta_m)
        self._rho_clip = self.dtype.type((beta_r + 80.0) ** 2)
        self._beta_r = self.dtype.type(beta_r)
        self._beta_rb2 = self.dtype.type((self.chassis_sharpness * self.footprint_radius_m) ** 2)

    def _setup_map(self) -> None:
        half = 0.5 * self.alpha
        geoms = [self._outer] if self._inner is None else [self._outer, self._inner]
        quads = [_quadric_features(g, float(self._origin[2])) for g in geoms]  # (10, 30) each
        cols = [-half * quads[0]]
        cols[0][9, 0] += half  # alpha (1 - d_out) / 2
        if len(quads) > 1:
            cols.append(half * quads[1])
            cols[1][9, 0] -= half  # alpha (d_in - 1) / 2
        self._n_geom = len(quads)
        self._k_chassis = 10 * len(quads)
        cols.append(self.chassis_sharpness**2 * _CHASSIS_FEATURES)
        k = self.reach_sharpness
        self._k_reach = self._k_chassis + 4
        reach = [k * quads[0][9]]
        reach[0][0] -= k  # kappa (d_out - 1)
        if len(quads) > 1:
            reach.append(-k * quads[1][9])
            reach[1][0] += k  # kappa (1 - d_in)
        cols.append(np.stack(reach))
        self._k_align = self._k_reach + len(reach)
        self._reach_w = np.full(len(reach), self.weights[3])
        if self._d_ee is not None:
            align = np.zeros((1, _POLY_BASIS))
            align[0, 0] = 1.0
            align[0, _POS_BASIS] = -float(self._d_ee[0])  # cos t
            align[0, 2 * _POS_BASIS] = -float(self._d_ee[1])  # sin t
            cols.append(self.weights[0] * align)
        self._fused_map_t = np.ascontiguousarray(np.concatenate(cols, axis=0) @ _EXPAND.T)

    # ------------------------------------------------------------------ introspection
    @property
    def n_shell_points(self) -> int:
        """Points J_shell is summed over (after exclusions, crop and any voxel merge)."""
        return int(self._shell_pts.shape[0])

    @property
    def n_chassis_points(self) -> int:
        """Points J_chassis is summed over."""
        return int(self._chassis_pts.shape[0])

    @property
    def approach_xy(self) -> FloatArray | None:
        """d_ee of Eq. (8) ``(2,)`` (``None`` for a vertical approach: face the target)."""
        return None if self._d_ee is None else self._d_ee.copy()

    @property
    def origin_world(self) -> FloatArray:
        """World position ``(3,)`` [m] of the local frame the kernel works in (the target)."""
        return self._origin.copy()

    def shell_points_world(self) -> FloatArray:
        """The J_shell points ``(N, 3)`` [m], world frame."""
        return np.asarray(self._shell_pts + self._origin, dtype=np.float64)

    def chassis_points_world(self) -> FloatArray:
        """The J_chassis points ``(N, 3)`` [m], world frame."""
        return np.asarray(self._chassis_pts + self._origin, dtype=np.float64)

    def with_dtype(self, dtype: type[np.floating[Any]] | str) -> Objective:
        """The same objective evaluated in another dtype (``float32`` or ``float64``)."""
        dt = np.dtype(dtype)
        if dt not in (np.dtype(np.float32), np.dtype(np.float64)):
            raise AnchorValueError(f"dtype must be float32 or float64, got {dt}")
        return self._variant(
            self._shell_pts,
            self._shell_w,
            self._chassis_pts,
            self._chassis_w,
            region=self.region,
            dtype=dt.type,
            stats=self.stats,
            features64=self._features64,
        )

    def coarsened(
        self, voxel_size_m: float | None, chassis_pixel_m: float | None = None
    ) -> Objective:
        """The same objective on merged points, without re-splitting or re-cropping the cloud.

        As :func:`build_objective` with ``voxel_size_m`` and ``chassis_pixel_m`` on this
        objective's (cropped) point sets; |P| is unchanged.
        """
        for name, value in (("voxel_size_m", voxel_size_m), ("chassis_pixel_m", chassis_pixel_m)):
            if value is not None and not (math.isfinite(value) and value > 0.0):
                raise AnchorValueError(f"{name} must be > 0 [m] or None, got {value!r}")
        sp, sw, cp, cw = _merge_points(
            self._shell_pts,
            self._shell_w,
            self._chassis_pts,
            self._chassis_w,
            voxel_size_m,
            chassis_pixel_m,
        )
        stats = dict(self.stats)
        stats["shell"], stats["chassis"] = int(sp.shape[0]), int(cp.shape[0])
        return self._variant(
            np.ascontiguousarray(sp),
            sw,
            np.ascontiguousarray(cp),
            cw,
            region=self.region,
            dtype=self.dtype.type,
            stats=stats,
        )

    def cropped(self, region: CropRegion, crop_epsilon: float = 1e-5) -> Objective:
        """The same objective for candidates in a smaller ``region`` (a subset of this one's).

        Drops the points that cannot contribute more than ``crop_epsilon`` there (the rule of
        :func:`build_objective`) from this objective's point sets; |P| is unchanged.
        """
        if not (math.isfinite(crop_epsilon) and 0.0 < crop_epsilon < 1.0):
            raise AnchorValueError(f"crop_epsilon must be in (0, 1), got {crop_epsilon!r}")
        shell_keep, chassis_keep = _crop_masks(
            self._shell_pts,
            self._chassis_pts,
            region,
            self._origin,
            self._outer,
            self.footprint_radius_m,
            self.alpha,
            self.chassis_sharpness,
            self.delta_m,
            crop_epsilon,
            self.footprint_box,
        )
        stats = dict(self.stats)
        stats["shell"] = int(np.count_nonzero(shell_keep))
        stats["chassis"] = int(np.count_nonzero(chassis_keep))
        f64 = self._features64
        return self._variant(
            self._shell_pts.compress(shell_keep, axis=0),
            self._shell_w.compress(shell_keep),
            self._chassis_pts.compress(chassis_keep, axis=0),
            self._chassis_w.compress(chassis_keep),
            region=region,
            dtype=self.dtype.type,
            stats=stats,
            features64=(
                f64[0].compress(shell_keep, axis=1),
                f64[1].compress(chassis_keep, axis=1),
            ),
        )

    def _variant(
        self,
        shell_points_local: FloatArray,
        shell_weights: FloatArray,
        chassis_points_local: FloatArray,
        chassis_weights: FloatArray,
        *,
        region: CropRegion | None,
        dtype: type[np.floating[Any]],
        stats: dict[str, int],
        features64: tuple[FloatArray, FloatArray] | None = None,
    ) -> Objective:
        """This objective (same target, shell, weights, normaliser) on other point sets."""
        return Objective(
            origin_world=self._origin,
            target_local=self._target,
            d_ee=self._d_ee,
            outer=self._outer,
            inner=self._inner,
            footprint_radius_m=self.footprint_radius_m,
            weights=self.weights,
            alpha=self.alpha,
            chassis_sharpness=self.chassis_sharpness,
            reach_sharpness=self.reach_sharpness,
            delta_m=self.delta_m,
            shell_points_local=shell_points_local,
            shell_weights=shell_weights,
            chassis_points_local=chassis_points_local,
            chassis_weights=chassis_weights,
            normalizer=self.normalizer,
            region=region,
            dtype=dtype,
            stats=stats,
            features64=features64,
            template=self,
            footprint_box=self.footprint_box,
        )

    # ------------------------------------------------------------------ kernels
    def _poses(self, X: ArrayLike) -> FloatArray:
        x = np.asarray(X, dtype=np.float64)
        if x.ndim == 1 and x.shape == (3,):
            x = x.reshape(1, 3)
        if x.ndim != 2 or x.shape[1] != 3:
            raise AnchorValueError(f"poses must have shape (P, 3) = (x, y, theta), got {x.shape}")
        if not np.isfinite(x).all():
            raise AnchorValueError("poses contain non-finite values")
        return x

    def _coefficients(self, X: FloatArray) -> tuple[FloatArray, FloatArray | None]:
        """(P, 10) coefficients of d_out(p) (and d_in(p)) on the monomials of local points.

        With the ellipsoid posed by R = Rz(theta) and the chassis origin b: M = R E R^T and
        d(p) = p^T M p - 2 (M m)^T p + m^T M m with m = b + R c. Writing m = R u,
        u = R^T b + c: M m = R (E u) and m^T M m = u^T E u. Both ellipsoids are processed in one
        broadcast over ``(G, P)``.
        """
        E = self._geom_full  # (G, 3, 3)
        k = self._geom_k  # per-geometry constants, (8, G, 1)
        c = np.cos(X[:, 2])
        s = np.sin(X[:, 2])
        bx = X[:, 0] - self._origin[0]
        by = X[:, 1] - self._origin[1]
        G, P = E.shape[0], X.shape[0]
        u = np.empty((G, P, 3))
        u[:, :, 0] = c * bx + s * by + k[5]
        u[:, :, 1] = c * by - s * bx + k[6]
        u[:, :, 2] = k[7]
        Eu = np.matmul(u, E)  # E symmetric: rows of u @ E are E u
        c2 = c * c - s * s
        s2 = 2.0 * c * s
        coef = np.empty((G, P, 10))
        hd_c2 = k[1] * c2
        b_s2 = k[2] * s2
        coef[:, :, 0] = k[0] + hd_c2 - b_s2
        coef[:, :, 1] = k[0] - hd_c2 + b_s2
        coef[:, :, 2] = E[:, 2, 2, None]
        coef[:, :, 3] = 2.0 * (k[1] * s2 + k[2] * c2)
        coef[:, :, 4] = c * k[3] - s * k[4]
        coef[:, :, 5] = s * k[3] + c * k[4]
        coef[:, :, 6] = -2.0 * (c * Eu[:, :, 0] - s * Eu[:, :, 1])
        coef[:, :, 7] = -2.0 * (s * Eu[:, :, 0] + c * Eu[:, :, 1])
        coef[:, :, 8] = -2.0 * Eu[:, :, 2]
        coef[:, :, 9] = np.einsum("gpi,gpi->gp", u, Eu)
        return coef[0], (coef[1] if G > 1 else None)

    def _target_quadrics(
        self, coef: tuple[FloatArray, FloatArray | None]
    ) -> tuple[FloatArray, FloatArray | None]:
        # The target is the local origin: d(t) is the constant coefficient.
        return coef[0][:, 9], (None if coef[1] is None else coef[1][:, 9])

    def _align(self, X: FloatArray) -> FloatArray:
        c, s = np.cos(X[:, 2]), np.sin(X[:, 2])
        if self._d_ee is not None:
            return np.asarray(1.0 - (c * self._d_ee[0] + s * self._d_ee[1]), dtype=np.float64)
        dx = self._target[0] - (X[:, 0] - self._origin[0])
        dy = self._target[1] - (X[:, 1] - self._origin[1])
        norm = np.hypot(dx, dy)
        safe = np.where(norm > 1e-12, norm, 1.0)
        dot = np.where(norm > 1e-12, (c * dx + s * dy) / safe, 1.0)
        return np.asarray(1.0 - dot, dtype=np.float64)

    def _shell(self, X: FloatArray, coefs: tuple[FloatArray, FloatArray | None]) -> FloatArray:
        if self._shell_pts.shape[0] == 0:
            return np.zeros(X.shape[0])
        half = 0.5 * self.alpha
        P = X.shape[0]
        # tanh argument: alpha (1 - d_out) / 2 and alpha (d_in - 1) / 2.
        rows = [-half * coefs[0]]
        rows[0][:, 9] += half
        if coefs[1] is not None:
            inner = half * coefs[1]
            inner[:, 9] -= half
            rows.append(inner)
        coef = np.concatenate(rows, axis=0).astype(self.dtype, copy=False)
        z = coef @ self._shell_feat
        np.tanh(z, out=z)
        z += 1
        if self._inner is not None:
            prod = z[:P]
            prod *= z[P:]
            scale = 0.25
        else:
            prod = z
            scale = 0.5
        return np.asarray(prod @ self._shell_wk, dtype=np.float64) * (scale / self.normalizer)

    def _chassis(self, X: FloatArray) -> FloatArray:
        if self._chassis_pts.shape[0] == 0:
            return np.zeros(X.shape[0])
        bx = X[:, 0] - self._origin[0]
        by = X[:, 1] - self._origin[1]
        coef = np.stack([np.ones_like(bx), -2.0 * bx, -2.0 * by, bx * bx + by * by], axis=1)
        rho = coef.astype(self.dtype, copy=False) @ self._chassis_feat
        np.maximum(rho, 0, out=rho)
        np.sqrt(rho, out=rho)
        beta = self.dtype.type(self.chassis_sharpness)
        rho *= -beta
        rho += self.dtype.type(self.chassis_sharpness * (self.footprint_radius_m + self.delta_m))
        if self._chassis_plain_softplus:
            # z <= beta (r_b + delta) <= 60: log1p(exp(z)) cannot overflow and equals the stable
            # form to rounding, in two passes instead of six.
            np.exp(rho, out=rho)
            sp = np.log1p(rho, out=rho)
        else:
            sp = softplus(rho, out=rho)
        return np.asarray(sp @ self._chassis_wk, dtype=np.float64) / self.normalizer

    def _reach(self, coefs: tuple[FloatArray, FloatArray | None]) -> FloatArray:
        d_out, d_in = self._target_quadrics(coefs)
        k = self.reach_sharpness
        value = softplus(k * (d_out - 1.0))
        if d_in is not None:
            value = value + softplus(k * (1.0 - d_in))
        return np.asarray(value, dtype=np.float64)

    def terms(self, X: ArrayLike) -> dict[str, FloatArray]:
        """Unweighted terms ``{"align", "shell", "chassis", "reach"}``, each ``(P,)`` float64."""
        x = self._poses(X)
        return self._terms(x, self._coefficients(x))

    def _terms(
        self, x: FloatArray, coefs: tuple[FloatArray, FloatArray | None]
    ) -> dict[str, FloatArray]:
        """:meth:`terms` for validated poses and their :meth:`_coefficients`."""
        return {
            "align": self._align(x),
            "shell": self._shell(x, coefs),
            "chassis": self._chassis(x),
            "reach": self._reach(coefs),
        }

    def total_from_terms(self, terms: dict[str, FloatArray]) -> FloatArray:
        """Eq. (7) plus the reach term from a :meth:`terms` mapping."""
        w_a, w_s, w_c, w_r = self.weights
        return np.asarray(
            w_a * terms["align"]
            + w_s * terms["shell"]
            + w_c * terms["chassis"]
            + w_r * terms["reach"],
            dtype=np.float64,
        )

    def __call__(self, X: ArrayLike) -> FloatArray:
        """Total cost ``(P,)`` (float64) for poses ``X (P, 3)`` (the fused kernel)."""
        return self._fused(self._poses(X))

    def evaluator(
        self, polar: bool = False, infeasible_cost: float = 0.0
    ) -> Callable[[FloatArray], FloatArray]:
        """A swarm's cost callable: :meth:`__call__` without input checks, reusing work buffers.

        For optimisers that call the cost many times with finite ``(P, 3)`` float64 rows (the
        buffers are kept per swarm size P). Not thread-safe: one evaluator per thread.

        Args:
            polar: Rows are ``(r [m], phi [rad], psi [rad])`` around the target instead of world
                poses: the chassis origin at distance r and bearing phi from the target, heading
                ``theta = phi + pi + psi`` (psi = 0 faces the target).
            infeasible_cost: Added to J for poses that fail the hard checks in the kernel dtype
                (the target outside the shell, or a J_chassis point strictly inside the footprint
                radius r_b); 0 evaluates J alone.
        """
        if not (math.isfinite(infeasible_cost) and infeasible_cost >= 0.0):
            raise AnchorValueError(
                f"infeasible_cost must be finite and >= 0, got {infeasible_cost}"
            )
        buffers: dict[int, _Work] = {}
        n_s, n_c, g = self._shell_feat.shape[1], self._chassis_feat.shape[1], self._n_geom
        origin_xy = self._origin[:2].copy()

        def cost(X: FloatArray) -> FloatArray:
            p = X.shape[0]
            work = buffers.get(p)
            if work is None:
                work = buffers[p] = _Work(p, g, n_s, n_c, self.dtype)
            trig3, pos3 = work.trig6[:3], work.pos6[:3]
            if polar:
                r, phi = X[:, 0], X[:, 1]
                np.cos(phi, out=pos3[1])
                np.sin(phi, out=pos3[2])
                pos3[1:] *= r
                heading = phi + X[:, 2]  # theta - pi
                np.cos(heading, out=trig3[1])
                np.sin(heading, out=trig3[2])
                np.negative(trig3[1:], out=trig3[1:])
            else:
                np.cos(X[:, 2], out=trig3[1])
                np.sin(X[:, 2], out=trig3[2])
                np.subtract(X[:, :2].T, origin_xy[:, None], out=pos3[1:])
            return self._fused_local(
                trig3, pos3, work.shell, work.chassis, infeasible_cost, work=work
            )

        return cost

    def _fused(self, X: FloatArray) -> FloatArray:
        """J for validated world poses ``(P, 3)`` (see :meth:`_fused_local`)."""
        p = X.shape[0]
        trig3 = np.ones((3, p))
        pos3 = np.ones((3, p))
        np.cos(X[:, 2], out=trig3[1])
        np.sin(X[:, 2], out=trig3[2])
        np.subtract(X[:, :2].T, self._origin[:2, None], out=pos3[1:])
        return self._fused_local(trig3, pos3)

    def _fused_local(
        self,
        trig3: FloatArray,
        pos3: FloatArray,
        shell_buf: NDArray[Any] | None = None,
        chassis_buf: NDArray[Any] | None = None,
        infeasible_cost: float = 0.0,
        work: _Work | None = None,
    ) -> FloatArray:
        """J ``(P,)`` from ``trig3 = [1, cos t, sin t]`` and ``pos3 = [1, bx, by]``, ``(3, P)``.

        ``(bx, by)`` is the chassis origin relative to the target (the local origin).
        One small float64 product gives every per-pose coefficient; then J_shell is one product,
        tanh, +1, product and dot, and J_chassis one product, clip, sqrt, subtract, exp, log1p
        and dot, in the kernel dtype, into the optional work buffers (``work``: an evaluator's
        buffers for this P, ``trig3`` and ``pos3`` being its rows).
        """
        p = trig3.shape[1]
        coef = self._fused_map_t @ _pose_products(trig3, pos3, work)  # (K, P)
        w_a, w_s, w_c, _ = self.weights
        kr, g = self._k_reach, self._n_geom
        # softplus of the two reach arguments in one ufunc call (a (2, P) array: call overhead
        # dominates, unlike the point terms where logaddexp is slower than the stable form).
        total = self._reach_w @ np.logaddexp(0.0, coef[kr : kr + g])
        if self._d_ee is not None:
            total += coef[self._k_align]
        else:  # face the target: d_ee = -b / |b|
            c, s, bx, by = trig3[1], trig3[2], pos3[1], pos3[2]
            norm = np.sqrt(bx * bx + by * by)
            far = norm > 1e-12
            dot = np.where(far, -(c * bx + s * by) / np.where(far, norm, 1.0), 1.0)
            total += w_a * (1.0 - dot)
        dt = self.dtype
        n_s = self._shell_feat.shape[1]
        if w_s != 0.0 and n_s:
            # Outer rows, then inner rows.
            sc = np.empty((g * p, 10), dtype=dt) if work is None else work.shell_coef
            sc[:p] = coef[:10].T
            if g == 2:
                sc[p:] = coef[10:20].T
            z = np.matmul(sc, self._shell_feat, out=shell_buf)
            np.tanh(z, out=z)
            z += 1.0
            prod = np.multiply(z[:p], z[p:], out=z[:p]) if g == 2 else z
            total += prod @ self._shell_wf
        if infeasible_cost > 0.0:
            bad = (coef[kr : kr + g] > 0.0).any(axis=0)  # d_out(t) > 1 or d_in(t) < 1
        if (w_c != 0.0 or infeasible_cost > 0.0) and self._chassis_feat.shape[1]:
            kc = self._k_chassis
            q = np.matmul(coef[kc : kc + 4].T.astype(dt), self._chassis_feat, out=chassis_buf)
            if infeasible_cost > 0.0 and self.footprint_box is None:
                # a point strictly inside r_b: (beta rho)^2 < (beta r_b)^2
                bad |= q.min(axis=1) < self._beta_rb2
            elif infeasible_cost > 0.0:
                bad |= self._box_hit(trig3, pos3)
            # Clamping beta rho to <= beta (r_b + delta) + 80 keeps exp() out of the subnormal
            # range (10-60x slower per element in float32); it changes a point's term by < e^-80.
            np.clip(q, 0.0, self._rho_clip, out=q)
            np.sqrt(q, out=q)  # beta rho
            np.subtract(self._beta_r, q, out=q)  # beta (r_b + delta - rho)
            if self._chassis_plain_softplus:
                np.exp(q, out=q)
                np.log1p(q, out=q)
            else:
                q = softplus(q.copy(), out=q)
            total += q @ self._chassis_wf
        if infeasible_cost > 0.0:
            total += infeasible_cost * bad
        return np.asarray(total, dtype=np.float64)

    def _box_hit(self, trig3: FloatArray, pos3: FloatArray) -> NDArray[np.bool_]:
        """``(P,)``: a J_chassis point lies strictly inside :attr:`footprint_box` (float64)."""
        inside = self._box_inside(trig3[1], trig3[2], pos3[1], pos3[2])
        return np.asarray(inside.any(axis=1), dtype=np.bool_)

    def _box_inside(
        self, c: FloatArray, s: FloatArray, bx: FloatArray, by: FloatArray
    ) -> NDArray[np.bool_]:
        """``(P, N)``: which J_chassis points lie strictly inside :attr:`footprint_box`.

        For poses with heading cosines ``c``, sines ``s`` and origin-relative positions
        ``(bx, by)``, each ``(P,)``: the points' base-frame coordinates are
        ``u = c (px - bx) + s (py - by)`` and ``v = c (py - by) - s (px - bx)``, two
        ``(P, 3) @ (3, N)`` products.
        """
        box = self.footprint_box
        assert box is not None
        xy1 = self._chassis_xy1
        if xy1 is None:
            pts = self._chassis_pts
            xy1 = self._chassis_xy1 = np.vstack([pts[:, 0], pts[:, 1], np.ones(pts.shape[0])])
        u = np.column_stack([c, s, -(c * bx + s * by)]) @ xy1
        v = np.column_stack([-s, c, s * bx - c * by]) @ xy1
        return box.contains_uv(u, v)

    # ------------------------------------------------------------------ hard checks
    def target_quadrics(self, X: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(d_out(t), d_in(t)) of the target per pose, ``(P,)`` each (d_in = +inf: no core)."""
        x = self._poses(X)
        d_out, d_in = self._target_quadrics(self._coefficients(x))
        return d_out.copy(), (np.full(x.shape[0], np.inf) if d_in is None else d_in.copy())

    def target_in_shell(self, X: ArrayLike) -> NDArray[np.bool_]:
        """Hard reachability: ``d_out(t) <= 1 and d_in(t) >= 1`` per pose, ``(P,)``."""
        d_out, d_in = self.target_quadrics(X)
        return np.asarray((d_out <= 1.0) & (d_in >= 1.0), dtype=np.bool_)

    def footprint_hits(self, X: ArrayLike) -> NDArray[np.int64]:
        """Number of J_chassis points strictly inside the footprint, ``(P,)``.

        The footprint is :attr:`footprint_box` at each pose's heading when set, else the disc r_b.
        """
        return self._footprint_hits(self._poses(X))

    def _footprint_hits(self, x: FloatArray) -> NDArray[np.int64]:
        if self._chassis_pts.shape[0] == 0:
            return np.zeros(x.shape[0], dtype=np.int64)
        bx = x[:, 0] - self._origin[0]
        by = x[:, 1] - self._origin[1]
        if self.footprint_box is not None:  # the swarm penalty's own test (_box_hit)
            inside = self._box_inside(np.cos(x[:, 2]), np.sin(x[:, 2]), bx, by)
        else:
            dx = self._chassis_pts[None, :, 0] - bx[:, None]
            dy = self._chassis_pts[None, :, 1] - by[:, None]
            inside = dx * dx + dy * dy < self.footprint_radius_m**2
        return np.asarray(inside.sum(axis=1), dtype=np.int64)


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


def _vector3(name: str, value: ArrayLike) -> FloatArray:
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise AnchorValueError(f"{name} must be 3 numbers, got {value!r}") from exc
    if arr.shape != (3,) or not np.isfinite(arr).all():
        raise AnchorValueError(f"{name} must be 3 finite numbers [m], got {arr.tolist()}")
    return arr


@dataclass(frozen=True, slots=True, eq=False)
class PreparedCloud:
    """The obstacle split of one cloud for one target (module docstring), reusable across stages."""

    target_world: FloatArray
    """Target position ``(3,)`` [m], world frame (the local origin)."""
    approach_world: FloatArray
    """Unit approach direction ``(3,)``, world frame."""
    shell_local: FloatArray
    """J_shell candidate points ``(N, 3)`` relative to the target [m]."""
    chassis_local: FloatArray
    """J_chassis candidate points ``(M, 3)`` relative to the target [m]."""
    normalizer: float
    """|P|: obstacle count (>= 1)."""
    stats: dict[str, int]
    """Point counts: cloud, floor, target, obstacles, support."""


def prepare_cloud(
    target_world: ArrayLike,
    approach_world: ArrayLike,
    cloud_world: ArrayLike,
    config: RefinerConfig | None = None,
    *,
    target_points_world: ArrayLike | None = None,
) -> PreparedCloud:
    """Validate the inputs and split the cloud into the J_shell and J_chassis point sets.

    Raises:
        AnchorValueError: NaN/empty/malformed cloud, non-finite target, zero approach vector.
    """
    if config is None:
        from anchor.alignment.refine import RefinerConfig

        config = RefinerConfig()
    target = _vector3("target_world", target_world)
    approach = _vector3("approach_world", approach_world)
    norm = math.sqrt(float(approach @ approach))  # = np.linalg.norm, without its wrapper
    if norm <= 1e-12:
        raise AnchorValueError(
            f"approach_world must be a non-zero direction, got {approach.tolist()}"
        )
    cloud = as_points(cloud_world, "cloud_world", allow_empty=False)
    n_cloud = cloud.shape[0]
    # Masks via np.compress on (N, 3) rows and column arithmetic: boolean row indexing and
    # per-row einsum/hypot are several times slower in numpy.
    above_floor = cloud[:, 2] >= config.ground_clearance_m
    local = cloud.compress(above_floor, axis=0)
    for k in range(3):  # column by column: a (3,) broadcast over (N, 3) runs N loops of 3
        local[:, k] -= target[k]
    lx, ly, lz = local[:, 0], local[:, 1], local[:, 2]
    horiz_d2 = lx * lx + ly * ly
    if target_points_world is not None:
        own = as_points(target_points_world, "target_points_world") - target
        is_target = np.zeros(local.shape[0], dtype=bool)
        if own.shape[0] > 0 and local.shape[0] > 0:
            # Only points near the target can lie on it: query those.
            reach = float(np.sqrt(np.max(np.sum(own * own, axis=1))))
            d2 = horiz_d2 + lz * lz
            near = np.flatnonzero(d2 <= (reach + config.target_points_tolerance_m) ** 2)
            tol = config.target_points_tolerance_m
            if 0 < near.size * own.shape[0] <= _BRUTE_FORCE_PAIRS:
                # Few pairs: all squared distances at once (cheaper than building a tree; the
                # same test, squared distance < tol^2, summed over x, y, z in order).
                d2_pairs = cdist(local.take(near, axis=0), own, "sqeuclidean")
                is_target[near] = d2_pairs.min(axis=1) < tol * tol
            elif near.size:
                dist, _ = cKDTree(own).query(
                    local.take(near, axis=0), k=1, distance_upper_bound=tol
                )
                is_target[near] = np.isfinite(dist)
    else:
        is_target = horiz_d2 + lz * lz <= config.target_radius_m**2
    keep = ~is_target
    local = local.compress(keep, axis=0)
    horiz_d2 = horiz_d2.compress(keep)
    lz = local[:, 2]
    support = (
        (horiz_d2 <= config.support_radius_m**2) & (lz <= 0.0) & (lz >= -config.support_depth_m)
    )
    stats = {
        "cloud": n_cloud,
        "floor": int(n_cloud - np.count_nonzero(above_floor)),
        "target": int(np.count_nonzero(is_target)),
        "obstacles": int(local.shape[0]),
        "support": int(np.count_nonzero(support)),
    }
    return PreparedCloud(
        target_world=target,
        approach_world=approach / norm,
        shell_local=local.compress(~support, axis=0),
        chassis_local=local.compress(lz + target[2] <= config.chassis_height_m, axis=0),
        normalizer=float(max(local.shape[0], 1)),
        stats=stats,
    )


def _crop_masks(
    shell_local: FloatArray,
    chassis_local: FloatArray,
    region: CropRegion,
    target: FloatArray,
    outer: _ShellGeometry,
    footprint_radius_m: float,
    alpha: float,
    chassis_sharpness: float,
    delta_m: float,
    crop_epsilon: float,
    footprint_box: FootprintBox | None = None,
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Which J_shell / J_chassis points can contribute more than ``crop_epsilon`` in ``region``."""
    cx = float(region.center_xy[0]) - target[0]
    cy = float(region.center_xy[1]) - target[1]
    rad = float(region.radius_m)
    if not (math.isfinite(cx) and math.isfinite(cy) and math.isfinite(rad) and rad >= 0.0):
        raise AnchorValueError(f"region must be finite with radius >= 0, got {region}")
    log_eps = math.log(1.0 / crop_epsilon)
    # J_shell: sigma(alpha (1 - d_out)) < exp(alpha (1 - d_out)) <= eps once
    # d_out >= 1 + ln(1/eps)/alpha; d_out >= lambda_min |u|^2 with |u_xy| >= rho_min - |c_xy|.
    lam = outer.lambda_min
    c_xy = float(np.hypot(outer.center[0], outer.center[1]))
    dx, dy = shell_local[:, 0] - cx, shell_local[:, 1] - cy
    rho_min = np.sqrt(dx * dx + dy * dy)
    rho_min -= rad + c_xy
    np.maximum(rho_min, 0.0, out=rho_min)
    dz = shell_local[:, 2] + (target[2] - outer.center[2])
    shell_keep = lam * (rho_min * rho_min + dz * dz) < 1.0 + log_eps / alpha
    # J_chassis: softplus(beta (R - rho)) < exp(beta (R - rho)) <= eps once
    # rho >= R + ln(1/eps)/beta.
    reach_c = footprint_radius_m + delta_m + log_eps / chassis_sharpness
    if footprint_box is not None:  # the hard check needs every point the rectangle can cover
        reach_c = max(reach_c, footprint_box.circumradius_m)
    dx, dy = chassis_local[:, 0] - cx, chassis_local[:, 1] - cy
    chassis_keep = dx * dx + dy * dy < (reach_c + rad) ** 2
    return shell_keep, chassis_keep


def build_objective(
    target_world: ArrayLike,
    approach_world: ArrayLike,
    cloud_world: ArrayLike,
    shell: DualEllipsoidShell,
    T_base_armbase: Pose3,
    footprint_radius_m: float,
    config: RefinerConfig | None = None,
    *,
    target_points_world: ArrayLike | None = None,
    region: CropRegion | None = None,
    voxel_size_m: float | None = None,
    dtype: type[np.floating[Any]] | str | None = None,
    prepared: PreparedCloud | None = None,
    chassis_pixel_m: float | None = None,
    footprint_box: FootprintBox | None = None,
) -> Objective:
    """Build the batched objective J (module docstring) for one target.

    Args:
        target_world: Target position t ``(3,)`` [m], world frame.
        approach_world: End-effector approach direction ``(3,)``, world frame (any length > 0).
        cloud_world: Observed cloud ``(N, 3)`` [m], world frame, N >= 1, finite.
        shell: Reachability shell in the arm-base frame.
        T_base_armbase: Arm base in the floor-level chassis frame (includes the standing height).
        footprint_radius_m: Chassis footprint radius r_b [m] (> 0).
        config: Weights and term parameters (:class:`~anchor.alignment.RefinerConfig` defaults).
        target_points_world: The target's own points ``(M, 3)`` [m]; cloud points within
            ``config.target_points_tolerance_m`` of them are not obstacles.
        region: Disc holding every candidate chassis origin; points that cannot contribute more
            than ``config.crop_epsilon`` for any candidate in it are dropped. ``None``: no crop.
        voxel_size_m: Merge the (cropped) points into weighted voxel centroids of this size [m]
            (a coarse stage); ``None`` keeps full resolution.
        dtype: Kernel dtype, ``"float32"`` or ``"float64"`` (default ``config.dtype``).
        prepared: A :func:`prepare_cloud` result for these inputs, to skip re-splitting the cloud
            (then ``target_world``, ``approach_world`` and ``cloud_world`` are not re-read).
        chassis_pixel_m: Merge the J_chassis points into weighted centroids of floor-plane cells
            of this size [m] instead (J_chassis only sees horizontal distances, so points stacked
            vertically merge exactly); ``None`` follows ``voxel_size_m``.
        footprint_box: The chassis rectangle for :meth:`Objective.footprint_hits` (the hard
            check); ``None`` uses the disc ``footprint_radius_m``. J_chassis is Eq. (10) either
            way.

    Returns:
        The :class:`Objective`.

    Raises:
        AnchorValueError: NaN/empty/malformed cloud, non-finite target, zero approach vector,
            non-positive footprint radius or voxel size.
    """
    if config is None:
        from anchor.alignment.refine import RefinerConfig

        config = RefinerConfig()
    if prepared is None:
        prepared = prepare_cloud(
            target_world,
            approach_world,
            cloud_world,
            config,
            target_points_world=target_points_world,
        )
    if not (math.isfinite(footprint_radius_m) and footprint_radius_m > 0.0):
        raise AnchorValueError(f"footprint_radius_m must be > 0 [m], got {footprint_radius_m!r}")
    if voxel_size_m is not None and not (math.isfinite(voxel_size_m) and voxel_size_m > 0.0):
        raise AnchorValueError(f"voxel_size_m must be > 0 [m] or None, got {voxel_size_m!r}")
    dt = np.dtype(config.dtype if dtype is None else dtype)
    if dt not in (np.dtype(np.float32), np.dtype(np.float64)):
        raise AnchorValueError(f"dtype must be 'float32' or 'float64', got {dt}")
    target = prepared.target_world
    horiz = prepared.approach_world[:2]
    h = math.sqrt(float(horiz @ horiz))
    d_ee = horiz / h if h > 1e-6 else None
    shell_local = prepared.shell_local
    chassis_local = prepared.chassis_local

    outer, inner = _chassis_frame_shell(shell, T_base_armbase)
    if region is not None:
        shell_keep, chassis_keep = _crop_masks(
            shell_local,
            chassis_local,
            region,
            target,
            outer,
            footprint_radius_m,
            config.alpha,
            config.chassis_sharpness,
            config.delta_m,
            config.crop_epsilon,
            footprint_box,
        )
        shell_local = shell_local.compress(shell_keep, axis=0)
        chassis_local = chassis_local.compress(chassis_keep, axis=0)
    shell_w = np.ones(shell_local.shape[0])
    chassis_w = np.ones(chassis_local.shape[0])
    if chassis_pixel_m is not None and not (
        math.isfinite(chassis_pixel_m) and chassis_pixel_m > 0.0
    ):
        raise AnchorValueError(f"chassis_pixel_m must be > 0 [m] or None, got {chassis_pixel_m!r}")
    shell_local, shell_w, chassis_local, chassis_w = _merge_points(
        shell_local, shell_w, chassis_local, chassis_w, voxel_size_m, chassis_pixel_m
    )
    stats = dict(prepared.stats)
    stats["shell"] = int(shell_local.shape[0])
    stats["chassis"] = int(chassis_local.shape[0])
    return Objective(
        origin_world=target,
        target_local=np.zeros(3),
        d_ee=d_ee,
        outer=outer,
        inner=inner,
        footprint_radius_m=float(footprint_radius_m),
        weights=(config.w_a, config.w_s, config.w_c, config.w_r),
        alpha=config.alpha,
        chassis_sharpness=config.chassis_sharpness,
        reach_sharpness=config.reach_sharpness,
        delta_m=config.delta_m,
        shell_points_local=np.ascontiguousarray(shell_local),
        shell_weights=shell_w,
        chassis_points_local=np.ascontiguousarray(chassis_local),
        chassis_weights=chassis_w,
        normalizer=prepared.normalizer,
        region=region,
        dtype=dt.type,
        stats=stats,
        footprint_box=footprint_box,
    )
