"""The refinement's loops compiled with numba (the ``fast`` extra; ``RefinerConfig.backend``).

Imported only through :func:`anchor.alignment.backend.load_jit`. The compiled pieces:

* :func:`fused_cost`: the fused kernel of J (:mod:`anchor.alignment.kernel`) for a batch of
  poses, one pass over the points per pose. The per-pose coefficients are the same float64
  product of the 36 pose monomials with the fixed map; the point terms run in float32 with
  ``1 + tanh z = 2 / (1 + exp(-2 z))`` and the stable softplus, using :func:`_exp32` (a
  Cody-Waite reduced degree-7 polynomial, relative error ~1e-7) and a series ``log1p`` on
  ``(0, 1]`` so that the point loops vectorise (libm's scalar ``tanhf``/``log1pf`` are 20x
  slower than numpy's SIMD loops). The sums are reassociated (vector partial sums), so values
  agree with the numpy kernel to float32 rounding, not bit for bit.
* :func:`swarm`: :meth:`~anchor.alignment.pso.ParticleSwarm.minimize`'s iterations (the same
  float64 update, element by element, on the same random draws) around :func:`bounded_cost`:
  a particle's sums stop once the point-free terms plus J_chassis reach its personal best
  (:func:`_pose_cost`; the terms are non-negative, so the swarm's decisions are those of the
  full J). The polish and the lattice stop theirs at their own bounds the same way.
* :func:`polish`: the compass search of :func:`anchor.alignment.refine._polish`.
* :func:`split_cloud`: the point-set split of :func:`anchor.alignment.points.prepare_cloud` in
  one pass, with the same arithmetic (the same arrays).
* :func:`crop_features`: the annulus crop of the full-resolution point sets and their
  features (:func:`anchor.alignment.points._crop_masks`, ``quadrics._monomials``,
  ``quadrics._chassis_features``) in one pass, with the same arithmetic (the same arrays).
* :func:`weighted_voxels`: :func:`anchor.alignment.points._weighted_voxels` (stage 1's merged
  cloud) in its direct-sum case, with the same sums in the same order (the same arrays).
* :func:`stages`: the refiner's stage 1 (and its lattice), the re-ranking, the stage-2 crop
  and swarm and the polish in one call (what ``refine`` runs between the stage-1 start and the
  float64 scoring), so that one refinement makes a handful of Python-level steps.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np
from llvmlite import ir  # type: ignore[import-untyped]
from numba.core import types
from numba.extending import intrinsic

_F = np.float32
_ONE = _F(1.0)
_TWO = _F(2.0)
_ZERO = _F(0.0)
_LOG2E = _F(1.4426950408889634)
_LN2_HI = _F(0.693359375)
_LN2_LO = _F(-2.12194440e-4)
_EXP_LO = _F(-87.0)
_EXP_HI = _F(88.0)
_C2, _C3, _C4 = _F(1.0 / 2.0), _F(1.0 / 6.0), _F(1.0 / 24.0)
_C5, _C6, _C7 = _F(1.0 / 120.0), _F(1.0 / 720.0), _F(1.0 / 5040.0)
_A3, _A5, _A7 = _F(1.0 / 3.0), _F(1.0 / 5.0), _F(1.0 / 7.0)
_A9, _A11, _A13 = _F(1.0 / 9.0), _F(1.0 / 11.0), _F(1.0 / 13.0)
_POINT_FLAGS = {"reassoc", "nsz", "contract"}
"""Fast-math flags of the point loops: reassociated sums (vectorised), no NaNs reach them."""


@intrinsic
def _bits_to_f32(typingctx: Any, bits: Any) -> Any:
    """Reinterpret an int32 as a float32 (``2^n`` from its exponent bits)."""
    sig = types.float32(types.int32)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.bitcast(args[0], ir.FloatType())

    return sig, codegen


@numba.njit(cache=True, inline="always", fastmath=_POINT_FLAGS, error_model="numpy")
def _exp32(x: Any) -> Any:
    """``exp(x)`` in float32 for x clamped to [-87, 88] (vectorisable)."""
    x = min(max(x, _EXP_LO), _EXP_HI)
    n = np.floor(x * _LOG2E + _F(0.5))
    r = (x - n * _LN2_HI) - n * _LN2_LO
    p = _ONE + r * (_ONE + r * (_C2 + r * (_C3 + r * (_C4 + r * (_C5 + r * (_C6 + r * _C7))))))
    return p * _bits_to_f32((np.int32(n) + np.int32(127)) << np.int32(23))  # type: ignore[call-arg]


@numba.njit(cache=True, inline="always", fastmath=_POINT_FLAGS, error_model="numpy")
def _softplus32(q: Any) -> Any:
    """``max(q, 0) + log1p(exp(-|q|))`` in float32; ``log1p(u) = 2 atanh(u / (2 + u))``."""
    u = _exp32(-abs(q))
    w = u / (_TWO + u)
    w2 = w * w
    s = _ONE + w2 * (_A3 + w2 * (_A5 + w2 * (_A7 + w2 * (_A9 + w2 * (_A11 + w2 * _A13)))))
    return max(q, _ZERO) + _TWO * w * s


@numba.njit(cache=True, fastmath=_POINT_FLAGS, error_model="numpy")
def _shell_sum(coef: Any, g: int, sfeat: Any, swf: Any) -> Any:
    """``sum_i w_i prod_g (1 + tanh z_g(i))`` over the J_shell points (float32)."""
    c0, c1, c2, c3, c4 = _F(coef[0]), _F(coef[1]), _F(coef[2]), _F(coef[3]), _F(coef[4])
    c5, c6, c7, c8, c9 = _F(coef[5]), _F(coef[6]), _F(coef[7]), _F(coef[8]), _F(coef[9])
    acc = _ZERO
    if g == 2:
        e0, e1, e2, e3, e4 = _F(coef[10]), _F(coef[11]), _F(coef[12]), _F(coef[13]), _F(coef[14])
        e5, e6, e7, e8, e9 = _F(coef[15]), _F(coef[16]), _F(coef[17]), _F(coef[18]), _F(coef[19])
        for i in range(sfeat.shape[1]):
            f0, f1, f2, f3, f4 = sfeat[0, i], sfeat[1, i], sfeat[2, i], sfeat[3, i], sfeat[4, i]
            f5, f6, f7, f8, f9 = sfeat[5, i], sfeat[6, i], sfeat[7, i], sfeat[8, i], sfeat[9, i]
            z1 = c0 * f0 + c1 * f1 + c2 * f2 + c3 * f3 + c4 * f4
            z1 += c5 * f5 + c6 * f6 + c7 * f7 + c8 * f8 + c9 * f9
            z2 = e0 * f0 + e1 * f1 + e2 * f2 + e3 * f3 + e4 * f4
            z2 += e5 * f5 + e6 * f6 + e7 * f7 + e8 * f8 + e9 * f9
            den = (_ONE + _exp32(-_TWO * z1)) * (_ONE + _exp32(-_TWO * z2))
            acc += _F(4.0) * swf[i] / den
    else:
        for i in range(sfeat.shape[1]):
            f0, f1, f2, f3, f4 = sfeat[0, i], sfeat[1, i], sfeat[2, i], sfeat[3, i], sfeat[4, i]
            f5, f6, f7, f8, f9 = sfeat[5, i], sfeat[6, i], sfeat[7, i], sfeat[8, i], sfeat[9, i]
            z1 = c0 * f0 + c1 * f1 + c2 * f2 + c3 * f3 + c4 * f4
            z1 += c5 * f5 + c6 * f6 + c7 * f7 + c8 * f8 + c9 * f9
            acc += _TWO * swf[i] / (_ONE + _exp32(-_TWO * z1))
    return acc


@numba.njit(cache=True, fastmath=_POINT_FLAGS, error_model="numpy")
def _chassis_sum(d: Any, cfeat: Any, cwf: Any, rho_clip: Any, beta_r: Any) -> Any:
    """``sum_i w_i softplus(beta (r_b + delta - rho_i))`` over the J_chassis points (float32)."""
    d0, d1, d2, d3 = _F(d[0]), _F(d[1]), _F(d[2]), _F(d[3])
    acc = _ZERO
    for i in range(cfeat.shape[1]):
        q = d0 * cfeat[0, i] + d1 * cfeat[1, i] + d2 * cfeat[2, i] + d3 * cfeat[3, i]
        q = beta_r - math.sqrt(min(max(q, _ZERO), rho_clip))
        acc += cwf[i] * _softplus32(q)
    return acc


@numba.njit(cache=True, fastmath={"nnan", "ninf", "nsz", "reassoc"}, error_model="numpy")
def _chassis_min(d: Any, cfeat: Any) -> Any:
    """``min_i (beta rho_i)^2`` over the J_chassis points (float32; the disc's hard check)."""
    d0, d1, d2, d3 = _F(d[0]), _F(d[1]), _F(d[2]), _F(d[3])
    qmin = _F(np.inf)
    for i in range(cfeat.shape[1]):
        qmin = min(qmin, d0 * cfeat[0, i] + d1 * cfeat[1, i] + d2 * cfeat[2, i] + d3 * cfeat[3, i])
    return qmin


@numba.njit(cache=True, inline="always", error_model="numpy")
def _pose_cost(
    bx: float,
    by: float,
    c: float,
    s: float,
    kp: Any,
    infeasible: float,
    bound: float,
    prod: Any,
    coef: Any,
) -> Any:
    """J of one pose (chassis origin ``(bx, by)`` about the target, heading ``(c, s)``).

    Returns J, or, once a partial sum of its non-negative terms reaches ``bound``, that partial
    sum (a lower bound of J that is >= ``bound``): with round-to-nearest, adding a
    non-negative number never lowers a sum, so ``J >= bound`` whenever the partial sum is, and a
    caller that only asks whether J is below ``bound`` gets the same answer either way. J itself
    is summed in the same order whatever ``bound`` is (``inf``: always J).
    """
    (_, _, nz_k, nz_m, nz_v, _, ints, reach_w, w, sfeat, swf, cfeat, cwf, consts, box, cxy) = kp
    g, kc, kr, ka = ints[0], ints[1], ints[2], ints[3]
    w_a, w_s, w_c = w[0], w[1], w[2]
    rho_clip, beta_r, beta_rb2 = consts[0], consts[1], consts[2]
    t6 = (1.0, c, s, c * c, c * s, s * s)
    q6 = (1.0, bx, by, bx * bx, bx * by, by * by)
    for a in range(6):
        for b in range(6):
            prod[6 * a + b] = t6[a] * q6[b]
    coef[:] = 0.0
    for j in range(nz_v.shape[0]):  # the nonzeros of the (K, 36) map, row by row
        coef[nz_k[j]] += nz_v[j] * prod[nz_m[j]]
    total = 0.0
    bad = False
    for j in range(g):
        z = coef[kr + j]
        bad = bad or z > 0.0  # d_out(t) > 1 or d_in(t) < 1
        if z < 0.0:
            total += reach_w[j] * math.log1p(math.exp(z))
        else:
            total += reach_w[j] * (z + math.log1p(math.exp(-z)))
    if ka >= 0:
        total += coef[ka]
    else:  # face the target
        norm = math.sqrt(bx * bx + by * by)
        dot = -(c * bx + s * by) / norm if norm > 1e-12 else 1.0
        total += w_a * (1.0 - dot)
    penalty = infeasible > 0.0
    if penalty and bad:
        low = total + infeasible
        if low >= bound:
            return low
    elif total >= bound:
        return total
    has_c = (w_c != 0.0 or penalty) and cfeat.shape[1] > 0
    chassis = 0.0
    if has_c and w_c != 0.0:
        # J_chassis first: with w_c = 30 it is the term that most often settles the bound.
        chassis = _chassis_sum(coef[kc : kc + 4], cfeat, cwf, rho_clip, beta_r)
        low = total + chassis
        if penalty and bad:
            low += infeasible
        if low >= bound:
            return low
    if has_c and penalty:
        if box.shape[0] == 0:
            bad = bad or _chassis_min(coef[kc : kc + 4], cfeat) < beta_rb2
        elif not bad:
            tx, ty = -(c * bx + s * by), s * bx - c * by
            for i in range(cxy.shape[1]):
                u = c * cxy[0, i] + s * cxy[1, i] + tx
                v = -s * cxy[0, i] + c * cxy[1, i] + ty
                if box[0] < u < box[1] and box[2] < v < box[3]:
                    bad = True
                    break
        if bad:
            low = total + chassis + infeasible
            if low >= bound:
                return low
    # J in the order of the numpy kernel: (align + reach) + shell + chassis + penalty.
    if w_s != 0.0 and sfeat.shape[1]:
        total += _shell_sum(coef, g, sfeat, swf)
    if has_c and w_c != 0.0:
        total += chassis
    if penalty and bad:
        total += infeasible
    return total


@numba.njit(cache=True, inline="always", error_model="numpy")
def _pose_cost_at(
    X: Any, p: int, polar: bool, kp: Any, infeasible: float, bound: float, prod: Any, coef: Any
) -> Any:
    """:func:`_pose_cost` of row ``p`` of ``X`` (polar ``(r, phi, psi)`` or world rows)."""
    if polar:
        r, phi = X[p, 0], X[p, 1]
        bx = math.cos(phi) * r
        by = math.sin(phi) * r
        head = phi + X[p, 2]
        c, s = -math.cos(head), -math.sin(head)
    else:
        c, s = math.cos(X[p, 2]), math.sin(X[p, 2])
        bx, by = X[p, 0] - kp[0], X[p, 1] - kp[1]
    return _pose_cost(bx, by, c, s, kp, infeasible, bound, prod, coef)


@numba.njit(cache=True, error_model="numpy")
def fused_cost(X: Any, polar: bool, kp: Any, infeasible: float, out: Any) -> None:
    """J of the poses ``X (P, 3)`` into ``out (P,)`` (see the module docstring).

    ``kp`` is :func:`anchor.alignment.backend.kernel_params` of an objective; ``polar`` rows are
    ``(r, phi, psi)`` about the target, others world poses.
    """
    prod = np.empty(36)
    coef = np.empty(kp[5])
    for p in range(X.shape[0]):
        out[p] = _pose_cost_at(X, p, polar, kp, infeasible, np.inf, prod, coef)


@numba.njit(cache=True, error_model="numpy")
def bounded_cost(X: Any, polar: bool, kp: Any, infeasible: float, bound: Any, out: Any) -> None:
    """:func:`fused_cost` where only ``J < bound[p]`` matters.

    Row p gets J when it is below ``bound[p]``, else a value >= ``bound[p]`` (:func:`_pose_cost`).
    """
    prod = np.empty(36)
    coef = np.empty(kp[5])
    for p in range(X.shape[0]):
        out[p] = _pose_cost_at(X, p, polar, kp, infeasible, bound[p], prod, coef)


@numba.njit(cache=True, error_model="numpy")
def swarm(
    kp: Any,
    polar: bool,
    infeasible: float,
    x0: Any,
    v0: Any,
    draws: Any,
    lo: Any,
    hi: Any,
    periodic: Any,
    inertia: Any,
    velocity_clamp: float,
    patience: int,
    tolerance: float,
) -> tuple[Any, float, Any, Any, int, Any, int, float]:
    """:meth:`ParticleSwarm.minimize`'s loop on :func:`fused_cost` (see the module docstring).

    ``x0 (P, d)`` are the starts (already inside the box), ``v0 (P, d)`` the start velocities,
    ``draws (iterations, 2, P, d)`` the pre-scaled uniform draws. Returns (gbest_x, gbest_c,
    pbest_x, pbest_c, iterations, history, stop (0: max iterations, 1: stagnation),
    initial best cost).
    """
    p, d = x0.shape
    iterations = draws.shape[0]
    span = hi - lo
    vmax = velocity_clamp * span
    x = x0.copy()
    v = v0.copy()
    cost = np.empty(p)
    fused_cost(x, polar, kp, infeasible, cost)
    for i in range(p):
        if np.isnan(cost[i]):
            cost[i] = np.inf
    pbest_x = x.copy()
    pbest_c = cost.copy()
    g = int(np.argmin(pbest_c))
    gbest_x = pbest_x[g].copy()
    gbest_c = pbest_c[g]
    initial = gbest_c
    history = np.empty(iterations + 1)
    history[0] = gbest_c
    stop = 0
    stale = 0
    it = 0
    for it in range(1, iterations + 1):
        frac = (it - 1) / max(iterations - 1, 1)
        w = inertia[0] + (inertia[1] - inertia[0]) * frac
        for i in range(p):
            for k in range(d):
                d1 = pbest_x[i, k] - x[i, k]
                d2 = gbest_x[k] - x[i, k]
                if periodic[k]:
                    period = span[k]
                    inv = 1.0 / period
                    d1 -= np.rint(d1 * inv) * period
                    d2 -= np.rint(d2 * inv) * period
                vk = v[i, k] * w
                vk += draws[it - 1, 0, i, k] * d1
                vk += draws[it - 1, 1, i, k] * d2
                vk = min(vk, vmax[k])
                vk = max(vk, -vmax[k])
                xk = x[i, k] + vk
                if periodic[k]:
                    period = span[k]
                    inv = 1.0 / period
                    xk -= np.floor((xk - lo[k]) * inv) * period
                else:
                    if xk < lo[k] or xk > hi[k]:
                        vk = 0.0
                    xk = min(max(xk, lo[k]), hi[k])
                v[i, k] = vk
                x[i, k] = xk
        # only J < pbest decides anything: the sums stop once a partial sum reaches pbest
        bounded_cost(x, polar, kp, infeasible, pbest_c, cost)
        for i in range(p):
            if np.isnan(cost[i]):
                cost[i] = np.inf
            if cost[i] < pbest_c[i]:
                pbest_c[i] = cost[i]
                pbest_x[i] = x[i]
        g = int(np.argmin(pbest_c))
        previous = gbest_c
        if pbest_c[g] < gbest_c:
            gbest_c = pbest_c[g]
            gbest_x = pbest_x[g].copy()
        history[it] = gbest_c
        if previous - gbest_c > tolerance * max(abs(previous), 1e-12):
            stale = 0
        else:
            stale += 1
            if stale >= patience:
                stop = 1
                break
    return gbest_x, gbest_c, pbest_x, pbest_c, it, history[: it + 1], stop, initial


@numba.njit(cache=True, error_model="numpy")
def polish(
    kp: Any,
    infeasible: float,
    x0: Any,
    cost0: float,
    lo: Any,
    hi: Any,
    rounds: int,
    step: Any,
    stencil: Any,
) -> tuple[Any, float]:
    """:func:`anchor.alignment.refine._polish` on :func:`fused_cost` (world poses)."""
    x = x0.copy()
    c = cost0
    h = step.copy()
    n = stencil.shape[0]
    X = np.empty((n, 3))
    costs = np.empty(n)
    prod = np.empty(36)
    coef = np.empty(kp[5])
    for _ in range(rounds):
        for i in range(n):
            for k in range(3):
                X[i, k] = min(max(x[k] + stencil[i, k] * h[k], lo[k]), hi[k])
        # Only a neighbour cheaper than the current pose and the round's earlier ones can be
        # the (first) argmin that moves the search: the others' sums stop at that bound.
        low = c
        for i in range(n):
            costs[i] = _pose_cost_at(X, i, False, kp, infeasible, low, prod, coef)
            low = min(low, costs[i])
        j = int(np.argmin(costs))
        if costs[j] < c:
            x = X[j].copy()
            c = costs[j]
        else:
            h *= 0.5
    return x, c


@numba.njit(cache=True, error_model="numpy")
def split_cloud(
    cloud: Any,
    target: Any,
    own: Any,
    has_own: bool,
    near_limit: float,
    tol2: float,
    radius2: float,
    ground: float,
    chassis_height: float,
    floor_max_z: float,
    support_r2: float,
    support_depth: float,
    max_pairs: int,
) -> tuple[Any, Any, Any]:
    """:func:`anchor.alignment.points.prepare_cloud`'s split in one pass (same arithmetic).

    ``own`` are the target's points relative to the target. Returns the J_shell points, the
    J_chassis points (both relative to the target) and the counts ``[floor, target, obstacles,
    support]``; counts ``[-1, ...]`` when the brute-force target test would exceed ``max_pairs``
    (the numpy path's k-d tree case).
    """
    n = cloud.shape[0]
    local = np.empty((n, 3))
    m = 0
    for i in range(n):
        if cloud[i, 2] >= ground:
            local[m, 0] = cloud[i, 0] - target[0]
            local[m, 1] = cloud[i, 1] - target[1]
            local[m, 2] = cloud[i, 2] - target[2]
            m += 1
    counts = np.zeros(4, dtype=np.int64)
    hd2 = np.empty(m)
    for i in range(m):
        hd2[i] = local[i, 0] * local[i, 0] + local[i, 1] * local[i, 1]
    is_target = np.zeros(m, dtype=np.bool_)
    if has_own:
        if own.shape[0] > 0 and m > 0:
            near = np.empty(m, dtype=np.int64)
            nn = 0
            for i in range(m):
                if hd2[i] + local[i, 2] * local[i, 2] <= near_limit:
                    near[nn] = i
                    nn += 1
            if nn * own.shape[0] > max_pairs:
                counts[0] = -1
                return np.zeros((0, 3)), np.zeros((0, 3)), counts
            for j in range(nn):
                i = near[j]
                for q in range(own.shape[0]):  # is any target point within tol? (stop at one)
                    dx = local[i, 0] - own[q, 0]
                    dy = local[i, 1] - own[q, 1]
                    dz = local[i, 2] - own[q, 2]
                    if dx * dx + dy * dy + dz * dz < tol2:
                        is_target[i] = True
                        break
    else:
        for i in range(m):
            is_target[i] = hd2[i] + local[i, 2] * local[i, 2] <= radius2
    n_target = 0
    lowest = np.inf
    for i in range(m):
        if is_target[i]:
            n_target += 1
            lowest = min(lowest, local[i, 2])
    on_floor = n_target > 0 and lowest + target[2] <= floor_max_z
    chassis = np.empty((m, 3))
    shell = np.empty((m, 3))
    nc = 0
    ns = 0
    n_support = 0
    for i in range(m):
        if local[i, 2] + target[2] <= chassis_height and (on_floor or not is_target[i]):
            chassis[nc] = local[i]
            nc += 1
        if is_target[i]:
            continue
        lz = local[i, 2]
        if hd2[i] <= support_r2 and lz <= 0.0 and lz >= -support_depth:
            n_support += 1
        else:
            shell[ns] = local[i]
            ns += 1
    counts[0] = n - m
    counts[1] = n_target
    counts[2] = m - n_target
    counts[3] = n_support
    return shell[:ns].copy(), chassis[:nc].copy(), counts


@numba.njit(cache=True, error_model="numpy")
def crop_features(shell_local: Any, chassis_local: Any, consts: Any) -> Any:
    """Crop masks, kept points and their float64 features of the J_shell / J_chassis sets.

    ``consts`` is :func:`anchor.alignment.points._crop_constants`. Returns ``(keep_s, keep_c,
    shell (Ns, 3), chassis (Nc, 3), shell features (10, Ns), chassis features (4, Nc))``.
    """
    cx, cy, pad, lam, dz_off, shell_limit, chassis_limit2 = consts
    n_s, n_c = shell_local.shape[0], chassis_local.shape[0]
    keep_s = np.empty(n_s, dtype=np.bool_)
    ns = 0
    for i in range(n_s):
        dx, dy = shell_local[i, 0] - cx, shell_local[i, 1] - cy
        rho = math.sqrt(dx * dx + dy * dy)
        rho -= pad
        rho = max(rho, 0.0)
        dz = shell_local[i, 2] + dz_off
        keep_s[i] = lam * (rho * rho + dz * dz) < shell_limit
        ns += keep_s[i]
    keep_c = np.empty(n_c, dtype=np.bool_)
    nc = 0
    for i in range(n_c):
        dx, dy = chassis_local[i, 0] - cx, chassis_local[i, 1] - cy
        keep_c[i] = dx * dx + dy * dy < chassis_limit2
        nc += keep_c[i]
    shell = np.empty((ns, 3))
    sfeat = np.empty((10, ns))
    j = 0
    for i in range(n_s):
        if keep_s[i]:
            x, y, z = shell_local[i, 0], shell_local[i, 1], shell_local[i, 2]
            shell[j, 0], shell[j, 1], shell[j, 2] = x, y, z
            sfeat[0, j], sfeat[1, j], sfeat[2, j] = x * x, y * y, z * z
            sfeat[3, j], sfeat[4, j], sfeat[5, j] = x * y, x * z, y * z
            sfeat[6, j], sfeat[7, j], sfeat[8, j], sfeat[9, j] = x, y, z, 1.0
            j += 1
    chassis = np.empty((nc, 3))
    cfeat = np.empty((4, nc))
    j = 0
    for i in range(n_c):
        if keep_c[i]:
            x, y = chassis_local[i, 0], chassis_local[i, 1]
            chassis[j, 0], chassis[j, 1], chassis[j, 2] = x, y, chassis_local[i, 2]
            cfeat[0, j] = x * x + y * y
            cfeat[1, j], cfeat[2, j], cfeat[3, j] = x, y, 1.0
            j += 1
    return keep_s, keep_c, shell, chassis, sfeat, cfeat


@numba.njit(cache=True, error_model="numpy")
def weighted_voxels(
    points: Any, weights: Any, voxel_m: float, planar: bool, max_keys: int
) -> tuple[Any, Any, bool]:
    """:func:`anchor.alignment.points._weighted_voxels` when it sums by key directly.

    The same voxel keys and ``np.bincount`` sums (point by point, in input order), so the same
    centroids and weights bit for bit. Returns ``(centroids, weights, True)``, or ``False``
    third when the voxel keys would exceed ``max_keys`` or ``4 N + 4096`` (the numpy function's
    sorting cases: the caller runs it).
    """
    n = points.shape[0]
    rows = 2 if planar else 3
    inv = 1.0 / voxel_m
    lo = np.empty(3)
    for a in range(rows):
        m = np.inf
        for i in range(n):
            m = min(m, points[i, a] * inv)
        lo[a] = np.floor(m)
    idx = np.empty((3, n), dtype=np.int64)
    dims = np.ones(3, dtype=np.int64)
    for a in range(rows):
        for i in range(n):
            v = np.int64(points[i, a] * inv - lo[a])  # >= 0: truncation is floor
            idx[a, i] = v
            if v >= dims[a]:
                dims[a] = v + 1
    size = float(dims[0]) * float(dims[1]) * (1.0 if planar else float(dims[2]))
    if n == 0 or size > max_keys or size > 4 * n + 4096:
        return np.zeros((0, 3)), np.zeros(0), False
    n_keys = dims[0] * dims[1] * (1 if planar else dims[2])
    keys = np.empty(n, dtype=np.int64)
    for i in range(n):
        k = idx[0, i] * dims[1] + idx[1, i]
        if not planar:
            k = k * dims[2] + idx[2, i]
        keys[i] = k
    w_all = np.zeros(n_keys)
    sums = np.zeros((rows, n_keys))
    for i in range(n):
        w_all[keys[i]] += weights[i]
    for a in range(rows):
        for i in range(n):
            sums[a, keys[i]] += points[i, a] * weights[i]
    n_occ = 0
    for k in range(n_keys):
        if w_all[k] != 0.0:
            n_occ += 1
    out = np.zeros((n_occ, 3))
    w = np.empty(n_occ)
    j = 0
    for k in range(n_keys):
        if w_all[k] != 0.0:
            w[j] = w_all[k]
            for a in range(rows):
                out[j, a] = sums[a, k] / w_all[k]
            j += 1
    return out, w, True


@numba.njit(cache=True, inline="always")
def _np_mod(a: float, b: float) -> float:
    """``np.mod(a, b)`` for floats (numpy's remainder: the sign of ``b``)."""
    m = float(np.fmod(a, b))
    if m != 0.0:
        if (b < 0.0) != (m < 0.0):
            m += b
    else:
        m = math.copysign(0.0, b)
    return m


@numba.njit(cache=True, error_model="numpy")
def _wrap_clip(x0: Any, lo: Any, hi: Any, periodic: Any) -> None:
    """Starts into the box: periodic dimensions wrapped, the others clipped (in place)."""
    for k in range(lo.size):
        for i in range(x0.shape[0]):
            if periodic[k]:
                x0[i, k] = lo[k] + _np_mod(x0[i, k] - lo[k], hi[k] - lo[k])
            else:
                x0[i, k] = min(max(x0[i, k], lo[k]), hi[k])


@numba.njit(cache=True, error_model="numpy")
def _fine_params(kp: Any, keep_s: Any, keep_c: Any, shell_far: Any, chassis_far: Any) -> Any:
    """:func:`anchor.alignment.backend.kernel_params` of ``kp``'s objective cropped to the masks.

    The kept columns of the unpadded features and weights, in order, padded like ``_padded``.
    """
    sfeat, swf, cfeat, cwf, cxy = kp[9], kp[10], kp[11], kp[12], kp[15]
    lanes = 16
    ns = 0
    for i in range(keep_s.size):
        ns += keep_s[i]
    nc = 0
    for i in range(keep_c.size):
        nc += keep_c[i]
    size_s = -(-ns // lanes) * lanes
    size_c = -(-nc // lanes) * lanes
    sf = np.empty((sfeat.shape[0], size_s), dtype=np.float32)
    sw = np.zeros(size_s, dtype=np.float32)
    cf = np.empty((cfeat.shape[0], size_c), dtype=np.float32)
    cw = np.zeros(size_c, dtype=np.float32)
    cx = np.empty((2, nc if cxy.shape[1] else 0))
    j = 0
    for i in range(keep_s.size):
        if keep_s[i]:
            sf[:, j] = sfeat[:, i]
            sw[j] = swf[i]
            j += 1
    for j in range(ns, size_s):
        sf[:, j] = shell_far
    j = 0
    for i in range(keep_c.size):
        if keep_c[i]:
            cf[:, j] = cfeat[:, i]
            cw[j] = cwf[i]
            if cxy.shape[1]:
                cx[:, j] = cxy[:, i]
            j += 1
    for j in range(nc, size_c):
        cf[:, j] = chassis_far
    return (
        kp[0], kp[1], kp[2], kp[3], kp[4], kp[5], kp[6], kp[7], kp[8],
        sf, sw, cf, cw, kp[13], kp[14], cx,
    )  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def _lattice_cost(lattice: Any, kp: Any, k: int) -> Any:
    """J of the polar ``lattice (K, 3)`` where it can be among the ``k`` lowest (stable order).

    A pose gets J, or a lower bound of it that is >= the k-th lowest J of the poses before it
    (:func:`_pose_cost`): such a pose is not among the first ``k`` of a stable sort by J (k
    earlier poses cost no more), and with its bound it is not either.
    """
    n = lattice.shape[0]
    out = np.empty(n)
    best = np.full(max(k, 1), np.inf)  # the k lowest J so far, ascending
    prod = np.empty(36)
    coef = np.empty(kp[5])
    for p in range(n):
        kth = best[k - 1] if k > 0 else np.inf
        c = _pose_cost_at(lattice, p, True, kp, 0.0, kth, prod, coef)
        out[p] = c
        if k > 0 and c < kth:
            j = k - 1
            while j > 0 and best[j - 1] > c:
                best[j] = best[j - 1]
                j -= 1
            best[j] = c
    return out


@numba.njit(cache=True, error_model="numpy")
def stages(
    kp_coarse: Any,
    kp_full: Any,
    s1: Any,
    s2: Any,
    params: Any,
    crop: Any,
    shell_local: Any,
    chassis_local: Any,
    far: Any,
) -> Any:
    """Stage 1 (with its lattice), the re-ranking, stage 2 and the polish in one call.

    The steps of :meth:`anchor.alignment.refine.BasePoseRefiner.refine` between the stage-1
    start and the float64 scoring, on the same random draws:

    * ``s1 = (x0, v0, draws, lo, hi, periodic, lattice, k_lattice, target_xy, rerank, patience)``:
      stage 1's starts (``ParticleSwarm._start`` of the stage-1 init), its lattice ``(K, 3)``
      (its ``k_lattice`` best on the merged cloud replace the last starts) and the number of
      personal bests re-ranked on the full-resolution objective ``kp_full``;
    * ``s2 = (u0, uv, draws, window, n_init, patience)``: stage 2's uniform draws for the
      starts and velocities (scaled to the window about the re-ranked best here), its iteration
      draws, the window half-widths and how many re-ranked candidates seed it;
    * ``params = (inertia, velocity_clamp, tolerance, infeasible, rounds, step, stencil)``: the
      swarms' schedule, the stage-2 infeasibility penalty and the compass polish;
    * ``crop = (lam, c_xy, dz, shell_limit, reach_c, radius, ox, oy)``: the constants of
      :func:`anchor.alignment.points._crop_masks` for the stage-2 window (``ox, oy``: the
      objective's origin), ``shell_local``/``chassis_local`` the full objective's points and
      ``far`` the padding columns of :func:`anchor.alignment.backend.kernel_params`.

    Returns the stage-1 swarm's outputs, the re-ranked poses and costs, the stage-2 swarm's
    outputs, the polished pose and cost, and the crop masks.
    """
    x0, v0, draws1, lo1, hi1, periodic1, lattice, k_lat, txy, rerank, patience1 = s1
    u0, uv, draws2, win, n_init, patience2 = s2
    inertia, vclamp, tol, infeasible, rounds, step, stencil = params
    lam, c_xy, dz_off, shell_limit, reach_c, rad, ox, oy = crop
    shell_far, chassis_far = far
    p1 = x0.shape[0]
    x0 = x0.copy()
    if k_lat > 0:
        lat_cost = _lattice_cost(lattice, kp_coarse, k_lat)
        best_lat = np.argsort(lat_cost, kind="mergesort")[:k_lat]
        for j in range(k_lat):
            x0[p1 - k_lat + j] = lattice[best_lat[j]]
    _wrap_clip(x0, lo1, hi1, periodic1)
    res1 = swarm(
        kp_coarse, True, 0.0, x0, v0, draws1, lo1, hi1, periodic1, inertia, vclamp,
        patience1, tol,
    )  # fmt: skip
    px1, pc1 = res1[2], res1[3]
    # ---- re-ranking: the lowest-cost stage-1 personal bests on the full-resolution objective
    order1 = np.argsort(pc1, kind="mergesort")
    n_top = min(max(rerank, 1), p1)
    top = np.empty((n_top, 3))
    two_pi = 2.0 * math.pi
    for j in range(n_top):
        r, phi, psi = px1[order1[j], 0], px1[order1[j], 1], px1[order1[j], 2]
        top[j, 0] = math.cos(phi) * r + txy[0]
        top[j, 1] = math.sin(phi) * r + txy[1]
        top[j, 2] = _np_mod(phi + psi, two_pi) - math.pi
    top_cost = np.empty(n_top)
    fused_cost(top, False, kp_full, infeasible, top_cost)
    centre = top[int(np.argmin(top_cost))].copy()
    # ---- stage 2: the window about the re-ranked best, on the full cloud cropped to it
    near = top.copy()
    for j in range(n_top):
        near[j, 2] = centre[2] + _np_mod(near[j, 2] - centre[2] + math.pi, two_pi)
        near[j, 2] -= math.pi
    inside = np.zeros(n_top, dtype=np.bool_)
    for j in range(n_top):
        ok = True
        for k in range(3):
            ok = ok and abs(near[j, k] - centre[k]) <= win[k]
        inside[j] = ok
    idx = np.flatnonzero(inside)
    idx = idx[np.argsort(top_cost[idx], kind="mergesort")]
    lo2 = centre - win
    hi2 = centre + win
    span2 = hi2 - lo2
    p2 = u0.shape[0]
    x2 = np.empty((p2, 3))
    v2 = np.empty((p2, 3))
    for i in range(p2):
        for k in range(3):
            x2[i, k] = lo2[k] + u0[i, k] * span2[k]
            v2[i, k] = (uv[i, k] * 2.0 - 1.0) * span2[k] * (0.5 * vclamp)
    for j in range(min(idx.size, n_init)):
        x2[j] = near[idx[j]]
    periodic2 = np.zeros(3, dtype=np.bool_)
    _wrap_clip(x2, lo2, hi2, periodic2)
    cx, cy = centre[0] - ox, centre[1] - oy
    keep_s = np.empty(shell_local.shape[0], dtype=np.bool_)
    for i in range(keep_s.size):
        dx, dy = shell_local[i, 0] - cx, shell_local[i, 1] - cy
        rho = math.sqrt(dx * dx + dy * dy)
        rho -= rad + c_xy
        rho = max(rho, 0.0)
        dz = shell_local[i, 2] + dz_off
        keep_s[i] = lam * (rho * rho + dz * dz) < shell_limit
    keep_c = np.empty(chassis_local.shape[0], dtype=np.bool_)
    for i in range(keep_c.size):
        dx, dy = chassis_local[i, 0] - cx, chassis_local[i, 1] - cy
        keep_c[i] = dx * dx + dy * dy < (reach_c + rad) ** 2
    kp_fine = _fine_params(kp_full, keep_s, keep_c, shell_far, chassis_far)
    res2 = swarm(
        kp_fine, False, infeasible, x2, v2, draws2, lo2, hi2, periodic2, inertia, vclamp,
        patience2, tol,
    )  # fmt: skip
    xp, cp = polish(kp_fine, infeasible, res2[0], res2[1], lo2, hi2, rounds, step, stencil)
    return res1, top, top_cost, centre, res2, xp, cp, keep_s, keep_c
