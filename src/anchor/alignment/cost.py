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
* J_chassis and the footprint check count the obstacle points up to ``chassis_height_m`` (the
  chassis cannot pass under them), and so the target's own points when the target stands on the
  floor (lowest point at most ``floor_object_max_z_m``): the gripper reaches into a box on the
  floor, the body must not stand on it;
* ``|P|`` is the (weighted) size of the obstacle set before cropping, the same for both terms.

Speed: ``objective(X)`` and :meth:`Objective.evaluator` run the fused kernel
(:mod:`anchor.alignment.kernel`, built on the pose polynomials of :mod:`anchor.alignment.quadrics`);
the per-term methods below (:meth:`Objective.terms`) are the plain definitions the reference
tests check. The point sets come from :mod:`anchor.alignment.points` (split, crop, voxel merge).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anchor.alignment.config import RefinerConfig
from anchor.alignment.kernel import FusedKernel, softplus
from anchor.alignment.points import (
    CropRegion,
    PreparedCloud,
    VoxelMerge,
    _crop_masks,
    _merge_points,
    prepare_cloud,
)
from anchor.alignment.quadrics import (
    _chassis_features,
    _chassis_frame_shell,
    _monomials,
    _ShellGeometry,
    moved_shell,
)
from anchor.errors import AnchorValueError
from anchor.geometry import FloatArray, Pose3
from anchor.reachability.shell import DualEllipsoidShell
from anchor.types import FootprintBox

__all__ = [
    "TERM_NAMES",
    "CropRegion",
    "Objective",
    "PreparedCloud",
    "build_objective",
    "moved_shell",
    "prepare_cloud",
    "softplus",
]

TERM_NAMES = ("align", "shell", "chassis", "reach")
"""Keys of :meth:`Objective.terms`, in the order of Eq. (7) plus the reachability term."""


class Objective(FusedKernel):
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
        return self._coarsened(voxel_size_m, chassis_pixel_m)

    def _coarsened(
        self,
        voxel_size_m: float | None,
        chassis_pixel_m: float | None,
        voxels: VoxelMerge | None = None,
    ) -> Objective:
        """:meth:`coarsened` with the voxel merge given (``points._merge_points``)."""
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
            voxels,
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
        return self._subset(region, shell_keep, chassis_keep)

    def _subset(
        self, region: CropRegion, shell_keep: NDArray[np.bool_], chassis_keep: NDArray[np.bool_]
    ) -> Objective:
        """:meth:`cropped` with its masks given (``shell_keep``, ``chassis_keep``)."""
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
    outer, _ = _chassis_frame_shell(shell, T_base_armbase)
    shell_local = prepared.shell_local
    chassis_local = prepared.chassis_local
    if region is not None:
        shell_keep, chassis_keep = _crop_masks(
            shell_local,
            chassis_local,
            region,
            prepared.target_world,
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
    return _objective(
        prepared,
        shell,
        T_base_armbase,
        float(footprint_radius_m),
        config,
        np.ascontiguousarray(shell_local),
        shell_w,
        np.ascontiguousarray(chassis_local),
        chassis_w,
        region,
        dt.type,
        footprint_box,
    )


def _objective(
    prepared: PreparedCloud,
    shell: DualEllipsoidShell,
    T_base_armbase: Pose3,
    footprint_radius_m: float,
    config: RefinerConfig,
    shell_local: FloatArray,
    shell_w: FloatArray,
    chassis_local: FloatArray,
    chassis_w: FloatArray,
    region: CropRegion | None,
    dtype: type[np.floating[Any]],
    footprint_box: FootprintBox | None,
    features64: tuple[FloatArray, FloatArray] | None = None,
) -> Objective:
    """The :class:`Objective` of :func:`build_objective` on its final (cropped, merged) points.

    ``features64``: the points' float64 features (``quadrics._monomials``,
    ``quadrics._chassis_features``) when the caller has them.
    """
    outer, inner = _chassis_frame_shell(shell, T_base_armbase)
    horiz = prepared.approach_world[:2]
    h = math.sqrt(float(horiz @ horiz))
    d_ee = horiz / h if h > 1e-6 else None
    stats = dict(prepared.stats)
    stats["shell"] = int(shell_local.shape[0])
    stats["chassis"] = int(chassis_local.shape[0])
    return Objective(
        origin_world=prepared.target_world,
        target_local=np.zeros(3),
        d_ee=d_ee,
        outer=outer,
        inner=inner,
        footprint_radius_m=footprint_radius_m,
        weights=(config.w_a, config.w_s, config.w_c, config.w_r),
        alpha=config.alpha,
        chassis_sharpness=config.chassis_sharpness,
        reach_sharpness=config.reach_sharpness,
        delta_m=config.delta_m,
        shell_points_local=shell_local,
        shell_weights=shell_w,
        chassis_points_local=chassis_local,
        chassis_weights=chassis_w,
        normalizer=prepared.normalizer,
        region=region,
        dtype=dtype,
        stats=stats,
        features64=features64,
        footprint_box=footprint_box,
    )
