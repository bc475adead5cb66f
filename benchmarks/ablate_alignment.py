"""Ablation of the refiner's departures from Eqs. 7-10: search quality, operability, protocol SR.

Run:  OPENBLAS_NUM_THREADS=1 nice -n 10 python benchmarks/ablate_alignment.py
      [--variants default no_reach beta1 no_penalties grasp_dee wc1 paper] [--scenes 10]
      [--trials 20] [--levels 1,2] [--seed 4343] [--workers 2] [--no-protocol] [--no-bench]

For each variant of ``RefinerConfig`` (and of ``PrimitiveConfig.align_approach``):

* on the Go2/ARX scene families of ``bench_alignment.py`` (``--scenes`` per family, seeds 1000+,
  5000 points): feasibility recall against the grid, hits against the cheapest feasible grid
  pose of the variant's own J, and ground-truth operability of anchor's pose;
* ANCHOR's protocol success rate (ground truth: the target in the container, not held) on the
  trials of ``anchor bench paper --methods anchor --levels 1,2 --seed 4343`` (a dev seed set:
  the reported protocol numbers use other seeds), with the variant as the agent's refiner.

Variants: ``default`` (the shipped defaults); ``no_reach`` (w_r = 0); ``beta1`` (softplus
sharpness 1, Eq. 10 literally); ``no_penalties`` (occupancy and infeasibility penalties 0 inside
the swarms); ``grasp_dee`` (d_ee of Eq. 8 from the best grasp proposed on the target instead of
the robot-to-target direction); ``wc1`` (w_s = w_c = 1 instead of the tuned 2 and 30);
``paper`` (``RefinerConfig.paper()``: all of the above but the grasp d_ee, and no grid
fallback).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import dataclasses
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor

from anchor.alignment import RefinerConfig

VARIANTS: dict[str, tuple[dict[str, object], str]] = {
    "default": ({}, "robot"),
    "no_reach": ({"w_r": 0.0}, "robot"),
    "beta1": ({"chassis_sharpness": 1.0}, "robot"),
    "no_penalties": ({"occupancy_penalty": 0.0, "infeasible_penalty": 0.0}, "robot"),
    "grasp_dee": ({}, "grasp"),
    "wc1": ({"w_s": 1.0, "w_c": 1.0}, "robot"),
    "paper": ({"paper": True}, "robot"),
}


def variant_config(name: str, seed: int) -> RefinerConfig:
    fields, _ = VARIANTS[name]
    if fields.get("paper"):
        return RefinerConfig.paper(seed=seed)
    return RefinerConfig(seed=seed, **fields)  # type: ignore[arg-type]


def _trial(args: tuple[str, object, dict[str, object]]) -> tuple[str, int, bool]:
    """One protocol trial of ANCHOR with the variant's refiner: (variant, level, success)."""
    from anchor.agent import AgentConfig, AnchorAgent
    from anchor.config import load_config
    from anchor.evaluation.methods import BENCH_HOST_TIMEOUT_S, scene_graph_factory
    from anchor.primitives.context import PrimitiveConfig
    from anchor.primitives.guard import AdapterTimeouts
    from anchor.sim import load_scenario
    from anchor.sim.levels import episode
    from anchor.sim.settings import SimSettings

    name, spec, settings_map = args
    settings = load_config(SimSettings, dict(settings_map))
    scenario = load_scenario(spec.scenario)
    setup = episode(scenario, spec.level, spec.seed, spec.category, settings=settings)
    sim = setup.make_sim(settings)
    _, approach = VARIANTS[name]
    config = AgentConfig(
        seed=spec.seed,
        adapter_timeouts=AdapterTimeouts(*(BENCH_HOST_TIMEOUT_S,) * 4),
        refiner=variant_config(name, spec.seed),
        primitives=dataclasses.replace(PrimitiveConfig(), align_approach=approach),
    )
    try:
        AnchorAgent(
            sim.robot(), config=config, scene_graph_factory=scene_graph_factory(scenario)
        ).run(setup.instruction)
    except Exception:  # an error is a failed trial, as in the protocol
        return name, spec.level, False
    state = sim.state()
    ok = (
        state.container_of.get(setup.target_id) == setup.container_id
        and state.held != setup.target_id
    )
    return name, spec.level, bool(ok)


def protocol(variants, trials, levels, seed, workers):
    from anchor.evaluation.protocol import Method, protocol_settings, trial_specs

    specs = trial_specs((Method.ANCHOR,), levels, trials, seed)
    settings = protocol_settings()
    jobs = [(name, spec, settings) for name in variants for spec in specs]
    out: dict[str, dict[int, list[bool]]] = {v: {lv: [] for lv in levels} for v in variants}
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for name, level, ok in pool.map(_trial, jobs, chunksize=1):
            out[name][level].append(ok)
    return out


def bench(variants, scenes):
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from alignment_operability import operable
    from alignment_scenes import ROBOT_FAMILIES, make_scene, robot_refiner
    from bench_alignment import run_scene

    out = {}
    for name in variants:
        ref = robot_refiner(variant_config(name, 0))
        rows = []
        for family in ROBOT_FAMILIES:
            for i in range(scenes):
                sc = make_scene(1000 + i, 5000, family)
                row = run_scene(ref, None, sc, i, 0, ("anchor",), operable, oracle=False)
                if row is not None:
                    rows.append(row)
        feas_scenes = [r for r in rows if r["grid_feasible"]]
        out[name] = {
            "scenes": len(rows),
            "recall": 100.0
            * sum(r["anchor_feasible"] for r in feas_scenes)
            / max(len(feas_scenes), 1),
            "feasible_optimal_hits": 100.0
            * sum(r.get("anchor_fhit", False) for r in feas_scenes)
            / max(len(feas_scenes), 1),
            "operable": 100.0 * sum(r["anchor_operable"] for r in rows) / len(rows),
            "median_ms": 1e3 * sorted(r["anchor"][1] for r in rows)[len(rows) // 2],
        }
        print(f"  bench {name}: {out[name]}", file=sys.stderr, flush=True)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS))
    parser.add_argument("--scenes", type=int, default=10, help="scenes per Go2/ARX family")
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--levels", type=str, default="1,2")
    parser.add_argument("--seed", type=int, default=4343, help="a dev seed set")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--no-protocol", action="store_true")
    parser.add_argument("--no-bench", action="store_true")
    parser.add_argument("--json", type=str, default=None)
    args = parser.parse_args(argv)
    for v in args.variants:
        if v not in VARIANTS:
            parser.error(f"unknown variant {v!r}; choose from {', '.join(VARIANTS)}")
    levels = tuple(int(x) for x in args.levels.split(","))
    t0 = time.perf_counter()
    result: dict[str, object] = {"variants": args.variants, "seed": args.seed}
    sr = (
        None
        if args.no_protocol
        else protocol(args.variants, args.trials, levels, args.seed, args.workers)
    )
    al = None if args.no_bench else bench(args.variants, args.scenes)
    head = "| variant |"
    if al:
        head += " recall | feasible-optimal hits (own J) | operable | median ms |"
    if sr:
        head += "".join(f" SR L{lv} |" for lv in levels) + " SR |"
    print(f"\n# ablation, dev seed {args.seed}, load average {os.getloadavg()[0]:.1f}")
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for v in args.variants:
        line = f"| {v} |"
        if al:
            a = al[v]
            line += (
                f" {a['recall']:.0f} % | {a['feasible_optimal_hits']:.0f} % "
                f"| {a['operable']:.0f} % | {a['median_ms']:.1f} |"
            )
        if sr:
            allv = [ok for lv in levels for ok in sr[v][lv]]
            line += (
                "".join(f" {100.0 * sum(sr[v][lv]) / len(sr[v][lv]):.0f} % |" for lv in levels)
                + f" {100.0 * sum(allv) / len(allv):.1f} % |"
            )
        print(line)
    result["bench"] = al
    result["protocol"] = (
        None if sr is None else {v: {str(k): x for k, x in d.items()} for v, d in sr.items()}
    )
    print(f"wall time {time.perf_counter() - t0:.0f} s")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(result, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
