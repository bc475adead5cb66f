"""A generic, vectorised particle swarm optimiser (Kennedy and Eberhart; paper ref. [31]).

The whole swarm is evaluated in one batched call ``f(X (P, d)) -> (P,)``, so the cost can be one
numpy expression over particles x points. Features: linearly decreasing inertia, cognitive and
social terms, velocity clamping, box bounds (clipping with the outward velocity zeroed), periodic
dimensions (e.g. a heading theta) wrapped into their range with shortest-way differences, a
stagnation stop, and bit-for-bit determinism per seed. The returned cost is never worse than the
best initial particle: the global best only changes on a strict improvement.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anchor.errors import AnchorValueError
from anchor.geometry import FloatArray

__all__ = ["PSOResult", "ParticleSwarm", "StopReason", "minimize_pso"]

BatchedCost = Callable[[FloatArray], ArrayLike]
"""A cost over a swarm: ``(P, d)`` positions -> ``(P,)`` costs (NaN is treated as +inf)."""


class StopReason(enum.Enum):
    """Why a swarm stopped."""

    MAX_ITERATIONS = "max_iterations"
    """The iteration budget was used up."""
    STAGNATION = "stagnation"
    """The global best did not improve by more than the tolerance for ``patience`` iterations."""


@dataclass(frozen=True, slots=True, eq=False)
class PSOResult:
    """Outcome of one swarm run."""

    x: FloatArray
    """Best position found ``(d,)`` (periodic dimensions wrapped into their range)."""
    cost: float
    """Cost at :attr:`x`; never above the best initial particle's cost."""
    evaluations: int
    """Particle evaluations spent (particles x batched calls)."""
    iterations: int
    """Velocity updates performed (0 means only the initial swarm was evaluated)."""
    history: FloatArray
    """Global-best cost after the initial swarm and after each iteration ``(iterations + 1,)``."""
    stop_reason: StopReason
    """Why the run stopped."""
    initial_best_cost: float
    """Best cost among the initial particles."""
    personal_best_x: FloatArray
    """Each particle's best position ``(P, d)``, e.g. to seed a refinement stage."""
    personal_best_cost: FloatArray
    """Each particle's best cost ``(P,)``."""


def _as_bounds(lower: ArrayLike, upper: ArrayLike) -> tuple[FloatArray, FloatArray]:
    lo = np.asarray(lower, dtype=np.float64).reshape(-1)
    hi = np.asarray(upper, dtype=np.float64).reshape(-1)
    if lo.shape != hi.shape or lo.size == 0:
        raise AnchorValueError(
            f"lower and upper bounds must be non-empty with equal shapes, got {lo.shape}, {hi.shape}"
        )
    bounds = list(zip(lo.tolist(), hi.tolist(), strict=True))
    if not all(math.isfinite(a) and math.isfinite(b) and a < b for a, b in bounds):
        raise AnchorValueError(
            f"bounds must be finite with lower < upper in every dimension, got {lo} and {hi}"
        )
    return lo, hi


def _runs(periodic: NDArray[np.bool_]) -> list[tuple[int, int, bool]]:
    """Maximal runs ``(start, stop, is_periodic)`` of equal entries of ``periodic``."""
    runs: list[tuple[int, int, bool]] = []
    start = 0
    for k in range(1, periodic.size + 1):
        if k == periodic.size or periodic[k] != periodic[start]:
            runs.append((start, k, bool(periodic[start])))
            start = k
    return runs


def _project_rows(x: FloatArray, lo: FloatArray, hi: FloatArray, wraps: bool) -> None:
    """Rows of a transposed swarm into the box in place: periodic ones wrapped, others clipped."""
    if wraps:
        x[...] = lo + np.mod(x - lo, hi - lo)
    else:
        np.maximum(x, lo, out=x)
        np.minimum(x, hi, out=x)


class _Start(NamedTuple):
    """One run's validated bounds, periodic mask, starts and random draws.

    Shared with the compiled swarm of :mod:`anchor.alignment.backend`, so both use the same draws.
    """

    lo: FloatArray
    hi: FloatArray
    periodic: NDArray[np.bool_]
    x0: FloatArray
    """Starts ``(P, d)`` before projection into the box."""
    v0: FloatArray
    """Start velocities ``(P, d)``."""
    draws: FloatArray
    """``(iterations, 2, P, d)`` uniform draws times (c1, c2)."""


@dataclass(frozen=True, slots=True)
class ParticleSwarm:
    """Particle swarm settings; :meth:`minimize` runs one optimisation.

    The update is ``v <- w v + c1 r1 (pbest - x) + c2 r2 (gbest - x)``, ``|v| <= vmax``, with the
    inertia ``w`` decreasing linearly from :attr:`inertia_start` to :attr:`inertia_end`.
    """

    particles: int = 32
    """Swarm size P (>= 2)."""
    iterations: int = 50
    """Maximum number of velocity updates (>= 0)."""
    inertia_start: float = 0.9
    """Inertia weight at the first iteration."""
    inertia_end: float = 0.4
    """Inertia weight at the last iteration."""
    cognitive: float = 1.5
    """Attraction c1 to each particle's own best."""
    social: float = 1.5
    """Attraction c2 to the swarm's best."""
    velocity_clamp: float = 0.25
    """Maximum speed per iteration as a fraction of each dimension's range."""
    patience: int = 10
    """Stop after this many iterations without a relative improvement above :attr:`tolerance`."""
    tolerance: float = 1e-6
    """Relative improvement of the global best that resets the stagnation counter."""

    def __post_init__(self) -> None:
        if not (isinstance(self.particles, int) and self.particles >= 2):
            raise AnchorValueError(f"particles must be an integer >= 2, got {self.particles!r}")
        if not (isinstance(self.iterations, int) and self.iterations >= 0):
            raise AnchorValueError(f"iterations must be an integer >= 0, got {self.iterations!r}")
        for name in ("inertia_start", "inertia_end", "cognitive", "social"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise AnchorValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if not (math.isfinite(self.velocity_clamp) and self.velocity_clamp > 0.0):
            raise AnchorValueError(f"velocity_clamp must be > 0, got {self.velocity_clamp!r}")
        if not (isinstance(self.patience, int) and self.patience >= 1):
            raise AnchorValueError(f"patience must be an integer >= 1, got {self.patience!r}")
        if not (math.isfinite(self.tolerance) and self.tolerance >= 0.0):
            raise AnchorValueError(f"tolerance must be >= 0, got {self.tolerance!r}")

    def minimize(
        self,
        f: BatchedCost,
        lower: ArrayLike,
        upper: ArrayLike,
        *,
        periodic_dims: Sequence[int] = (),
        seed: int | np.random.Generator | None = None,
        init: ArrayLike | None = None,
    ) -> PSOResult:
        """Minimise ``f`` over the box ``[lower, upper]``.

        Args:
            f: Batched cost ``(P, d) -> (P,)``; NaN costs count as +inf. Its argument is a
                read-only-by-contract view of the swarm (Fortran-ordered): do not modify or keep it.
            lower: Lower bounds ``(d,)``.
            upper: Upper bounds ``(d,)``; a periodic dimension has period ``upper - lower``.
            periodic_dims: Indices of dimensions that wrap around (angles).
            seed: Seed or generator; the same seed gives the same result bit for bit.
            init: Optional ``(K, d)`` starting positions (K <= P) used as the first particles,
                clipped/wrapped into the box; the rest are drawn uniformly.

        Returns:
            The :class:`PSOResult`.

        Raises:
            AnchorValueError: Bad bounds, dimensions, ``init`` shape, or a cost of the wrong shape.
        """
        start = self._start(lower, upper, periodic_dims, seed, init)
        lo, hi, periodic, x0, v0, draws0 = start
        d = lo.size
        span = hi - lo
        p = self.particles

        # The swarm is kept transposed, (d, P): every update is a few row operations P long with
        # per-dimension constants as (d, 1) columns, and periodic and bounded dimensions are
        # handled on their own rows only. ``f`` sees the (P, d) transpose (a view).
        runs = _runs(periodic)
        x = np.ascontiguousarray(x0.T)
        for a, b, wraps in runs:
            _project_rows(x[a:b], lo[a:b, None], hi[a:b, None], wraps)
        v = np.ascontiguousarray(v0.T)
        draws = np.ascontiguousarray(draws0.transpose(0, 1, 3, 2))
        vmax = (self.velocity_clamp * span)[:, None]
        neg_vmax = -vmax

        cost = self._evaluate(f, x.T)
        evaluations = p
        # attract[0] holds the personal bests, attract[1] the global best broadcast over the
        # swarm: one subtraction gives both attraction vectors.
        attract = np.empty((2, d, p))
        pbest_x = attract[0]
        pbest_x[...] = x
        pbest_c = cost.copy()
        g = int(pbest_c.argmin())
        gbest_x = pbest_x[:, g].copy()
        attract[1] = gbest_x[:, None]
        gbest_c = float(pbest_c[g])
        initial_best = gbest_c
        history = [gbest_c]
        stop = StopReason.MAX_ITERATIONS
        stale = 0
        it = 0

        dirs = np.empty((2, d, p))
        tmp = np.empty((2, d, p))
        viol = np.empty((d, p), dtype=bool)
        better = np.empty(p, dtype=bool)
        # Row views per run of periodic / bounded dimensions, made once.
        wrap_rows = []
        for a, b, wraps in runs:
            if wraps:
                period = span[a:b, None]
                rows = (dirs[:, a:b], tmp[:, a:b], tmp[0, a:b], x[a:b], lo[a:b, None], period)
                wrap_rows.append((*rows, 1.0 / period))
        # Bounded dimensions as (d, 1) bound columns, +-inf on periodic rows (no-ops there): one
        # set of operations on the whole swarm however the bounded rows are interleaved.
        clip_rows = []
        if not periodic.all():
            lo_b = np.where(periodic, -np.inf, lo)[:, None]
            hi_b = np.where(periodic, np.inf, hi)[:, None]
            clip_rows.append((x, v, viol, lo_b, hi_b))
        for it in range(1, self.iterations + 1):
            frac = (it - 1) / max(self.iterations - 1, 1)
            w = self.inertia_start + (self.inertia_end - self.inertia_start) * frac
            np.subtract(attract, x, out=dirs)  # (pbest - x, gbest - x)
            for dv, tv, _, _, _, period, inv_period in wrap_rows:
                # Shortest way around: d - period round(d / period).
                np.multiply(dv, inv_period, out=tv)
                np.rint(tv, out=tv)
                tv *= period
                dv -= tv
            v *= w
            np.multiply(draws[it - 1], dirs, out=tmp)  # (c1 r1, c2 r2) * dirs
            v += tmp[0]
            v += tmp[1]
            np.minimum(v, vmax, out=v)
            np.maximum(v, neg_vmax, out=v)
            x += v
            # Bounded dimensions: clip and kill the outward velocity; periodic ones wrap.
            for xb, vb, vi, lob, hib in clip_rows:
                np.less(xb, lob, out=vi)
                vi |= xb > hib
                np.putmask(vb, vi, 0.0)
                np.maximum(xb, lob, out=xb)
                np.minimum(xb, hib, out=xb)
            for _, _, tm, xp, lop, period, inv_period in wrap_rows:
                # Into [lo, hi): x - period floor((x - lo) / period).
                np.subtract(xp, lop, out=tm)
                tm *= inv_period
                np.floor(tm, out=tm)
                tm *= period
                xp -= tm
            cost = self._evaluate(f, x.T)
            evaluations += p
            np.less(cost, pbest_c, out=better)
            np.copyto(pbest_x, x, where=better)
            np.copyto(pbest_c, cost, where=better)
            g = int(pbest_c.argmin())
            previous = gbest_c
            if pbest_c[g] < gbest_c:
                gbest_c = float(pbest_c[g])
                gbest_x = pbest_x[:, g].copy()
                attract[1] = gbest_x[:, None]
            history.append(gbest_c)
            if previous - gbest_c > self.tolerance * max(abs(previous), 1e-12):
                stale = 0
            else:
                stale += 1
                if stale >= self.patience:
                    stop = StopReason.STAGNATION
                    break
        return PSOResult(
            x=gbest_x,
            cost=gbest_c,
            evaluations=evaluations,
            iterations=it,
            history=np.asarray(history),
            stop_reason=stop,
            initial_best_cost=initial_best,
            personal_best_x=np.ascontiguousarray(pbest_x.T),
            personal_best_cost=pbest_c,
        )

    def _start(
        self,
        lower: ArrayLike,
        upper: ArrayLike,
        periodic_dims: Sequence[int],
        seed: int | np.random.Generator | None,
        init: ArrayLike | None,
    ) -> _Start:
        """Validated bounds, the periodic mask and every random draw of one run (in order)."""
        lo, hi = _as_bounds(lower, upper)
        d = lo.size
        periodic = np.zeros(d, dtype=bool)
        for k in periodic_dims:
            if not (isinstance(k, (int, np.integer)) and 0 <= int(k) < d):
                raise AnchorValueError(
                    f"periodic_dims entries must be dimension indices in [0, {d}), got {k!r}"
                )
            periodic[int(k)] = True
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        span = hi - lo
        p = self.particles
        x0 = lo + rng.random((p, d)) * span
        if init is not None:
            seeds = np.asarray(init, dtype=np.float64)
            if seeds.ndim == 1:
                seeds = seeds.reshape(1, -1)
            if seeds.ndim != 2 or seeds.shape[1] != d or seeds.shape[0] > p:
                raise AnchorValueError(
                    f"init must have shape (K, {d}) with K <= particles={p}, got {seeds.shape}"
                )
            if not np.all(np.isfinite(seeds)):
                raise AnchorValueError("init positions must be finite")
            x0[: seeds.shape[0]] = seeds
        v0 = (rng.random((p, d)) * 2.0 - 1.0) * span * (0.5 * self.velocity_clamp)
        # All iterations' uniform draws at once, pre-scaled by c1 and c2 (one generator call).
        draws0 = rng.random((self.iterations, 2, p, d))
        draws0[:, 0] *= self.cognitive
        draws0[:, 1] *= self.social
        return _Start(lo, hi, periodic, x0, v0, draws0)

    @staticmethod
    def _evaluate(f: BatchedCost, x: FloatArray) -> FloatArray:
        raw = np.array(f(x), dtype=np.float64)
        if raw.shape != (x.shape[0],):
            raise AnchorValueError(
                f"the batched cost must return shape ({x.shape[0]},) for {x.shape} positions, "
                f"got {raw.shape}"
            )
        nan = np.isnan(raw)
        if nan.any():
            raw[nan] = np.inf
        return raw


def minimize_pso(
    f: BatchedCost,
    lower: ArrayLike,
    upper: ArrayLike,
    *,
    particles: int = 32,
    iterations: int = 50,
    periodic_dims: Sequence[int] = (2,),
    seed: int | np.random.Generator | None = None,
    init: ArrayLike | None = None,
    inertia: tuple[float, float] = (0.9, 0.4),
    cognitive: float = 1.5,
    social: float = 1.5,
    velocity_clamp: float = 0.25,
    patience: int = 10,
    tolerance: float = 1e-6,
) -> PSOResult:
    """Minimise a batched cost with a particle swarm (see :class:`ParticleSwarm`).

    ``periodic_dims`` defaults to ``(2,)``: the heading theta of an SE(2) pose (x, y, theta). For a
    problem with fewer than three dimensions pass ``periodic_dims=()``.
    """
    swarm = ParticleSwarm(
        particles=particles,
        iterations=iterations,
        inertia_start=inertia[0],
        inertia_end=inertia[1],
        cognitive=cognitive,
        social=social,
        velocity_clamp=velocity_clamp,
        patience=patience,
        tolerance=tolerance,
    )
    return swarm.minimize(f, lower, upper, periodic_dims=periodic_dims, seed=seed, init=init)
