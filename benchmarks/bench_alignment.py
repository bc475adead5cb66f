"""Benchmark: two-stage base-pose refinement vs pyswarms, scipy DE and an exhaustive SE(2) grid.

Run:  OPENBLAS_NUM_THREADS=1 python benchmarks/bench_alignment.py [--scenes 100] [--sizes 1000 5000 20000]

All methods minimise the same objective J (``anchor.alignment.build_objective``, Eqs. 7-10 plus
the reach term) on the same seeded cluttered scenes, and every final pose is re-scored on the
float64 full-resolution objective F (the cloud cropped to the reach annulus, which changes J by
< 1e-5). Methods:

* ``anchor``: ``BasePoseRefiner.refine`` with the defaults (float32 fused kernel; stage 1
  256 x 6 on the annulus crop merged into 0.3 m voxels / 0.15 m floor cells, 16 personal bests
  re-ranked on the full cloud, stage 2 8 x 4 in a +-15 cm / +-10 deg window on the full cloud);
* ``anchor64``: the same with the float64 kernel (shows what float32 buys);
* ``pyswarms``: ``pyswarms.single.GlobalBestPSO`` on F (float32 kernel, Cartesian box
  [t +- r_max]^2 x [-pi, pi]), 40 particles, constriction settings w 0.7298, c1 = c2 1.49618;
* ``de``: ``scipy.optimize.differential_evolution`` on F (same box), vectorised, popsize 15,
  no polish (it may stop before its budget on its own tolerance);
* each peer runs twice: with anchor's evaluation budget (``@matched`` =
  ``RefinerConfig.max_evaluations``, swarms + re-ranking + final scoring) and with the issue's
  40 x 100 budget (``@4000``). Every method calls the same cost code
  (``Objective.evaluator()``, the fused kernel with reused buffers); anchor's advantage at a
  matched budget is that most of its evaluations run on the merged cloud (the summary prints
  the point pairs per evaluation of both).
* ``grid``: the oracle, an exhaustive 5 cm x 5 deg grid over the same box, evaluated exactly in
  float64 by branch and bound: J >= w_a J_align + w_r J_reach (both point-free), so grid poses
  are evaluated in chunks in increasing order of that bound until the bound exceeds the best cost
  found. The result is the exact grid minimum at a fraction of the full grid's cost.

A method *hits* a scene when its cost is within 1 % of the grid optimum's (or below it), or its pose
is within 5 cm and 5 deg of the grid argmin. Timings include building the objective(s). The
machine's 2 cores are shared with other jobs, so absolute timings are pessimistic; ratios are
measured in the same run. BLAS is pinned to one thread for all methods.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import logging
import math
import statistics
import sys
import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import differential_evolution

from anchor.alignment import BasePoseRefiner, CropRegion, Objective, RefinerConfig, reach_annulus
from anchor.errors import require
from anchor.geometry import Pose2, Pose3
from anchor.reachability.shell import DualEllipsoidShell, Ellipsoid

MOUNT = Pose3.from_translation([0.0, 0.0, 0.35])
R_B = 0.40
SHELL = DualEllipsoidShell(
    Ellipsoid.from_axes([0.2, 0.0, 0.1], [0.75, 0.65, 0.7]), Ellipsoid.sphere([0.0, 0.0, 0.1], 0.28)
)


# ----------------------------------------------------------------------------- scenes
@dataclass
class Scene:
    cloud: np.ndarray
    target: np.ndarray
    approach: np.ndarray
    target_points: np.ndarray
    start: Pose2


def _box_surface(rng, lo, hi, n):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    ext = np.maximum(hi - lo, 1e-6)
    areas = np.array([ext[1] * ext[2]] * 2 + [ext[0] * ext[2]] * 2 + [ext[0] * ext[1]] * 2)
    face = rng.choice(6, size=n, p=areas / areas.sum())
    p = lo + rng.random((n, 3)) * ext
    axis, side = face // 2, face % 2
    p[np.arange(n), axis] = np.where(side == 1, hi[axis], lo[axis])
    return p


def _area(lo, hi):
    e = np.asarray(hi, float) - np.asarray(lo, float)
    return 2 * (e[0] * e[1] + e[1] * e[2] + e[0] * e[2])


def make_scene(seed: int, n_points: int) -> Scene:
    """A room with walls, a table with the target near one edge, and floor clutter."""
    geo = np.random.default_rng(seed)
    half = geo.uniform(1.6, 2.2)
    sx, sy, h = geo.uniform(0.6, 1.4), geo.uniform(0.5, 0.9), geo.uniform(0.55, 0.85)
    cx, cy = geo.uniform(-half + 1.2, half - 1.2, 2)
    boxes = [
        ([cx - sx / 2, cy - sy / 2, h - 0.03], [cx + sx / 2, cy + sy / 2, h]),  # table top
    ]
    for ex in (-1, 1):
        for ey in (-1, 1):
            lx, ly = cx + ex * (sx / 2 - 0.03), cy + ey * (sy / 2 - 0.03)
            boxes.append(([lx - 0.02, ly - 0.02, 0.0], [lx + 0.02, ly + 0.02, h - 0.03]))
    walls = [
        ([-half, -half, 0], [half, -half + 0.05, 1.2]),
        ([-half, half - 0.05, 0], [half, half, 1.2]),
        ([-half, -half, 0], [-half + 0.05, half, 1.2]),
        ([half - 0.05, -half, 0], [half, half, 1.2]),
    ]
    for k in geo.choice(4, size=2, replace=False):  # the camera sees two walls of the room
        boxes.append(walls[int(k)])
    # Target near a random edge of the table top.
    edge = int(geo.integers(4))
    inset = geo.uniform(0.05, 0.2)
    normals = [np.array([1.0, 0]), np.array([-1.0, 0]), np.array([0, 1.0]), np.array([0, -1.0])]
    n_in = normals[edge]  # inward normal of the chosen edge
    if edge in (0, 1):
        ex_ = cx - n_in[0] * sx / 2
        pos = np.array([ex_ + n_in[0] * inset, cy + geo.uniform(-1, 1) * (sy / 2 - 0.1)])
    else:
        ey_ = cy - n_in[1] * sy / 2
        pos = np.array([cx + geo.uniform(-1, 1) * (sx / 2 - 0.1), ey_ + n_in[1] * inset])
    target = np.array([pos[0], pos[1], h + 0.05])
    half_ext = np.array([0.03, 0.03, 0.05])
    t_lo, t_hi = target - half_ext, target + half_ext
    ang = math.atan2(n_in[1], n_in[0]) + geo.uniform(-0.45, 0.45)
    approach = np.array([math.cos(ang), math.sin(ang), -geo.uniform(0.0, 0.5)])
    # Clutter on the floor (not on the table, not on the target).
    for _ in range(int(geo.integers(3, 9))):
        w, d, z = geo.uniform(0.2, 0.5), geo.uniform(0.2, 0.5), geo.uniform(0.3, 1.0)
        px, py = geo.uniform(-half + 0.3, half - 0.3, 2)
        if abs(px - cx) < sx / 2 + w / 2 and abs(py - cy) < sy / 2 + d / 2:
            continue
        boxes.append(([px - w / 2, py - d / 2, 0.0], [px + w / 2, py + d / 2, z]))
    # Points: 25 % floor, 3 % target, the rest by surface area.
    rng = np.random.default_rng(seed * 7919 + n_points)
    n_floor, n_target = n_points // 4, max(n_points * 3 // 100, 8)
    n_rest = n_points - n_floor - n_target
    areas = np.array([_area(lo, hi) for lo, hi in boxes])
    counts = rng.multinomial(n_rest, areas / areas.sum())
    parts = [_box_surface(rng, lo, hi, int(k)) for (lo, hi), k in zip(boxes, counts, strict=True)]
    parts.append(np.column_stack([rng.uniform(-half, half, (n_floor, 2)), np.zeros(n_floor)]))
    target_pts = _box_surface(rng, t_lo, t_hi, n_target)
    parts.append(target_pts)
    cloud = np.vstack(parts) + rng.normal(0.0, 0.005, (n_points, 3))
    target_pts = cloud[-n_target:]
    # Rotate the whole scene by a random yaw.
    yaw = geo.uniform(-math.pi, math.pi)
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    start_xy = target[:2] - 0.9 * n_in
    start = Pose2(*(R[:2, :2] @ start_xy), math.atan2(n_in[1], n_in[0]) + yaw)
    return Scene(cloud @ R.T, R @ target, R @ approach, target_pts @ R.T, start)


# ----------------------------------------------------------------------------- methods
def full_objective(ref: BasePoseRefiner, sc: Scene, dtype: str) -> tuple[Objective, float]:
    ann = reach_annulus(ref.shell, ref.T_base_armbase, float(sc.target[2]))
    assert ann is not None
    obj = ref.build_objective(
        sc.target,
        sc.approach,
        sc.cloud,
        target_points_world=sc.target_points,
        region=CropRegion((float(sc.target[0]), float(sc.target[1])), ann.r_max_m),
        dtype=dtype,
    )
    return obj, ann.r_max_m


def box_bounds(sc: Scene, r_max: float) -> tuple[np.ndarray, np.ndarray]:
    lo = np.array([sc.target[0] - r_max, sc.target[1] - r_max, -math.pi])
    hi = np.array([sc.target[0] + r_max, sc.target[1] + r_max, math.pi])
    return lo, hi


def run_pyswarms(ref, sc, budget, seed):
    ps = require("pyswarms", "bench")
    t0 = time.perf_counter()
    obj, r_max = full_objective(ref, sc, "float32")
    lo, hi = box_bounds(sc, r_max)
    iters = max(budget // 40, 1)  # pyswarms evaluates 40 particles per iteration
    np.random.seed(seed)  # noqa: NPY002 - pyswarms draws from numpy's global generator
    opt = ps.single.GlobalBestPSO(
        n_particles=40,
        dimensions=3,
        options={"c1": 1.49618, "c2": 1.49618, "w": 0.7298},
        bounds=(lo, hi),
    )
    _, x = opt.optimize(obj.evaluator(), iters=iters, verbose=False)
    return np.asarray(x), time.perf_counter() - t0, 40 * iters


def run_de(ref, sc, budget, seed):
    t0 = time.perf_counter()
    obj, r_max = full_objective(ref, sc, "float32")
    lo, hi = box_bounds(sc, r_max)
    pop = 15 * 3
    count = [0]
    cost = obj.evaluator()

    def f(X):
        count[0] += X.shape[1]
        return cost(np.ascontiguousarray(X.T))

    res = differential_evolution(
        f,
        list(zip(lo, hi, strict=True)),
        popsize=15,
        maxiter=max(budget // pop - 1, 1),
        seed=seed,
        polish=False,
        vectorized=True,
        updating="deferred",
    )
    return np.asarray(res.x), time.perf_counter() - t0, count[0]


def run_grid(ref, sc, chunk=2048):
    """Exact 5 cm x 5 deg grid minimum by branch and bound on the point-free lower bound."""
    t0 = time.perf_counter()
    obj, r_max = full_objective(ref, sc, "float64")
    xs = np.arange(sc.target[0] - r_max, sc.target[0] + r_max + 1e-9, 0.05)
    ys = np.arange(sc.target[1] - r_max, sc.target[1] + r_max + 1e-9, 0.05)
    ths = np.deg2rad(np.arange(-180.0, 180.0, 5.0))
    X = np.stack(np.meshgrid(xs, ys, ths, indexing="ij"), axis=-1).reshape(-1, 3)
    w_a, _, _, w_r = obj.weights
    zero = obj.with_dtype("float64")
    terms_free = _point_free_terms(zero, X)
    lb = w_a * terms_free[0] + w_r * terms_free[1]
    order = np.argsort(lb, kind="stable")
    best_c, best_x, evaluated = math.inf, X[order[0]], 0
    for start in range(0, order.size, chunk):
        idx = order[start : start + chunk]
        if lb[idx[0]] >= best_c:
            break
        cost = obj(X[idx])
        evaluated += idx.size
        k = int(np.argmin(cost))
        if cost[k] < best_c:
            best_c, best_x = float(cost[k]), X[idx[k]]
    return best_x, best_c, time.perf_counter() - t0, evaluated, X.shape[0]


def _point_free_terms(obj: Objective, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    out_a, out_r = [], []
    for start in range(0, X.shape[0], 65536):
        part = X[start : start + 65536]
        coefs = obj._coefficients(part)
        out_a.append(obj._align(part))
        out_r.append(obj._reach(coefs))
    return np.concatenate(out_a), np.concatenate(out_r)


METHODS = ("anchor", "anchor64", "pyswarms@matched", "de@matched", "pyswarms@4000", "de@4000")


def angle_diff(a, b):
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


# ----------------------------------------------------------------------------- main
def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenes", type=int, default=100)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 5000, 20000])
    parser.add_argument(
        "--grid-scenes-20k",
        type=int,
        default=None,
        help="run the grid oracle (and so hit rates) on only this many 20k scenes",
    )
    parser.add_argument("--json", type=str, default=None, help="also write raw results here")
    args = parser.parse_args(argv)
    logging.getLogger("pyswarms").setLevel(logging.ERROR)
    require("pyswarms", "bench")

    cfg = RefinerConfig()
    ref32 = BasePoseRefiner(SHELL, MOUNT, R_B, cfg)
    ref64 = BasePoseRefiner(SHELL, MOUNT, R_B, RefinerConfig(dtype="float64"))
    budget = cfg.max_evaluations
    print(f"# anchor budget (max particle evaluations) = {budget}; peers matched to it")
    print(
        f"# threads: OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}, "
        f"cores={os.cpu_count()} (shared with other jobs: timings are pessimistic)"
    )
    report = {}
    for n in args.sizes:
        rows = []
        n_grid = args.scenes
        if n >= 20000 and args.grid_scenes_20k is not None:
            n_grid = min(args.grid_scenes_20k, args.scenes)
        for i in range(args.scenes):
            sc = make_scene(1000 + i, n)
            row = {"scene": i}
            r = ref32.refine(
                sc.target,
                sc.approach,
                sc.cloud,
                sc.start,
                target_points_world=sc.target_points,
                seed=i,
            )
            row["anchor"] = (r.pose.as_array(), r.time_s, r.evaluations, r.feasible)
            # Point pairs of the swarms plus the re-ranking and scoring on the full cloud.
            n_full = r.stages[1].n_shell_points + r.stages[1].n_chassis_points
            swarm_evals = sum(s.evaluations for s in r.stages)
            row["anchor_pairs"] = (
                sum(s.evaluations * (s.n_shell_points + s.n_chassis_points) for s in r.stages)
                + (r.evaluations - swarm_evals) * n_full
            )
            if n == 5000 or len(args.sizes) == 1:
                r64 = ref64.refine(
                    sc.target,
                    sc.approach,
                    sc.cloud,
                    sc.start,
                    target_points_world=sc.target_points,
                    seed=i,
                )
                row["anchor64"] = (r64.pose.as_array(), r64.time_s, r64.evaluations, r64.feasible)
            for tag, b in (("matched", budget), ("4000", 4000)):
                x, t, ev = run_pyswarms(ref32, sc, b, i)
                row[f"pyswarms@{tag}"] = (x, t, ev, None)
                x, t, ev = run_de(ref32, sc, b, i)
                row[f"de@{tag}"] = (x, t, ev, None)
            exact, r_max = full_objective(ref32, sc, "float64")
            row["n_full_points"] = exact.n_shell_points + exact.n_chassis_points
            lo, hi = box_bounds(sc, r_max)
            probe = lo + np.random.default_rng(i).random((256, 3)) * (hi - lo)
            c64 = exact(probe)
            row["f32_abs_err"] = float(np.max(np.abs(exact.with_dtype("float32")(probe) - c64)))
            row["f32_rel_err"] = float(
                np.max(np.abs(exact.with_dtype("float32")(probe) - c64) / np.maximum(c64, 1e-3))
            )
            if i < n_grid:
                gx, gc, gt, gev, gsize = run_grid(ref32, sc)
                row["grid"] = (gx, gt, gev, gsize, gc)
            for key in METHODS:
                if key in row:
                    x = row[key][0]
                    c = float(exact(np.asarray(x)[None, :])[0])
                    feas = (
                        bool(exact.target_in_shell(x[None, :])[0])
                        and int(exact.footprint_hits(x[None, :])[0]) == 0
                    )
                    row[key + "_cost"] = c
                    row[key + "_feasible"] = feas
                    if "grid" in row:
                        gx, gc = row["grid"][0], row["grid"][4]
                        close = (
                            math.hypot(x[0] - gx[0], x[1] - gx[1]) <= 0.05 + 1e-9
                            and angle_diff(x[2], gx[2]) <= math.radians(5) + 1e-9
                        )
                        row[key + "_hit"] = bool(c <= gc + 0.01 * abs(gc) or close)
            rows.append(row)
            if (i + 1) % 10 == 0:
                print(f"  n={n}: {i + 1}/{args.scenes} scenes", file=sys.stderr, flush=True)
        report[n] = summarise(n, rows, budget)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(report, fh, indent=2)
    return 0


def summarise(n, rows, budget):
    out = {}
    med = statistics.median
    print(
        f"\n## {n} raw points, {len(rows)} scenes "
        f"(grid oracle on {sum('grid' in r for r in rows)}); "
        f"median full-resolution points after the annulus crop: "
        f"{med(r['n_full_points'] for r in rows):.0f}"
    )
    print("| method | median time [ms] | x anchor | hit rate | feasible | median evals |")
    print("|---|---|---|---|---|---|")
    t_anchor = med(r["anchor"][1] for r in rows)
    for key in METHODS:
        sub = [r for r in rows if key in r]
        if not sub:
            continue
        t = med(r[key][1] for r in sub)
        hits = [r[key + "_hit"] for r in sub if key + "_hit" in r]
        hit = 100.0 * sum(hits) / len(hits) if hits else float("nan")
        feas = 100.0 * sum(r[key + "_feasible"] for r in sub) / len(sub)
        ev = med(r[key][2] for r in sub)
        out[key] = {"median_ms": 1e3 * t, "hit_rate": hit, "feasible": feas, "evals": ev}
        print(
            f"| {key} | {1e3 * t:.1f} | {t / t_anchor:.2f} | {hit:.1f} % | {feas:.0f} % "
            f"| {ev:.0f} |"
        )
    grid = [r["grid"] for r in rows if "grid" in r]
    if grid:
        gt = med(g[1] for g in grid)
        frac = med(g[2] / g[3] for g in grid)
        out["grid"] = {"median_ms": 1e3 * gt, "evaluated_fraction": frac, "grid_size": grid[0][3]}
        print(
            f"| grid (oracle, B&B) | {1e3 * gt:.0f} | {gt / t_anchor:.1f} | 100 % (def.) | - "
            f"| {med(g[2] for g in grid):.0f} of {grid[0][3]} |"
        )
    print(
        f"float32 vs float64 kernel, 256 random poses per scene: max |dJ| median "
        f"{med(r['f32_abs_err'] for r in rows):.2e}, worst {max(r['f32_abs_err'] for r in rows):.2e}"
        f"; worst relative {max(r['f32_rel_err'] for r in rows):.2e}"
    )
    out["f32_abs_err_max"] = max(r["f32_abs_err"] for r in rows)
    pairs = med(r["anchor_pairs"] for r in rows)
    floor_ms = pairs * 1e-9 * 1e3
    per_eval = med(r["anchor_pairs"] / max(r["anchor"][2], 1) for r in rows)
    print(
        f"point pairs per evaluation: anchor {per_eval:.0f} (median over its stages), "
        f"full-resolution objective (peers) {med(r['n_full_points'] for r in rows):.0f}"
    )
    out["pairs_per_eval_anchor"] = per_eval
    print(
        f"anchor: median point-particle pairs {pairs:.3g}; at 1 ns/pair the floor is "
        f"{floor_ms:.1f} ms -> measured/floor = {1e3 * t_anchor / floor_ms:.1f}x; "
        f"vs the issue's 5-10 ms floor: {1e3 * t_anchor / 5:.1f}x-{1e3 * t_anchor / 10:.1f}x"
    )
    out["floor_ms"] = floor_ms
    for key in METHODS[2:]:
        ratio = out["anchor"]["median_ms"] / out[key]["median_ms"]
        out[f"ratio_{key}"] = ratio
        print(f"anchor / {key} median time = {ratio:.3f}")
    return out


if __name__ == "__main__":
    raise SystemExit(main())
