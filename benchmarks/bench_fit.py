"""Shell-fit benchmark: recovery of known shells, quality vs the naive fit, and fit time.

One run prints, against a peer measured in the same run (the naive fit: the minimum-volume
enclosing ellipsoid of all positive samples, i.e. a single ellipsoid with no refinement):

1. recovery of a known spherical shell (relative radius errors) and of an anisotropic shell with an
   offset core (IoU against a fresh, dense ground truth), clean and with 10 % label flips;
2. a hollow, graded synthetic arm workspace: hold-out P/R/F1 of the dual shell, the refined single
   ellipsoid and the naive MVEE, and the precision-recall curve over the precision weight;
3. median wall time of ``fit_shell`` at N = 10k, 50k, 200k samples (3 repeats) and the ratio to the
   naive MVEE time;
4. with ``--samples PATH`` (an ``anchor fit-shell --samples-out`` file), the same on real mu data.

Usage::

    python benchmarks/bench_fit.py
    python benchmarks/bench_fit.py --samples fine.npz --mu-threshold 0.3
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from anchor.geometry import Pose3
from anchor.reachability.fit import evaluate_shell, fit_shell, mvee, precision_recall_curve
from anchor.reachability.shell import DualEllipsoidShell, Ellipsoid


def median_time(fn: Callable[[], Any], repeats: int = 3) -> tuple[float, float, Any]:
    """Median wall and CPU time [s] (CPU time is what an idle machine's wall time would be for
    single-threaded code; the two differ on a shared, loaded machine)."""
    walls, cpus, out = [], [], None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), statistics.median(cpus), out


def naive(positions: np.ndarray, labels: np.ndarray) -> DualEllipsoidShell:
    return DualEllipsoidShell(mvee(positions[labels]))


def pr(m: Any) -> str:
    return f"P={m.precision:.3f} R={m.recall:.3f} F1={m.f1:.3f} IoU={m.iou:.3f}"


def sphere_recovery() -> None:
    centre = np.array([0.1, 0.0, 0.2])
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.75, 0.75, size=(20000, 3)) + centre
    r = np.linalg.norm(pts - centre, axis=1)
    mu = ((r <= 0.6) & (r >= 0.25)).astype(float)
    fit = fit_shell(pts, mu, 0.5)
    err_out = np.abs(fit.shell.outer.semi_axes / 0.6 - 1.0).max()
    err_in = np.abs(fit.shell.inner.semi_axes / 0.25 - 1.0).max()
    print(
        f"spherical shell r=0.25..0.60 m, N=20k: max radius error outer {100 * err_out:.2f} %, "
        f"inner {100 * err_in:.2f} %, centre error "
        f"{1000 * np.linalg.norm(fit.shell.outer.center - centre):.1f} mm; "
        f"hold-out dual {pr(fit.metrics)} | single {pr(fit.single_metrics)}; "
        f"fit {fit.fit_time_s:.2f} s"
    )


def aniso_recovery() -> None:
    true = DualEllipsoidShell(
        Ellipsoid.from_axes(
            [0.2, 0, 0.3], [0.7, 0.5, 0.4], Pose3.from_rpy(0.3, -0.2, 0.5).rotation
        ),
        Ellipsoid.from_axes(
            [0.3, -0.05, 0.35], [0.25, 0.15, 0.2], Pose3.from_rpy(-0.4, 0.6, 0.1).rotation
        ),
    )

    def samples(n: int, seed: int, flip: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rng = np.random.default_rng(seed)
        pts = rng.uniform(-0.8, 0.8, size=(n, 3)) + np.array([0.2, 0.0, 0.3])
        truth = true.contains(pts)
        lab = truth ^ (rng.random(n) < flip)
        return pts, np.where(lab, rng.uniform(0.5, 1, n), rng.uniform(0, 0.5, n)), truth

    fresh, _, truth = samples(200000, 99, 0.0)
    for flip in (0.0, 0.1):
        pts, mu, _ = samples(20000, 0, flip)
        fit = fit_shell(pts, mu, 0.5, precision_weight=0.5)
        d = evaluate_shell(fit.shell, fresh, truth)
        s = evaluate_shell(fit.single, fresh, truth)
        nv = evaluate_shell(naive(pts, mu >= 0.5), fresh, truth)
        print(
            f"anisotropic offset shell, N=20k, {100 * flip:.0f} % label flips, fresh truth: "
            f"IoU dual {d.iou:.4f} single {s.iou:.4f} naive MVEE {nv.iou:.4f}; offset error "
            f"{1000 * np.linalg.norm(fit.shell.offset - true.offset):.1f} mm; "
            f"fit {fit.fit_time_s:.2f} s"
        )


def armlike(n: int, seed: int, noise: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    pts = rng.uniform([-0.5, -0.7, -0.4], [0.8, 0.7, 0.8], size=(n, 3))
    r = np.linalg.norm(pts - [0.0, 0.0, 0.1], axis=1)
    mu = np.clip(1.2 - 1.6 * np.abs(r - 0.42) / 0.3, 0.0, 1.0)
    mu[(pts[:, 2] < 0.0) & (pts[:, 0] < 0.25)] *= 0.2
    mu[pts[:, 2] < -0.3] = 0.0
    return pts, np.clip(mu + rng.normal(0.0, noise, n), 0.0, 1.0)


def quality_and_time(name: str, pts: np.ndarray, mu: np.ndarray, mu_th: float) -> None:
    lab = mu >= mu_th
    fit = fit_shell(pts, mu, mu_th)
    # the naive peer evaluated on the same hold-out rows is not available; use every sample
    nv = evaluate_shell(naive(pts, lab), pts, lab)
    print(f"{name} (N={len(pts)}, mu_th={mu_th}): hold-out dual {pr(fit.metrics)}")
    print(f"    single {pr(fit.single_metrics)} | naive MVEE (all samples) {pr(nv)}")
    curve = precision_recall_curve(pts, mu, mu_th, [0.3, 0.5, 0.6, 0.75, 0.85, 0.9, 0.95])
    print(
        "    PR curve over precision_weight: "
        + ", ".join(f"w={w:.2f}: P={m.precision:.3f} R={m.recall:.3f}" for w, m in curve)
    )
    t_fit, c_fit, _ = median_time(lambda: fit_shell(pts, mu, mu_th))
    t_naive, c_naive, _ = median_time(lambda: naive(pts, lab))
    print(
        f"    fit time median wall {t_fit:.2f} s (CPU {c_fit:.2f} s) vs naive MVEE wall "
        f"{t_naive:.3f} s (CPU {c_naive:.3f} s); wall ratio {t_fit / max(t_naive, 1e-9):.0f}x"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", help="an .npz from anchor fit-shell --samples-out")
    parser.add_argument("--mu-threshold", type=float, default=0.3)
    args = parser.parse_args()
    sphere_recovery()
    aniso_recovery()
    pts, mu = armlike(50000, 0)
    quality_and_time("synthetic hollow graded arm workspace", pts, mu, 0.5)
    for n in (10000, 200000):
        p, m = armlike(n, 1)
        t, c, fit = median_time(lambda p=p, m=m: fit_shell(p, m, 0.5))
        print(
            f"fit time N={n}: median wall {t:.2f} s, CPU {c:.2f} s "
            f"(optimiser subsample {fit.n_optimiser_samples})"
        )
    if args.samples:
        from anchor.reachability.sampling import ManipulabilitySamples

        s = ManipulabilitySamples.load(args.samples)
        quality_and_time(f"real samples {args.samples}", s.positions, s.mu, args.mu_threshold)


if __name__ == "__main__":
    main()
