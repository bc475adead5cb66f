"""Benchmark: base-pose refinement vs pyswarms, scipy DE, the naive endpoint and an SE(2) grid.

Run:  OPENBLAS_NUM_THREADS=1 python benchmarks/bench_alignment.py [--scenes 100] [--sizes 1000 5000 20000]
      [--families synthetic | robot | table_edge table_corner narrow_gap shelf chairs]
      [--first-seed 1000] [--lattice 0] [--speed-only]

Scene families (``alignment_scenes.py``, deterministic per seed): ``synthetic`` (a synthetic
dual-ellipsoid shell, a 0.40 m disc footprint; a room, a table, floor clutter) and the families on
the robot the library ships (``robot``: the Go2/ARX shell ``shell.json``, its mount and its
``FootprintBox`` x -0.38 ... 0.34 m, y +-0.165 m): tables at 0.40-0.72 m with the target near an
edge or a corner, a chair and a wall; narrow gaps of 0.6-0.8 m between cabinets; open shelves;
tables with chairs around them.

All methods minimise the same objective J (``anchor.alignment.build_objective``, Eqs. 7-10 plus
the reach term) on the same scenes, and every final pose is re-scored on the float64
full-resolution objective F (the cloud cropped to the reach annulus, which changes J by < 1e-5).
Methods:

* ``anchor``: ``BasePoseRefiner.refine`` with the defaults (float32 fused kernel; a 4 x 16 x 4
  polar lattice of the annulus whose 64 best poses are among stage 1's starts; stage 1
  256 x 6 on the annulus crop merged into 0.4 m voxels / 0.15 m floor cells, 16 personal bests
  re-ranked on the full cloud, stage 2 8 x 4 in a +-15 cm / +-10 deg window on the full cloud
  and a 6-round compass polish of its best; the search region's 5 cm x 5 deg grid when the
  swarms find no feasible pose);
* ``anchor64``: the same with the float64 kernel (synthetic family);
* ``anchor-numba``: the same with ``RefinerConfig(backend="numba")`` (the ``fast`` extra: the
  kernel, and stage 1, the re-ranking, stage 2 and the polish as one compiled call); reported beside the numpy path with
  how many scenes give the same pose (within 1e-6 m / 1e-6 rad) and feasibility, and the time
  of its first call (numba's compilation, or the load of its on-disk cache);
* ``anchor-numba-lattice<n>``: ``anchor-numba`` with ``stage1_lattice = n`` (``--lattice``,
  default 0: random stage-1 starts only, the default until 2026-12-20; the default is now 4);
* ``pyswarms``: ``pyswarms.single.GlobalBestPSO`` on F (float32 kernel, Cartesian box
  [t +- r_max]^2 x [-pi, pi]), 40 particles, constriction settings w 0.7298, c1 = c2 1.49618;
* ``de``: ``scipy.optimize.differential_evolution`` on F (same box), vectorised, popsize 15,
  no polish (it may stop before its budget on its own tolerance);
* each peer runs with anchor's evaluation budget (``@matched`` =
  ``RefinerConfig.max_evaluations``: swarms + re-ranking + final scoring) and, in the synthetic
  family, with the 40 x 100 budget (``@4000``); all call the same cost code
  (``Objective.evaluator()``, the fused kernel with reused buffers);
* ``naive`` (robot families): the navigation endpoint ``standoff_m`` = 0.55 m from the target
  towards the start pose, facing the target (``anchor.primitives.align.naive_endpoint``);
* ``grid``: the oracle, an exhaustive 5 cm x 5 deg grid over the same box, evaluated exactly in
  float64 by branch and bound: J >= w_a J_align + w_r J_reach (both point-free), so grid poses
  are evaluated in chunks in increasing order of that bound until the bound exceeds the best cost
  found. The result is the exact grid minimum of J (feasible or not).

Metrics: a method *hits* a scene when its cost is within 1 % of the grid optimum's (or below it),
or its pose is within 5 cm and 5 deg of the grid argmin. *Feasible*: the target in the shell and
no cloud point in the (checked) footprint. *Recall*: feasible poses over the scenes where the grid
(``BasePoseRefiner.grid_search``) has a feasible pose. *Feasible-optimal hits*: over those scenes,
a feasible pose within 1 % of the cheapest feasible grid pose's cost (or 5 cm / 5 deg of it).
*Operable* (robot families, ``alignment_operability.py``): by the scene's boxes, not the cloud,
the footprint box is clear and the X5 arm model has a collision-checked IK solution to the target
for one of six approach directions with its joint chain 4 cm clear of the scene.

``--speed-only``: only anchor (numpy), the anchor-numba rows and pyswarms@matched, no oracle
and no quality columns: medians and ratios of wall time and of the process's CPU time
(``time.process_time``, which a preempted process does not accumulate, so it stays comparable
on a loaded machine), and the numba path's pose agreement.

Timings include building the objective(s). The machine's 2 cores are shared with other jobs, so
absolute timings are pessimistic; ratios are measured in the same run. BLAS is pinned to one
thread for all methods.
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

import numpy as np
from alignment_scenes import (
    FAMILIES,
    ROBOT_FAMILIES,
    Scene,
    make_scene,
    scene_refiner,
)
from scipy.optimize import differential_evolution

from anchor.alignment import BasePoseRefiner, Objective, RefinerConfig, reach_annulus
from anchor.alignment.backend import numba_available
from anchor.errors import require
from anchor.geometry import Pose2
from anchor.primitives.align import naive_endpoint


# ----------------------------------------------------------------------------- methods
def full_objective(ref: BasePoseRefiner, sc: Scene, dtype: str) -> tuple[Objective, float]:
    obj, ann = sc.objective(ref, dtype)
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
ROBOT_METHODS = ("anchor", "pyswarms@matched", "de@matched", "naive")
NUMBA_METHODS = ("anchor-numba",)
"""Added to both lists when numba is installed (``pip install 'anchor-robotics[fast]'``), with
the ``--lattice`` variant."""
STANDOFF_M = 0.55
"""The naive endpoint's standoff [m] (``PrimitiveConfig.standoff_m``)."""


def angle_diff(a, b):
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


# ----------------------------------------------------------------------------- main
def run_scene(ref, ref64, sc, i, budget, methods, operability, oracle=True, variants=None):
    """One scene: every method's pose, time and evaluations, then the float64 verdicts.

    ``oracle=False`` skips the unconstrained grid minimum of J (no ``_hit`` entries; the
    feasible-optimal hits against ``grid_search`` remain). ``variants``: more refiners by
    method name (``anchor-numba``, ...), run like ``anchor``.
    """
    row = {"scene": i}
    if reach_annulus(ref.shell, ref.T_base_armbase, float(sc.target[2])) is None:
        return None  # no chassis pose reaches the target's height: nothing to compare
    r = sc.refine(ref, seed=i)
    row["anchor"] = (r.pose.as_array(), r.time_s, r.evaluations, r.feasible)
    row["anchor_stage"] = r.stage
    n_full = r.stages[1].n_shell_points + r.stages[1].n_chassis_points
    swarm_evals = sum(s.evaluations for s in r.stages)
    row["anchor_pairs"] = (
        sum(s.evaluations * (s.n_shell_points + s.n_chassis_points) for s in r.stages)
        + (r.evaluations - swarm_evals) * n_full
    )
    if "anchor64" in methods:
        r64 = sc.refine(ref64, seed=i)
        row["anchor64"] = (r64.pose.as_array(), r64.time_s, r64.evaluations, r64.feasible)
    for key, variant in (variants or {}).items():
        rv = sc.refine(variant, seed=i)
        row[key] = (rv.pose.as_array(), rv.time_s, rv.evaluations, rv.feasible)
        d = np.abs(rv.pose.as_array() - r.pose.as_array())
        d[2] = angle_diff(rv.pose.theta, r.pose.theta)
        row[key + "_vs_numpy"] = (float(d.max()), rv.feasible == r.feasible, rv.stage)
    for tag, b in (("matched", budget), ("4000", 4000)):
        if f"pyswarms@{tag}" in methods:
            x, t, ev = run_pyswarms(ref, sc, b, i)
            row[f"pyswarms@{tag}"] = (x, t, ev, None)
        if f"de@{tag}" in methods:
            x, t, ev = run_de(ref, sc, b, i)
            row[f"de@{tag}"] = (x, t, ev, None)
    if "naive" in methods:
        t0 = time.perf_counter()
        pose = naive_endpoint(sc.target[:2], sc.start.xy, STANDOFF_M)
        row["naive"] = (pose.as_array(), time.perf_counter() - t0, 0, None)
    exact, r_max = full_objective(ref, sc, "float64")
    row["n_full_points"] = exact.n_shell_points + exact.n_chassis_points
    lo, hi = box_bounds(sc, r_max)
    probe = lo + np.random.default_rng(i).random((256, 3)) * (hi - lo)
    c64 = exact(probe)
    c32 = exact.with_dtype("float32")(probe)
    row["f32_abs_err"] = float(np.max(np.abs(c32 - c64)))
    row["f32_rel_err"] = float(np.max(np.abs(c32 - c64) / np.maximum(c64, 1e-3)))
    gx, gc = None, math.inf
    if oracle:
        gx, gc, gt, gev, gsize = run_grid(ref, sc)
        row["grid"] = (gx, gt, gev, gsize, gc)
    found = ref.grid_search(
        sc.target, sc.approach, sc.cloud, target_points_world=sc.target_points, limit=1
    )
    row["grid_feasible"] = found is not None and found.certificate.feasible > 0
    fx = found.poses[0] if row["grid_feasible"] else None
    fc = float(found.costs[0]) if row["grid_feasible"] else math.inf
    for key in methods:
        x = np.asarray(row[key][0])
        c = float(exact(x[None, :])[0])
        feas = (
            bool(exact.target_in_shell(x[None, :])[0])
            and int(exact.footprint_hits(x[None, :])[0]) == 0
        )
        row[key + "_cost"] = c
        row[key + "_feasible"] = feas
        if gx is not None:
            close = (
                math.hypot(x[0] - gx[0], x[1] - gx[1]) <= 0.05 + 1e-9
                and angle_diff(x[2], gx[2]) <= math.radians(5) + 1e-9
            )
            row[key + "_hit"] = bool(c <= gc + 0.01 * abs(gc) or close)
        if fx is not None:  # against the cheapest feasible grid pose, feasible poses only
            near_f = (
                math.hypot(x[0] - fx[0], x[1] - fx[1]) <= 0.05 + 1e-9
                and angle_diff(x[2], fx[2]) <= math.radians(5) + 1e-9
            )
            row[key + "_fhit"] = feas and bool(c <= fc + 0.01 * abs(fc) or near_f)
        if operability is not None:
            row[key + "_operable"], row[key + "_why"] = operability(sc, Pose2.from_array(x))
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenes", type=int, default=100)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 5000, 20000])
    parser.add_argument(
        "--families",
        nargs="+",
        default=["synthetic"],
        help=f"scene families: {', '.join(FAMILIES)}, or 'robot' for all Go2/ARX families",
    )
    parser.add_argument("--json", type=str, default=None, help="also write raw results here")
    parser.add_argument(
        "--first-seed", type=int, default=1000, help="scene seeds first-seed ... (held out: 2000+)"
    )
    parser.add_argument(
        "--lattice",
        type=int,
        default=0,
        help="stage1_lattice of the anchor-numba-lattice<n> variant (the default config has 4)",
    )
    parser.add_argument(
        "--speed-only", action="store_true", help="times and pose agreement only (no oracle)"
    )
    args = parser.parse_args(argv)
    families = []
    for f in args.families:
        families += list(ROBOT_FAMILIES) if f == "robot" else [f]
    for f in families:
        if f not in FAMILIES:
            parser.error(f"unknown family {f!r}; choose from {', '.join(FAMILIES)} or robot")
    logging.getLogger("pyswarms").setLevel(logging.ERROR)
    require("pyswarms", "bench")

    cfg = RefinerConfig()
    budget = cfg.max_evaluations
    print(f"# anchor budget (max particle evaluations) = {budget}; peers matched to it")
    numba_cfgs = {}
    if numba_available():
        import numba

        lat_key = f"anchor-numba-lattice{args.lattice}"
        numba_cfgs = {
            "anchor-numba": RefinerConfig(backend="numba"),
            lat_key: RefinerConfig(backend="numba", stage1_lattice=args.lattice),
        }
        lat = numba_cfgs[lat_key].max_evaluations
        print(
            f"# numba {numba.__version__}; default stage1_lattice = {cfg.stage1_lattice}; "
            f"{lat_key} budget = {lat} (stage1_lattice = {args.lattice}: "
            f"{4 * args.lattice**3} lattice poses)"
        )
    else:
        print("# numba not installed (pip install 'anchor-robotics[fast]'): no anchor-numba rows")
    print(
        f"# threads: OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}, "
        f"cores={os.cpu_count()}, load average {os.getloadavg()[0]:.1f} "
        "(shared with other jobs: timings are pessimistic)"
    )
    report = {}
    robot_rows = []
    if args.speed_only:
        for family in families:
            for n in args.sizes:
                report[f"{family}/{n}"] = speed_only(family, n, args, cfg, numba_cfgs)
        if args.json:
            with open(args.json, "w", encoding="utf-8") as fh:
                json.dump(report, fh, indent=2)
        return 0
    for family in families:
        ref = scene_refiner(family, cfg)
        variants = {k: scene_refiner(family, c) for k, c in numba_cfgs.items()}
        if family == "synthetic":
            ref64 = scene_refiner(family, RefinerConfig(dtype="float64"))
            methods, operability = METHODS, None
        else:
            from alignment_operability import operable

            ref64 = None
            methods, operability = ROBOT_METHODS, operable
        methods = methods + tuple(variants)
        if variants:
            first_call(variants["anchor-numba"], make_scene(args.first_seed, 1000, family))
        for n in args.sizes:
            rows = []
            unreachable = 0
            for i in range(args.scenes):
                sc = make_scene(args.first_seed + i, n, family)
                row = run_scene(ref, ref64, sc, i, budget, methods, operability, variants=variants)
                if row is None:
                    unreachable += 1
                else:
                    rows.append(row)
                if (i + 1) % 10 == 0:
                    print(f"  {family} n={n}: {i + 1}/{args.scenes}", file=sys.stderr, flush=True)
            if unreachable:
                print(f"\n{family}: {unreachable} scene(s) with the target above the shell's reach")
            report[f"{family}/{n}"] = summarise(family, n, rows, methods)
            report[f"{family}/{n}"]["unreachable_scenes"] = unreachable
            if family != "synthetic":
                robot_rows += rows
    if len([f for f in families if f != "synthetic"]) > 1:
        robot_methods = ROBOT_METHODS + tuple(numba_cfgs)
        report["robot/all"] = summarise("all Go2/ARX families", None, robot_rows, robot_methods)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(report, fh, indent=2)
    return 0


def summarise(family, n, rows, methods):
    out = {}
    med = statistics.median
    size = "" if n is None else f", {n} raw points"
    print(
        f"\n## {family}{size}, {len(rows)} scenes; median full-resolution points after the "
        f"annulus crop: {med(r['n_full_points'] for r in rows):.0f}; scenes with a feasible "
        f"grid pose: {sum(r['grid_feasible'] for r in rows)}"
    )
    robot = any("anchor_operable" in r for r in rows)
    extra = " operable | why not (footprint / ik / arm) |" if robot else ""
    print(
        f"| method | median time [ms] | x anchor | hit rate | feasible | recall "
        f"| feasible-optimal hits |{extra}"
    )
    print("|---|---|---|---|---|---|---|" + ("---|---|" if robot else ""))
    t_anchor = med(r["anchor"][1] for r in rows)
    n_feas = sum(r["grid_feasible"] for r in rows)
    for key in methods:
        t = med(r[key][1] for r in rows)
        hit = 100.0 * sum(r[key + "_hit"] for r in rows) / len(rows)
        feas = 100.0 * sum(r[key + "_feasible"] for r in rows) / len(rows)
        rec = (
            100.0 * sum(r[key + "_feasible"] for r in rows if r["grid_feasible"]) / n_feas
            if n_feas
            else float("nan")
        )
        fh = [r[key + "_fhit"] for r in rows if key + "_fhit" in r]
        fhit = 100.0 * sum(fh) / len(fh) if fh else float("nan")
        ev = med(r[key][2] for r in rows)
        out[key] = {
            "median_ms": 1e3 * t,
            "hit_rate": hit,
            "feasible": feas,
            "recall": rec,
            "feasible_optimal_hits": fhit,
            "evals": ev,
        }
        line = f"| {key} | {1e3 * t:.1f} | {t / t_anchor:.2f} | {hit:.1f} % | {feas:.0f} % | {rec:.0f} % | {fhit:.1f} % |"
        if robot:
            op = 100.0 * sum(r[key + "_operable"] for r in rows) / len(rows)
            why = [r[key + "_why"] for r in rows]
            out[key]["operable"] = op
            line += (
                f" {op:.0f} % | {why.count('footprint')} / {why.count('ik')} / "
                f"{why.count('arm clearance')} |"
            )
        print(line)
    grid = [r["grid"] for r in rows]
    gt = med(g[1] for g in grid)
    out["grid"] = {"median_ms": 1e3 * gt, "grid_size": grid[0][3]}
    print(
        f"| grid (oracle, B&B) | {1e3 * gt:.0f} | {gt / t_anchor:.1f} | 100 % (def.) | - | - | - |"
        + (" - | - |" if robot else "")
    )
    stages = [r["anchor_stage"] for r in rows]
    print(
        "anchor's pose came from: "
        + ", ".join(f"{s} {stages.count(s)}" for s in sorted(set(stages)))
    )
    print(
        f"float32 vs float64 kernel, 256 random poses per scene: max |dJ| median "
        f"{med(r['f32_abs_err'] for r in rows):.2e}, worst {max(r['f32_abs_err'] for r in rows):.2e}"
        f"; worst relative {max(r['f32_rel_err'] for r in rows):.2e}"
    )
    pairs = med(r["anchor_pairs"] for r in rows)
    floor_ms = pairs * 1e-9 * 1e3
    per_eval = med(r["anchor_pairs"] / max(r["anchor"][2], 1) for r in rows)
    print(
        f"point pairs per evaluation: anchor {per_eval:.0f} (median over its stages), "
        f"full-resolution objective (peers) {med(r['n_full_points'] for r in rows):.0f}; "
        f"anchor's {pairs:.3g} point-particle pairs are {floor_ms:.2f} ms at 1 ns/pair "
        f"(measured / floor = {1e3 * t_anchor / floor_ms:.1f}x)"
    )
    for key in methods:
        if key.startswith(("pyswarms", "de")):
            ratio = out["anchor"]["median_ms"] / out[key]["median_ms"]
            out[f"ratio_{key}"] = ratio
            print(f"anchor / {key} median time = {ratio:.3f}")
    for key in [k for k in methods if k.startswith("anchor-numba")]:
        for peer in [k for k in methods if k.startswith("pyswarms@matched")]:
            ratio = out[key]["median_ms"] / out[peer]["median_ms"]
            out[f"ratio_{key}_{peer}"] = ratio
            print(f"{key} / {peer} median time = {ratio:.3f}")
        ratio = out[key]["median_ms"] / out["anchor"]["median_ms"]
        print(f"{key} / anchor (numpy) median time = {ratio:.3f}")
        agree = [r[key + "_vs_numpy"] for r in rows]
        same = sum(d <= 1e-6 and f for d, f, _ in agree)
        diffs = sorted(d for d, _, _ in agree if d > 1e-6)
        out[f"{key}_same_pose"] = same
        print(
            f"{key} vs anchor (numpy): same pose (<= 1e-6 m / rad) and feasibility in {same} / "
            f"{len(rows)} scenes; feasibility differs in {sum(not f for _, f, _ in agree)}; "
            f"pose differences > 1e-6: {', '.join(f'{d:.3g}' for d in diffs) or 'none'}"
        )
    return out


def speed_only(family, n, args, cfg, numba_cfgs):
    """Median times of anchor (numpy), the numba variants and pyswarms@matched; pose agreement."""
    ref = scene_refiner(family, cfg)
    variants = {k: scene_refiner(family, c) for k, c in numba_cfgs.items()}
    if variants:
        first_call(variants["anchor-numba"], make_scene(args.first_seed, 1000, family))
    times = {k: [] for k in ("anchor", *variants, "pyswarms@matched")}
    cpu = {k: [] for k in times}
    agree = {k: [] for k in variants}
    for i in range(args.scenes):
        sc = make_scene(args.first_seed + i, n, family)
        if reach_annulus(ref.shell, ref.T_base_armbase, float(sc.target[2])) is None:
            continue
        c0 = time.process_time()
        r = sc.refine(ref, seed=i)
        cpu["anchor"].append(time.process_time() - c0)
        times["anchor"].append(r.time_s)
        for key, variant in variants.items():
            c0 = time.process_time()
            rv = sc.refine(variant, seed=i)
            cpu[key].append(time.process_time() - c0)
            times[key].append(rv.time_s)
            d = np.abs(rv.pose.as_array() - r.pose.as_array())
            d[2] = angle_diff(rv.pose.theta, r.pose.theta)
            agree[key].append(float(d.max()) <= 1e-6 and rv.feasible == r.feasible)
        c0 = time.process_time()
        times["pyswarms@matched"].append(run_pyswarms(ref, sc, cfg.max_evaluations, i)[1])
        cpu["pyswarms@matched"].append(time.process_time() - c0)
    med = {k: statistics.median(v) for k, v in times.items()}
    mcpu = {k: statistics.median(v) for k, v in cpu.items()}
    print(f"\n## {family}, {n} raw points, {len(times['anchor'])} scenes (speed only)")
    print(
        "| method | median wall [ms] | x anchor (numpy) | / pyswarms@matched "
        "| median CPU [ms] | x anchor (numpy) | / pyswarms@matched |"
    )
    print("|---|---|---|---|---|---|---|")
    for key, t in med.items():
        c, c_ps = mcpu[key], mcpu["pyswarms@matched"]
        print(
            f"| {key} | {1e3 * t:.2f} | {t / med['anchor']:.3f} | "
            f"{t / med['pyswarms@matched']:.3f} | {1e3 * c:.2f} | {c / mcpu['anchor']:.3f} | "
            f"{c / c_ps:.3f} |"
        )
    for key, ok in agree.items():
        print(f"{key} vs anchor (numpy): same pose and feasibility in {sum(ok)} / {len(ok)} scenes")
    return {
        "median_ms": {k: 1e3 * v for k, v in med.items()},
        "median_cpu_ms": {k: 1e3 * v for k, v in mcpu.items()},
        "same_pose": {k: sum(v) for k, v in agree.items()},
    }


def first_call(ref: BasePoseRefiner, sc: Scene) -> None:
    """Time the first ``refine`` of a compiled refiner (numba's compilation or cache load)."""
    import numba

    t0 = time.perf_counter()
    sc.refine(ref)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    sc.refine(ref)
    print(
        f"# anchor-numba first refine {first:.2f} s (compilation, or loading numba's cache in "
        f"{numba.config.CACHE_DIR or 'the package __pycache__'}), second "
        f"{1e3 * (time.perf_counter() - t0):.1f} ms"
    )


if __name__ == "__main__":
    raise SystemExit(main())
