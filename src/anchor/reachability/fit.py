"""Fitting the dual-ellipsoid shell to the high-manipulability region (Eq. 4 -> Eqs. 5-6).

The samples are end-effector positions ``p`` in the arm-base frame [m] with a manipulability
score ``mu(p)`` in [0, 1] (Eq. 3). The target region is ``S = {p | mu(p) >= mu_th}`` (Eq. 4); the
fit returns a :class:`~anchor.reachability.shell.DualEllipsoidShell` (outer ellipsoid minus an
inner one, centres free so the core may be offset) that classifies the samples well, and the
outer-only baseline fitted the same way.

Algorithm (all in a normalised frame, centred and scaled on the positive samples):

1. Stratified train/hold-out split (seeded).
2. Outer seed: label-denoise the positives (a positive whose k nearest neighbours are mostly
   negative is dropped), then the minimum-volume enclosing ellipsoid (Khachiyan's algorithm on the
   convex-hull vertices) of what remains.
3. Inner seed: the largest empty sphere among the positives centred on a negative inside the
   outer seed (the deepest low-mu point), a few radii.
4. Joint refinement: both ellipsoids are parameterised by centre and Cholesky factor with a
   log-diagonal (``E = L L^T``, positive definite by construction) and L-BFGS maximises a smooth
   precision-weighted F-score, the weighted harmonic mean ``1 / (w / P + (1 - w) / R)`` (F-beta
   with ``beta^2 = (1 - w) / w``) computed from the sigmoid relaxation of membership (Eq. 9) with an
   increasing sharpness schedule (:data:`DEFAULT_ALPHAS`). The single ellipsoid is refined first
   from the MVEE (and a shrunk copy); the dual starts pair the refined single, the MVEE and its
   shrunk copy with the core seeds; after two stages only the two best starts go on. Among all
   starts and stages the candidate with the best *hard* training score is kept; if no dual
   candidate beats the single one, the dual shell is returned without an inner ellipsoid.

The smooth objective runs on a seeded subsample (``max_optimiser_samples``) of the training set;
the hard selection and the metrics use every sample. BLAS runs single-threaded during a fit.
Precision, recall, F1 and IoU are measured on the held-out samples.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize
from scipy.spatial import ConvexHull, QhullError, cKDTree
from scipy.special import expit

from anchor.errors import AnchorTypeError, AnchorValueError
from anchor.geometry import FloatArray, as_points
from anchor.reachability.shell import DualEllipsoidShell, Ellipsoid

__all__ = [
    "DEFAULT_ALPHAS",
    "DEFAULT_PRECISION_WEIGHT",
    "FitMetrics",
    "ShellFit",
    "evaluate_shell",
    "fit_shell",
    "mvee",
    "precision_recall_curve",
]

DEFAULT_PRECISION_WEIGHT = 0.75
"""Default weight ``w`` on precision: F-beta with ``beta^2 = 1/3``, i.e. a conservative shell."""

DEFAULT_ALPHAS: tuple[float, ...] = (4.0, 12.0, 36.0, 100.0)
"""Sigmoid sharpness schedule for the refinement (units of the quadratic form d, dimensionless)."""

MIN_POSITIVES = 20
"""Fewest positive samples (mu >= mu_th) a fit accepts."""

MIN_NEGATIVES = 1
"""Fewest negative samples a fit accepts (with none the region is the whole sampled box)."""

_NO_INNER = -1  # _Candidate.start of a dual fit whose inner ellipsoid was dropped
_N_PARAMS = 9  # centre (3) + log-diagonal (3) + strictly lower entries (3) per ellipsoid
_TRIL = (np.array([1, 2, 2]), np.array([0, 0, 1]))
_LOG_DIAG_BOUNDS = (-2.0, 6.0)
"""Bounds on log diag(L) in the normalised frame: semi-axes stay within about [scale / 400,
7 scale] (scale = the positives' largest standard deviation), so no ellipsoid degenerates into an
unbounded slab or a point."""


@dataclass(frozen=True, slots=True)
class FitMetrics:
    """Binary classification quality of a shell against labelled samples."""

    precision: float
    """TP / (TP + FP): fraction of points called operable that really are (0 if none called)."""
    recall: float
    """TP / (TP + FN): fraction of operable points the shell covers (0 if there are none)."""
    f1: float
    """Harmonic mean of precision and recall."""
    iou: float
    """Sample-based intersection over union TP / (TP + FP + FN)."""
    n_samples: int
    """Number of samples evaluated."""
    n_true_positive: int
    """Operable samples inside the shell."""
    n_false_positive: int
    """Non-operable samples inside the shell."""
    n_false_negative: int
    """Operable samples outside the shell."""

    @classmethod
    def from_predictions(
        cls, predicted: NDArray[np.bool_], labels: NDArray[np.bool_]
    ) -> FitMetrics:
        """Metrics from boolean ``(N,)`` predictions and ground-truth labels."""
        tp = int(np.count_nonzero(predicted & labels))
        fp = int(np.count_nonzero(predicted & ~labels))
        fn = int(np.count_nonzero(~predicted & labels))
        precision = tp / (tp + fp) if tp + fp else 0.0
        recall = tp / (tp + fn) if tp + fn else 0.0
        f1 = 2.0 * precision * recall / (precision + recall) if precision + recall else 0.0
        iou = tp / (tp + fp + fn) if tp + fp + fn else 0.0
        return cls(precision, recall, f1, iou, int(labels.shape[0]), tp, fp, fn)

    def as_dict(self) -> dict[str, float | int]:
        """JSON-ready mapping of the metrics."""
        return {
            "precision": self.precision,
            "recall": self.recall,
            "f1": self.f1,
            "iou": self.iou,
            "n_samples": self.n_samples,
            "n_true_positive": self.n_true_positive,
            "n_false_positive": self.n_false_positive,
            "n_false_negative": self.n_false_negative,
        }


@dataclass(frozen=True, slots=True, eq=False)
class ShellFit:
    """Result of :func:`fit_shell`."""

    shell: DualEllipsoidShell
    """The fitted dual shell (arm-base frame), its ``fit`` block holding the hold-out metrics.

    Its ``inner`` is ``None`` when no inner ellipsoid improved the training score."""
    single: DualEllipsoidShell
    """The outer-only baseline fitted the same way (arm-base frame)."""
    metrics: FitMetrics
    """Hold-out metrics of :attr:`shell`."""
    single_metrics: FitMetrics
    """Hold-out metrics of :attr:`single`."""
    fit_time_s: float
    """Wall time of the whole fit [s]."""
    train_metrics: FitMetrics
    """Training-set metrics of :attr:`shell` (for diagnosing over-fitting)."""
    n_optimiser_samples: int
    """Training samples the smooth refinement used (a seeded subsample when the set is large)."""
    details: Mapping[str, Any] = field(default_factory=dict)
    """Diagnostics: chosen start and stage, objective values, optimiser iterations."""


# ------------------------------------------------------------------------------ validation


@contextlib.contextmanager
def _one_blas_thread() -> Iterator[None]:
    """Run BLAS single-threaded inside the fit.

    The fit's products are tiny; a BLAS thread pool contending for busy cores (parallel
    samplers, CI) made fits up to 10x slower in wall time.
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - a core dependency; degrade to the default pool
        yield
        return
    with threadpool_limits(limits=1, user_api="blas"):
        yield


def _as_labels_input(
    positions: ArrayLike, mu: ArrayLike, mu_threshold: float
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    pts = as_points(positions, "positions", allow_empty=False)
    try:
        mu_arr = np.asarray(mu, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise AnchorValueError(f"mu must be a numeric (N,) array: {exc}") from exc
    if mu_arr.ndim != 1 or mu_arr.shape[0] != pts.shape[0]:
        raise AnchorValueError(
            f"mu must have shape ({pts.shape[0]},) to match positions, got {mu_arr.shape}"
        )
    if not np.all(np.isfinite(mu_arr)):
        bad = int(np.count_nonzero(~np.isfinite(mu_arr)))
        raise AnchorValueError(f"mu has {bad} non-finite value(s); drop those samples first")
    if mu_arr.min() < 0.0 or mu_arr.max() > 1.0:
        raise AnchorValueError(
            f"mu must lie in [0, 1] (a ratio of IK successes, Eq. 3), got range "
            f"[{mu_arr.min()}, {mu_arr.max()}]"
        )
    if isinstance(mu_threshold, bool) or not isinstance(mu_threshold, (int, float, np.floating)):
        raise AnchorTypeError(f"mu_threshold must be a float, got {type(mu_threshold).__name__}")
    if not (math.isfinite(mu_threshold) and 0.0 < mu_threshold <= 1.0):
        raise AnchorValueError(f"mu_threshold must be in (0, 1], got {mu_threshold}")
    labels = mu_arr >= mu_threshold
    n_pos = int(np.count_nonzero(labels))
    if n_pos < MIN_POSITIVES:
        raise AnchorValueError(
            f"only {n_pos} of {labels.shape[0]} samples have mu >= mu_threshold={mu_threshold}; "
            f"a fit needs at least {MIN_POSITIVES}: sample more densely or lower mu_threshold"
        )
    if labels.shape[0] - n_pos < MIN_NEGATIVES:
        raise AnchorValueError(
            f"all {labels.shape[0]} samples have mu >= mu_threshold={mu_threshold}; the region "
            "has no boundary inside the sampled box: enlarge the sampling box or raise mu_threshold"
        )
    return pts, mu_arr, labels


def _check_weight(precision_weight: float) -> float:
    w = float(precision_weight)
    if not (math.isfinite(w) and 0.0 < w < 1.0):
        raise AnchorValueError(
            f"precision_weight must be in (0, 1) (0.5 = F1, towards 1 = precision), got "
            f"{precision_weight}"
        )
    return w


def _rng(seed: int | np.random.Generator) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise AnchorTypeError(
            f"seed must be an int or a numpy.random.Generator, got {type(seed).__name__}"
        )
    return np.random.default_rng(int(seed))


# ------------------------------------------------------------------------------ MVEE


def mvee(points: ArrayLike, tol: float = 1e-5, max_iter: int = 5000) -> Ellipsoid:
    """The minimum-volume enclosing ellipsoid of ``(N, 3)`` points (Khachiyan's algorithm).

    The iteration runs on the convex-hull vertices only, which leaves the answer unchanged.

    Args:
        points: ``(N, 3)`` points [m], spanning 3-D.
        tol: Stop when the Frank-Wolfe step falls below this.
        max_iter: Iteration cap.

    Returns:
        The ellipsoid; all points satisfy ``d(p) <= 1 + O(tol)``.

    Raises:
        AnchorValueError: Fewer than 4 points, or points that do not span 3-D.
    """
    pts = as_points(points, "points", allow_empty=False)
    if pts.shape[0] < 4:
        raise AnchorValueError(f"an enclosing ellipsoid needs >= 4 points, got {pts.shape[0]}")
    try:
        hull = ConvexHull(pts)
    except QhullError as exc:
        raise AnchorValueError(
            f"the {pts.shape[0]} points do not span 3-D (coplanar or collinear); "
            "an ellipsoid cannot be fitted"
        ) from exc
    x = pts[hull.vertices]
    n, dim = x.shape
    q = np.hstack([x, np.ones((n, 1))])  # (n, 4) lifted points
    u = np.full(n, 1.0 / n)
    for _ in range(max_iter):
        v = q.T @ (u[:, None] * q)
        m = np.einsum("ij,ji->i", q, np.linalg.solve(v, q.T))
        j = int(np.argmax(m))
        step = (m[j] - dim - 1.0) / ((dim + 1.0) * (m[j] - 1.0))
        if step <= tol:
            break
        u *= 1.0 - step
        u[j] += step
    center = np.einsum("ij,i->j", x, u)
    cov = x.T @ (u[:, None] * x) - np.outer(center, center)
    matrix = np.linalg.inv(cov) / dim
    # Khachiyan's ellipsoid is (1 + O(tol))-approximate: scale so every vertex is enclosed.
    diff = x - center
    scale = float(np.max(np.einsum("ij,jk,ik->i", diff, matrix, diff)))
    return Ellipsoid(center, 0.5 * (matrix + matrix.T) / max(scale, 1.0))


# ------------------------------------------------------------------------------ parameters


def _pack(center: FloatArray, matrix: FloatArray) -> FloatArray:
    chol = np.linalg.cholesky(0.5 * (matrix + matrix.T))
    return np.concatenate([center, np.log(np.diag(chol)), chol[_TRIL]])


def _unpack(theta: FloatArray) -> tuple[FloatArray, FloatArray]:
    chol = np.zeros((3, 3))
    chol[np.diag_indices(3)] = np.exp(theta[3:6])
    chol[_TRIL] = theta[6:9]
    return theta[:3], chol


def _ellipsoid(theta: FloatArray, mean: FloatArray, scale: float) -> Ellipsoid:
    center, chol = _unpack(theta)
    matrix = chol @ chol.T / scale**2
    return Ellipsoid(mean + scale * center, 0.5 * (matrix + matrix.T))


def _distance_terms(
    theta: FloatArray, pts: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    center, chol = _unpack(theta)
    r = pts - center
    u = r @ chol  # rows are (L^T r)^T
    return np.einsum("ij,ij->i", u, u), r, u, chol


def _grad_one(r: FloatArray, u: FloatArray, chol: FloatArray, g: FloatArray) -> FloatArray:
    """Gradient of sum_i g_i d_i w.r.t. one ellipsoid's packed parameters."""
    grad_c = -2.0 * chol @ (g @ u)
    grad_l = 2.0 * (r * g[:, None]).T @ u
    return np.concatenate([grad_c, np.diag(grad_l) * np.diag(chol), grad_l[_TRIL]])


def _smooth_objective(
    theta: FloatArray,
    pts: FloatArray,
    y: FloatArray,
    weight: float,
    alpha: float,
    dual: bool,
) -> tuple[float, FloatArray]:
    """Negative smooth precision-weighted F-score and its gradient."""
    d_o, r_o, u_o, l_o = _distance_terms(theta[:_N_PARAMS], pts)
    s_o = expit(alpha * (1.0 - d_o))
    s = s_o
    if dual:
        d_i, r_i, u_i, l_i = _distance_terms(theta[_N_PARAMS:], pts)
        s_i = expit(alpha * (d_i - 1.0))
        s = s_o * s_i
    n_pos = float(y.sum())
    tp = float(np.einsum("i,i->", y, s))  # not y @ s: threaded BLAS ddot is slow here
    denom = weight * float(s.sum()) + (1.0 - weight) * n_pos
    value = tp / denom
    df_ds = (y * denom - tp * weight) / denom**2
    grad = _grad_one(r_o, u_o, l_o, -alpha * df_ds * s * (1.0 - s_o))
    if dual:
        grad_i = _grad_one(r_i, u_i, l_i, alpha * df_ds * s * (1.0 - s_i))
        grad = np.concatenate([grad, grad_i])
    return -value, -grad


def _predict(theta: FloatArray, pts: FloatArray, dual: bool) -> NDArray[np.bool_]:
    inside = _distance_terms(theta[:_N_PARAMS], pts)[0] <= 1.0
    if dual:
        inside &= _distance_terms(theta[_N_PARAMS:], pts)[0] >= 1.0
    return inside


def _hard_score(predicted: NDArray[np.bool_], labels: NDArray[np.bool_], weight: float) -> float:
    tp = float(np.count_nonzero(predicted & labels))
    denom = weight * float(np.count_nonzero(predicted)) + (1.0 - weight) * float(
        np.count_nonzero(labels)
    )
    return tp / denom if denom > 0 else 0.0


# ------------------------------------------------------------------------------ fit internals


@dataclass(frozen=True, slots=True, eq=False)
class _Prepared:
    """Everything shared by fits at different precision weights (split, normalisation, seeds)."""

    train: FloatArray  # normalised training points (N_train, 3)
    train_y: NDArray[np.bool_]
    hold: FloatArray  # arm-base frame hold-out points
    hold_y: NDArray[np.bool_]
    opt: FloatArray  # normalised optimiser subsample
    opt_y: FloatArray  # as float for the smooth objective
    mean: FloatArray
    scale: float
    outer_seeds: tuple[FloatArray, ...]
    n_samples: int


def _denoise_positives(pts: FloatArray, y: NDArray[np.bool_], k: int = 10) -> FloatArray:
    """Positives whose k nearest neighbours are at least half positive (label denoising)."""
    k = min(k, pts.shape[0] - 1)
    _, idx = cKDTree(pts).query(pts, k=k + 1)
    frac = y[idx[:, 1:]].mean(axis=1)
    keep = y & (frac >= 0.5)
    if np.count_nonzero(keep) < MIN_POSITIVES:
        keep = y
    return np.asarray(pts[keep], dtype=np.float64)


def _inner_seeds(
    outer_theta: FloatArray,
    pts: FloatArray,
    y: NDArray[np.bool_],
    n_centres: int = 1,
    radius_factors: Sequence[float] = (1.0, 1.4),
) -> list[FloatArray]:
    """Spheres at the deepest negatives inside the outer ellipsoid (largest empty spheres).

    The centres are picked greedily: the negative farthest from every positive, then the farthest
    one outside the spheres already picked, up to ``n_centres``.
    """
    inside = _distance_terms(outer_theta, pts)[0] < 1.0
    neg_in = pts[inside & ~y]
    pos = pts[y]
    if neg_in.shape[0] == 0:
        center = outer_theta[:3]
        radius = 0.01 / float(np.exp(outer_theta[3:6]).max())
        return [np.concatenate([center, np.full(3, -math.log(radius)), np.zeros(3)])]
    dist, _ = cKDTree(pos).query(neg_in, k=1)
    free = np.ones(neg_in.shape[0], dtype=np.bool_)
    seeds: list[FloatArray] = []
    for _ in range(n_centres):
        if not free.any():
            break
        j = int(np.flatnonzero(free)[np.argmax(dist[free])])
        center, radius = neg_in[j], max(float(dist[j]), 1e-3)
        if seeds and radius < 0.25 * float(dist.max()):
            break
        seeds += [
            np.concatenate([center, np.full(3, -math.log(radius * f)), np.zeros(3)])
            for f in radius_factors
        ]
        free &= np.linalg.norm(neg_in - center, axis=1) > 1.5 * radius
    return seeds


def _prepare(
    positions: ArrayLike,
    mu: ArrayLike,
    mu_threshold: float,
    holdout_fraction: float,
    seed: int | np.random.Generator,
    max_optimiser_samples: int,
) -> _Prepared:
    pts, _, labels = _as_labels_input(positions, mu, mu_threshold)
    if not (math.isfinite(holdout_fraction) and 0.0 < holdout_fraction <= 0.5):
        raise AnchorValueError(f"holdout_fraction must be in (0, 0.5], got {holdout_fraction}")
    if max_optimiser_samples < 100:
        raise AnchorValueError(f"max_optimiser_samples must be >= 100, got {max_optimiser_samples}")
    rng = _rng(seed)
    hold_mask = np.zeros(labels.shape[0], dtype=np.bool_)
    for cls in (True, False):  # stratified split
        idx = np.flatnonzero(labels == cls)
        n_hold = round(holdout_fraction * idx.shape[0])
        hold_mask[rng.permutation(idx)[:n_hold]] = True
    train_pts, train_y = pts[~hold_mask], labels[~hold_mask]
    if np.count_nonzero(train_y) < MIN_POSITIVES:
        raise AnchorValueError(
            f"only {np.count_nonzero(train_y)} positive training samples after the hold-out "
            f"split; need {MIN_POSITIVES}: lower holdout_fraction or sample more"
        )
    positives = train_pts[train_y]
    mean = positives.mean(axis=0)
    scale = float(np.sqrt(np.max(np.var(positives, axis=0))))
    if not scale > 1e-9:
        raise AnchorValueError("the positive samples are all at one point; cannot fit a shell")
    train_n = (train_pts - mean) / scale
    if train_n.shape[0] > max_optimiser_samples:
        sub = np.sort(rng.choice(train_n.shape[0], max_optimiser_samples, replace=False))
        opt, opt_y = train_n[sub], train_y[sub]
    else:
        opt, opt_y = train_n, train_y
    core = _denoise_positives(opt, opt_y)
    try:
        mvee_pos = mvee(core)
    except AnchorValueError as exc:
        raise AnchorValueError(
            f"the positive samples (mu >= mu_threshold={mu_threshold}) cannot seed an ellipsoid: "
            f"{exc}; sample a 3-D box around the arm or lower mu_threshold"
        ) from exc
    seeds = []
    for shrink in (1.0, 0.9):
        seeds.append(_pack(mvee_pos.center, mvee_pos.matrix / shrink**2))
    return _Prepared(
        train_n,
        train_y,
        pts[hold_mask],
        labels[hold_mask],
        opt,
        opt_y.astype(np.float64),
        mean,
        scale,
        tuple(seeds),
        int(labels.shape[0]),
    )


@dataclass(frozen=True, slots=True)
class _Candidate:
    theta: FloatArray
    score: float
    start: int
    stage: int
    n_iter: int


def _refine(
    prep: _Prepared,
    starts: Sequence[FloatArray],
    weight: float,
    alphas: Sequence[float],
    dual: bool,
    max_iter: int,
    keep_after: int = 2,
    keep: int = 2,
) -> tuple[_Candidate, int]:
    """Run the sharpness schedule from every start; best candidate by hard training score.

    After ``keep_after`` stages only the ``keep`` starts with the best hard score go on.
    """
    n = 2 * _N_PARAMS if dual else _N_PARAMS
    bounds: list[tuple[float | None, float | None]] = []
    for _ in range(n // _N_PARAMS):
        bounds += [(None, None)] * 3 + [_LOG_DIAG_BOUNDS] * 3 + [(None, None)] * 3

    def score(theta: FloatArray) -> float:
        return _hard_score(_predict(theta, prep.train, dual), prep.train_y, weight)

    states = [(k, np.array(t, dtype=np.float64)) for k, t in enumerate(starts)]
    cands = [_Candidate(t, score(t), k, 0, 0) for k, t in states]
    total_iter = 0
    for stage, alpha in enumerate(alphas, start=1):
        stage_cands = []
        for k, theta in states:
            res = minimize(
                _smooth_objective,
                theta,
                args=(prep.opt, prep.opt_y, weight, float(alpha), dual),
                jac=True,
                method="L-BFGS-B",
                bounds=bounds,
                options={"maxiter": max_iter},
            )
            total_iter += int(res.nit)
            new = np.asarray(res.x, dtype=np.float64) if np.all(np.isfinite(res.x)) else theta
            stage_cands.append(_Candidate(new, score(new), k, stage, int(res.nit)))
        cands += stage_cands
        if stage == keep_after and len(stage_cands) > keep:
            stage_cands = sorted(stage_cands, key=lambda c: -c.score)[:keep]
        states = [(c.start, c.theta) for c in stage_cands]
    best = cands[0]
    for cand in cands[1:]:
        if cand.score > best.score:
            best = cand
    return best, total_iter


def _fit_prepared(
    prep: _Prepared,
    weight: float,
    alphas: Sequence[float],
    max_iter: int,
) -> tuple[_Candidate, _Candidate, dict[str, Any]]:
    single, it_single = _refine(prep, prep.outer_seeds, weight, alphas, False, max_iter)
    outer_starts = [single.theta, *prep.outer_seeds]
    starts = []
    for outer in outer_starts:
        for inner in _inner_seeds(outer, prep.opt, prep.opt_y > 0.5):
            starts.append(np.concatenate([outer, inner]))
    dual, it_dual = _refine(prep, starts, weight, alphas, True, max_iter)
    if dual.score < single.score:
        # no core helped (every dual start ended in a worse local optimum): the dual shell is
        # the single ellipsoid; start=-1 marks "no inner" (a far, tiny inner for _predict)
        far = np.concatenate([single.theta[:3] + 1e3, np.full(3, 6.0), np.zeros(3)])
        dual = _Candidate(np.concatenate([single.theta, far]), single.score, _NO_INNER, 0, 0)
    details = {
        "single": {"train_score": single.score, "start": single.start, "stage": single.stage},
        "dual": {"train_score": dual.score, "start": dual.start, "stage": dual.stage},
        "optimiser_iterations": it_single + it_dual,
    }
    return single, dual, details


def _inner_or_none(cand: _Candidate, prep: _Prepared) -> Ellipsoid | None:
    if cand.start == _NO_INNER:
        return None
    return _ellipsoid(cand.theta[_N_PARAMS:], prep.mean, prep.scale)


def _validate_alphas(alphas: Sequence[float]) -> tuple[float, ...]:
    out = tuple(float(a) for a in alphas)
    if not out or not all(math.isfinite(a) and a > 0.0 for a in out):
        raise AnchorValueError(f"alphas must be a non-empty sequence of positive numbers: {alphas}")
    return out


# ------------------------------------------------------------------------------ public API


def evaluate_shell(
    shell: DualEllipsoidShell, positions: ArrayLike, labels: ArrayLike
) -> FitMetrics:
    """Precision, recall, F1 and IoU of ``shell.contains`` against boolean labels.

    Args:
        shell: The shell, in the frame of ``positions``.
        positions: ``(N, 3)`` points [m].
        labels: ``(N,)`` booleans (or 0/1), True where the point is operable (mu >= mu_th).

    Raises:
        AnchorValueError: Shape mismatch, NaN, or labels that are not boolean / 0-1.
    """
    pts = as_points(positions, "positions")
    lab = np.asarray(labels)
    if lab.shape != (pts.shape[0],):
        raise AnchorValueError(f"labels must have shape ({pts.shape[0]},), got {lab.shape}")
    if lab.dtype != np.bool_:
        if not np.issubdtype(lab.dtype, np.number) or not np.all((lab == 0) | (lab == 1)):
            raise AnchorValueError("labels must be booleans or 0/1; threshold mu first")
        lab = lab.astype(np.bool_)
    return FitMetrics.from_predictions(shell.contains(pts), lab)


def fit_shell(
    positions: ArrayLike,
    mu: ArrayLike,
    mu_threshold: float,
    *,
    precision_weight: float = DEFAULT_PRECISION_WEIGHT,
    holdout_fraction: float = 0.2,
    seed: int | np.random.Generator = 0,
    robot: str = "",
    arm_base_frame: str = "arm_base",
    ee_frame: str = "ee",
    sampling: Mapping[str, Any] | None = None,
    alphas: Sequence[float] = DEFAULT_ALPHAS,
    max_optimiser_samples: int = 12000,
    max_iter: int = 150,
) -> ShellFit:
    """Fit a dual-ellipsoid shell to ``S = {p | mu(p) >= mu_threshold}`` (Eq. 4).

    Args:
        positions: ``(N, 3)`` sampled end-effector positions in the arm-base frame [m].
        mu: ``(N,)`` manipulability scores in [0, 1] (Eq. 3).
        mu_threshold: mu_th in (0, 1].
        precision_weight: ``w`` in (0, 1); the objective is ``1 / (w / P + (1 - w) / R)``: 0.5 is
            F1, larger values favour a conservative shell (fewer non-operable points inside).
        holdout_fraction: Fraction of samples (stratified by label) held out for the metrics.
        seed: Seed or generator for the split and the optimiser subsample.
        robot: Robot name stored in the shell.
        arm_base_frame: Frame of ``positions``.
        ee_frame: The TCP frame that was sampled.
        sampling: Sampling settings stored in the shell JSON.
        alphas: Sigmoid sharpness schedule of the refinement.
        max_optimiser_samples: Training samples the smooth refinement uses at most (seeded
            subsample); the hard selection and the metrics use every sample.
        max_iter: L-BFGS iterations per schedule stage.

    Returns:
        The :class:`ShellFit`; ``fit.shell.fit`` holds the hold-out precision, recall, f1, iou,
        sample counts, the weight, the fit time and ``"single"`` (the outer-only baseline).

    Raises:
        AnchorValueError: Wrong shapes, NaN, mu outside [0, 1], too few positives, all samples
            positive, or a bad parameter; the message names the value and the fix.
    """
    t0 = time.perf_counter()
    weight = _check_weight(precision_weight)
    alphas_t = _validate_alphas(alphas)
    if max_iter < 1:
        raise AnchorValueError(f"max_iter must be >= 1, got {max_iter}")
    with _one_blas_thread():
        prep = _prepare(positions, mu, mu_threshold, holdout_fraction, seed, max_optimiser_samples)
        single_c, dual_c, details = _fit_prepared(prep, weight, alphas_t, max_iter)
    return _assemble(
        prep,
        single_c,
        dual_c,
        details,
        weight,
        float(mu_threshold),
        robot,
        arm_base_frame,
        ee_frame,
        sampling or {},
        t0,
    )


def _assemble(
    prep: _Prepared,
    single_c: _Candidate,
    dual_c: _Candidate,
    details: Mapping[str, Any],
    weight: float,
    mu_threshold: float,
    robot: str,
    arm_base_frame: str,
    ee_frame: str,
    sampling: Mapping[str, Any],
    t0: float,
) -> ShellFit:
    outer = _ellipsoid(dual_c.theta[:_N_PARAMS], prep.mean, prep.scale)
    inner = _inner_or_none(dual_c, prep)
    single_outer = _ellipsoid(single_c.theta, prep.mean, prep.scale)
    bare = DualEllipsoidShell(outer, inner, mu_threshold, robot, arm_base_frame, ee_frame)
    bare_single = DualEllipsoidShell(
        single_outer, None, mu_threshold, robot, arm_base_frame, ee_frame
    )
    metrics = evaluate_shell(bare, prep.hold, prep.hold_y)
    single_metrics = evaluate_shell(bare_single, prep.hold, prep.hold_y)
    train_metrics = FitMetrics.from_predictions(
        _predict(dual_c.theta, prep.train, True), prep.train_y
    )
    fit_time = time.perf_counter() - t0

    def block(m: FitMetrics) -> dict[str, Any]:
        return {"precision": m.precision, "recall": m.recall, "f1": m.f1, "iou": m.iou}

    common = {
        "n_samples": prep.n_samples,
        "n_train": int(prep.train.shape[0]),
        "n_holdout": int(prep.hold.shape[0]),
        "n_optimiser": int(prep.opt.shape[0]),
        "precision_weight": weight,
        "method": "mvee+core seed, L-BFGS on sigmoid-relaxed weighted F-score",
    }
    fit_block = {
        **block(metrics),
        **common,
        "fit_time_s": fit_time,
        "single": block(single_metrics),
    }
    single_block = {**block(single_metrics), **common, "fit_time_s": fit_time}
    samp = dict(sampling)
    shell = DualEllipsoidShell(
        outer, inner, mu_threshold, robot, arm_base_frame, ee_frame, fit_block, samp
    )
    single = DualEllipsoidShell(
        single_outer, None, mu_threshold, robot, arm_base_frame, ee_frame, single_block, samp
    )
    return ShellFit(
        shell,
        single,
        metrics,
        single_metrics,
        fit_time,
        train_metrics,
        int(prep.opt.shape[0]),
        dict(details),
    )


def precision_recall_curve(
    positions: ArrayLike,
    mu: ArrayLike,
    mu_threshold: float,
    weights: Sequence[float],
    *,
    holdout_fraction: float = 0.2,
    seed: int | np.random.Generator = 0,
    alphas: Sequence[float] = DEFAULT_ALPHAS,
    max_optimiser_samples: int = 12000,
    max_iter: int = 150,
) -> list[tuple[float, FitMetrics]]:
    """Hold-out metrics of the dual shell fitted at each precision weight (one shared split).

    Args:
        positions: ``(N, 3)`` positions in the arm-base frame [m].
        mu: ``(N,)`` scores in [0, 1].
        mu_threshold: mu_th in (0, 1].
        weights: Precision weights in (0, 1).
        holdout_fraction: As in :func:`fit_shell`.
        seed: As in :func:`fit_shell`; the split and seeds are shared by every weight.
        alphas: As in :func:`fit_shell`.
        max_optimiser_samples: As in :func:`fit_shell`.
        max_iter: As in :func:`fit_shell`.

    Returns:
        ``[(weight, metrics), ...]`` in the order given.

    Raises:
        AnchorValueError: As :func:`fit_shell`, or an empty ``weights``.
    """
    ws = [_check_weight(w) for w in weights]
    if not ws:
        raise AnchorValueError("weights is empty; pass e.g. [0.5, 0.7, 0.9]")
    alphas_t = _validate_alphas(alphas)
    out = []
    with _one_blas_thread():
        prep = _prepare(positions, mu, mu_threshold, holdout_fraction, seed, max_optimiser_samples)
        fits = [_fit_prepared(prep, w, alphas_t, max_iter)[1] for w in ws]
    for w, dual_c in zip(ws, fits, strict=True):
        outer = _ellipsoid(dual_c.theta[:_N_PARAMS], prep.mean, prep.scale)
        inner = _inner_or_none(dual_c, prep)
        shell = DualEllipsoidShell(outer, inner, float(mu_threshold))
        out.append((w, evaluate_shell(shell, prep.hold, prep.hold_y)))
    return out
