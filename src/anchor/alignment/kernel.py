"""The fused swarm kernel of J (Eqs. 7-10 plus J_reach) over poses x points.

Every per-pose coefficient (both ellipsoids' tanh arguments, beta^2 rho^2, the reach arguments,
w_a J_align) is one small float64 product of the 36 pose monomials (:func:`_pose_products`) with
the fixed map of :mod:`anchor.alignment.quadrics`; then J_shell is one product, tanh, +1, product
and dot, and J_chassis one product, clip, sqrt, subtract, exp, log1p and dot, in the kernel dtype.
:class:`FusedKernel` is the part of :class:`~anchor.alignment.cost.Objective` that does this;
the plain per-term definitions the reference tests check live in ``cost.py``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from anchor.alignment.quadrics import (
    _CHASSIS_FEATURES,
    _EXPAND,
    _POLY_BASIS,
    _POS_BASIS,
    _quadric_features,
    _ShellGeometry,
)
from anchor.errors import AnchorValueError
from anchor.geometry import FloatArray
from anchor.types import FootprintBox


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


class FusedKernel:
    """The fused kernel of :class:`~anchor.alignment.cost.Objective` (see the module docstring).

    Reads the objective's point features, weights and term parameters; :meth:`_setup_fused`
    builds the constants once per objective.
    """

    _origin: FloatArray
    _d_ee: FloatArray | None
    _outer: _ShellGeometry
    _inner: _ShellGeometry | None
    _shell_w: FloatArray
    _chassis_w: FloatArray
    _shell_feat: NDArray[Any]
    _chassis_feat: NDArray[Any]
    _chassis_pts: FloatArray
    _chassis_xy1: FloatArray | None
    _chassis_plain_softplus: bool
    footprint_radius_m: float
    footprint_box: FootprintBox | None
    weights: tuple[float, float, float, float]
    alpha: float
    chassis_sharpness: float
    reach_sharpness: float
    delta_m: float
    normalizer: float
    dtype: np.dtype[Any]
    # set by _setup_fused
    _n_geom: int
    _k_chassis: int
    _k_reach: int
    _k_align: int
    _reach_w: FloatArray
    _fused_map_t: FloatArray
    _shell_wf: NDArray[Any]
    _chassis_wf: NDArray[Any]
    _rho_clip: Any
    _beta_r: Any
    _beta_rb2: Any

    _MAP_ATTRS = ("_n_geom", "_k_chassis", "_k_reach", "_k_align", "_reach_w", "_fused_map_t")

    def _setup_fused(self, template: FusedKernel | None = None) -> None:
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
