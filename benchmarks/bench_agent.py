"""Benchmark: the closed loop's own costs, against named peers measured in the same run.

Run:  OPENBLAS_NUM_THREADS=1 python benchmarks/bench_agent.py [--episodes 10] [--calls 2000]

1. **Adapter guard**: ``call_with_timeout`` (a daemon worker thread per call, so a hanging adapter
   cannot block the loop) against calling the adapter directly, on a cheap adapter method
   (``ScriptedBase.pose``). Reports the median per call and the ratio.
2. **Planner per cycle**: ``anchor.planning.ReferencePlanner`` (in-process uniform-cost search
   over the fixed domain) against ``FastDownwardPlanner`` (the planner of record, LAMA 2011,
   ``anytime=False`` first plan, and the default anytime budget of 1 s), on the states an episode
   visits, with the plan cache disabled. Same plans' costs are checked equal.
3. **Episode**: wall time per cycle of full scripted episodes (``ScriptedScene``, put the orange
   in the bowl) with each planner, split into perceive / plan / execute from the trace timings.

Medians over repetitions; the 2 cores are shared with other jobs, so absolute numbers are
pessimistic and the ratios (same run) are what to read.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import statistics
import time

from anchor.agent import AgentConfig, AnchorAgent
from anchor.planning import ReferencePlanner, TaskObject, TaskSpec
from anchor.planning.fast_downward import FastDownwardPlanner
from anchor.predicates.state import Atom, SymbolicState
from anchor.primitives.guard import call_with_timeout
from anchor.testing import ScriptedScene


def room() -> ScriptedScene:
    s = ScriptedScene()
    for lo, hi in (
        ((-3, -3), (3, -2.9)),
        ((-3, 2.9), (3, 3)),
        ((-3, -3), (-2.9, 3)),
        ((2.9, -3), (3, 3)),
    ):
        s.add_wall(lo, hi)
    s.add_furniture((1.2, -0.3, 0.0), (1.8, 0.3, 0.4))
    s.add_furniture((-0.3, 1.8, 0.0), (0.3, 2.4, 0.4))
    s.add_object("orange", "orange", (1.3, 0.0, 0.435), (0.07, 0.07, 0.07))
    s.add_object("bowl", "bowl", (0.0, 1.92, 0.44), (0.2, 0.2, 0.08), container=True)
    return s


def bench_guard(calls: int) -> None:
    scene = ScriptedScene()
    fn = scene.base.pose
    direct, guarded = [], []
    for _ in range(calls):
        t0 = time.perf_counter()
        fn()
        direct.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        call_with_timeout(fn, limit_s=5.0)
        guarded.append(time.perf_counter() - t0)
    d, g = statistics.median(direct), statistics.median(guarded)
    print(f"guard: direct {d * 1e6:.1f} us, call_with_timeout {g * 1e6:.1f} us, ratio {g / d:.0f}x")


SPEC = TaskSpec(
    (TaskObject("orange", "item", "orange"), TaskObject("bowl", "container", "bowl")),
    frozenset({Atom("in", ("orange", "bowl"))}),
)
STATES = [
    ["(handempty robot)"],
    ["(handempty robot)", "(found orange)"],
    ["(handempty robot)", "(found orange)", "(near robot orange)", "(aligned robot orange)"],
    ["(holding robot orange)", "(found orange)", "(near robot orange)"],
    ["(holding robot orange)", "(found orange)", "(found bowl)"],
    ["(holding robot orange)", "(found bowl)", "(near robot bowl)", "(aligned robot bowl)"],
]


def bench_planners(reps: int) -> None:
    planners = {
        "bfs": ReferencePlanner(cache_size=0),
        "fd-first": FastDownwardPlanner(anytime=False, cache_size=0, validate=False),
        "fd-anytime-1s": FastDownwardPlanner(cache_size=0, validate=False),
    }
    times: dict[str, list[float]] = {k: [] for k in planners}
    for atoms in STATES:
        state = SymbolicState.from_atoms(atoms)
        costs = {}
        for name, planner in planners.items():
            n = reps if name == "bfs" else max(1, reps // 20)
            for _ in range(n):
                t0 = time.perf_counter()
                result = planner.plan(SPEC, state)
                times[name].append(time.perf_counter() - t0)
            costs[name] = result.cost
        assert len(set(costs.values())) == 1, f"plan costs differ on {atoms}: {costs}"
    base = statistics.median(times["bfs"])
    for name, ts in times.items():
        m = statistics.median(ts)
        print(
            f"planner {name:14s} median {m * 1e3:8.2f} ms per call ({len(ts)} calls), {m / base:7.0f}x bfs"
        )


def bench_episodes(episodes: int) -> None:
    for label, make in (
        ("bfs", lambda: ReferencePlanner()),
        ("fd-first", lambda: FastDownwardPlanner(anytime=False)),
    ):
        per_cycle, phases = [], {"perceive_s": [], "plan_s": [], "execute_s": []}
        successes = 0
        for seed in range(episodes):
            scene = room()
            agent = AnchorAgent(
                scene.robot(),
                planner=make(),
                config=AgentConfig(seed=seed),
                ik_check=scene.ik_check,
            )
            t0 = time.perf_counter()
            result = agent.run("put the orange in the bowl")
            wall = time.perf_counter() - t0
            successes += result.success
            per_cycle.append(wall / max(1, result.cycles))
            for rec in result.trace[:-1]:
                for k in phases:
                    phases[k].append(rec.timings[k])
        med = {k: statistics.median(v) * 1e3 for k, v in phases.items()}
        print(
            f"episode[{label}]: {successes}/{episodes} succeeded, median {statistics.median(per_cycle) * 1e3:.1f} ms per cycle"
            f" (perceive {med['perceive_s']:.1f}, plan {med['plan_s']:.2f}, execute {med['execute_s']:.1f} ms)"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--calls", type=int, default=2000)
    parser.add_argument("--reps", type=int, default=200)
    args = parser.parse_args()
    bench_guard(args.calls)
    bench_planners(args.reps)
    bench_episodes(args.episodes)


if __name__ == "__main__":
    main()
