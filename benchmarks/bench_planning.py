"""Planning benchmark: FastDownwardPlanner vs unified-planning's OneshotPlanner, in one run.

For 1, 3, 6 and 10 task objects (n - 1 items to put in a bowl; 1 object = pick up one item),
starting from S_t = {(handempty robot)}:

* peer      unified-planning ``OneshotPlanner(name="fast-downward")`` (its default, lama-first),
            ``solve()`` on a pre-parsed problem; and the same with the ``seq-sat-lama-2011``
            alias (the anytime configuration through unified-planning) for its statuses;
* first     ``FastDownwardPlanner(anytime=False)`` time to first plan (translate, search, action
            elimination, unified-planning validation of the chosen plan), and without validation;
* anytime   ``FastDownwardPlanner()`` with its default budget (1 s), plan costs reported;
* cache     a cache hit (unchanged S_t);
* lower     the pure-Python greedy best-first search over the same grounded problem
            (``ReferencePlanner("greedy")``), no process, no translation;
* driver    the receding-horizon driver's own overhead per cycle (planner, state source and
            executor time excluded), and the planner time per cycle of a whole episode.

Run: ``python benchmarks/bench_planning.py [--repeats 7] [--budget 1.0]``. Prints medians [ms]
and ratios against the peer; statuses that are not "solved" on these solvable problems are
counted as wrong.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from typing import Any

from anchor.planning import (
    ACTION_COSTS,
    ActionExecutor,
    ActionOutcome,
    FastDownwardPlanner,
    PlannedAction,
    PlanStatus,
    RecedingHorizonDriver,
    ReferencePlanner,
    TaskObject,
    TaskSpec,
    domain_text,
    render_problem,
)
from anchor.planning.search import apply_action
from anchor.predicates.state import Atom, SymbolicState

SIZES = (1, 3, 6, 10)
START = SymbolicState.from_atoms(["(handempty robot)"])


def task(n_objects: int) -> TaskSpec:
    if n_objects == 1:
        item = TaskObject("item0", "item", "item 0")
        return TaskSpec((item,), frozenset({Atom("holding", ("robot", "item0"))}))
    items = tuple(TaskObject(f"item{i}", "item", f"item {i}") for i in range(n_objects - 1))
    bowl = TaskObject("bowl", "container", "bowl")
    return TaskSpec((*items, bowl), frozenset(Atom("in", (o.name, "bowl")) for o in items))


def optimum(n_objects: int) -> int:
    """Known optimal cost: find every object (4 each), then align+grasp+align+place per item."""
    if n_objects == 1:
        return 4 + 3 + 2
    return 4 * n_objects + 10 * (n_objects - 1)


def median_ms(fn: Callable[[], Any], repeats: int) -> tuple[float, list[Any]]:
    times, results = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        results.append(fn())
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3, results


class _World(ActionExecutor):
    def __init__(self, spec: TaskSpec) -> None:
        self.kinds = {o.name: o.kind for o in spec.objects}
        self.atoms = frozenset(START.atoms)

    def observe(self) -> SymbolicState:
        return SymbolicState(0.0, self.atoms)

    def execute(self, action: PlannedAction, state: SymbolicState) -> ActionOutcome:
        nxt = apply_action(self.atoms, action, self.kinds)
        if nxt is None:
            return ActionOutcome(False, "inapplicable")
        self.atoms = nxt
        return ActionOutcome(True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--budget", type=float, default=1.0, help="anytime budget [s]")
    parser.add_argument("--peer-anytime-repeats", type=int, default=2)
    args = parser.parse_args()

    import unified_planning.shortcuts as up_shortcuts
    from unified_planning.engines import PlanGenerationResultStatus as UPStatus
    from unified_planning.io import PDDLReader

    up_shortcuts.get_environment().credits_stream = None
    peer = up_shortcuts.OneshotPlanner(name="fast-downward")
    peer_anytime = up_shortcuts.OneshotPlanner(
        name="fast-downward",
        params={
            "fast_downward_alias": "seq-sat-lama-2011",
            "fast_downward_search_time_limit": f"{max(1, round(args.budget))}s",
        },
    )
    first = FastDownwardPlanner(anytime=False, cache_size=0)
    first_novalidate = FastDownwardPlanner(anytime=False, cache_size=0, validate=False)
    anytime = FastDownwardPlanner(time_budget_s=args.budget, cache_size=0)
    lower = ReferencePlanner("greedy", cache_size=0)
    cached = FastDownwardPlanner(anytime=False)

    first.plan(task(3), START)  # warm-up: imports, domain parses
    rows: list[dict[str, Any]] = []
    for n in SIZES:
        spec = task(n)
        problem = render_problem(spec, START)
        up_problem = PDDLReader().parse_problem_string(domain_text(), problem.text)
        good = {UPStatus.SOLVED_SATISFICING, UPStatus.SOLVED_OPTIMALLY}
        peer_ms, peer_results = median_ms(lambda p=up_problem: peer.solve(p), args.repeats)
        peer_any_ms, peer_any = median_ms(
            lambda p=up_problem: peer_anytime.solve(p), args.peer_anytime_repeats
        )
        first_ms, first_results = median_ms(lambda s=spec: first.plan(s, START), args.repeats)
        firstnv_ms, firstnv = median_ms(
            lambda s=spec: first_novalidate.plan(s, START), args.repeats
        )
        any_ms, any_results = median_ms(lambda s=spec: anytime.plan(s, START), 3)
        lower_ms, lower_results = median_ms(lambda s=spec: lower.plan(s, START), args.repeats)
        cached.plan(spec, START)
        hits = 2000
        t0 = time.perf_counter()
        for _ in range(hits):
            hit = cached.plan(spec, START)
        hit_us = (time.perf_counter() - t0) / hits * 1e6
        assert hit.from_cache

        world = _World(spec)
        driver = RecedingHorizonDriver(ReferencePlanner("greedy"), world.observe, world)
        run = driver.run(spec)
        overheads = [
            c.timings.total_s - c.timings.plan_s - c.timings.observe_s - c.timings.execute_s
            for c in run.cycles
        ]

        loop_world = _World(spec)
        loop_planner = FastDownwardPlanner(anytime=False)
        loop = RecedingHorizonDriver(loop_planner, loop_world.observe, loop_world).run(spec)
        loop_plan_ms = (
            statistics.median(c.timings.plan_s for c in loop.cycles if c.plan_result is not None)
            * 1e3
        )

        def wrong(results: list[Any]) -> int:
            return sum(r.status is not PlanStatus.SOLVED for r in results)

        rows.append(
            {
                "n": n,
                "optimum": optimum(n),
                "peer_ms": peer_ms,
                "peer_wrong": sum(r.status not in good for r in peer_results),
                "peer_cost": (
                    sum(ACTION_COSTS[a.action.name] for a in peer_results[0].plan.actions)
                    if peer_results[0].plan
                    else None
                ),
                "peer_any_ms": peer_any_ms,
                "peer_any_status": sorted({r.status.name for r in peer_any}),
                "first_ms": first_ms,
                "first_nv_ms": firstnv_ms,
                "first_wrong": wrong(first_results) + wrong(firstnv),
                "first_cost": first_results[0].cost,
                "first_split": {
                    k: statistics.median(r.timings.get(k, 0.0) for r in first_results) * 1e3
                    for k in ("translate_s", "search_s", "eliminate_s", "validate_s")
                },
                "any_ms": any_ms,
                "any_wrong": wrong(any_results),
                "any_costs": [c.cost for c in any_results[0].candidates],
                "any_cost": any_results[0].cost,
                "lower_ms": lower_ms,
                "lower_wrong": wrong(lower_results),
                "lower_cost": lower_results[0].cost,
                "hit_us": hit_us,
                "driver_us": statistics.median(overheads) * 1e6,
                "driver_status": run.status.value,
                "driver_cycles": len(run.cycles),
                "loop_plan_ms": loop_plan_ms,
                "loop_reused": loop_planner.validations_reused,
                "loop_cycles": len(loop.cycles),
                "loop_status": loop.status.value,
            }
        )
    # An unsolvable task (the robot cannot hold the orange and have it in the bowl at once).
    orange, bowl = TaskObject("orange", "item", "orange"), TaskObject("bowl", "container", "bowl")
    impossible = TaskSpec(
        (orange, bowl),
        frozenset({Atom("holding", ("robot", "orange")), Atom("in", ("orange", "bowl"))}),
    )
    up_impossible = PDDLReader().parse_problem_string(
        domain_text(), render_problem(impossible, START).text
    )
    unsolvable = {
        "UP lama-first": peer.solve(up_impossible).status.name,
        "UP seq-sat-lama-2011": peer_anytime.solve(up_impossible).status.name,
        "FD first": first.plan(impossible, START).status.name,
        "FD anytime": anytime.plan(impossible, START).status.name,
        "greedy-py": lower.plan(impossible, START).status.name,
    }
    peer.__exit__(None, None, None)
    peer_anytime.__exit__(None, None, None)

    print(
        "Planning benchmark (medians; ratios against unified-planning OneshotPlanner('fast-downward'))"
    )
    print(
        f"repeats={args.repeats}, anytime budget={args.budget} s, start S_t = {{(handempty robot)}}\n"
    )
    header = (
        f"{'n':>3} {'UP solve':>9} {'FD first':>9} {'ratio':>6} {'no-val':>7} {'ratio':>6} "
        f"{'translate':>9} {'search':>7} {'elim':>5} {'validate':>8} {'anytime':>8} {'greedy-py':>9} "
        f"{'ratio':>6} {'hit us':>7} {'drv us':>7}"
    )
    print(header)
    for r in rows:
        s = r["first_split"]
        print(
            f"{r['n']:>3} {r['peer_ms']:>8.1f}m {r['first_ms']:>8.1f}m {r['first_ms'] / r['peer_ms']:>6.3f} "
            f"{r['first_nv_ms']:>6.1f}m {r['first_nv_ms'] / r['peer_ms']:>6.3f} "
            f"{s['translate_s']:>8.1f}m {s['search_s']:>6.1f}m {s['eliminate_s']:>4.1f}m "
            f"{s['validate_s']:>7.1f}m "
            f"{r['any_ms']:>7.0f}m {r['lower_ms']:>8.2f}m {r['lower_ms'] / r['peer_ms']:>6.3f} "
            f"{r['hit_us']:>7.1f} {r['driver_us']:>7.1f}"
        )
    print("\nPlan costs (known optimum) and statuses")
    print(
        f"{'n':>3} {'optimum':>7} {'FD first':>8} {'FD anytime':>10}  {'anytime candidates':<28} "
        f"{'greedy-py':>9} {'UP lama-first':>13}  wrong statuses (UP, first, anytime, greedy)  "
        "UP seq-sat-lama-2011 status"
    )
    for r in rows:
        print(
            f"{r['n']:>3} {r['optimum']:>7} {r['first_cost']:>8g} {r['any_cost']:>10g}  "
            f"{r['any_costs']!s:<28} {r['lower_cost']:>9g} {r['peer_cost']!s:>13}  "
            f"{r['peer_wrong']}, {r['first_wrong']}, {r['any_wrong']}, {r['lower_wrong']}"
            f"{'':<33}{','.join(r['peer_any_status'])} ({r['peer_any_ms']:.0f} ms)"
        )
    print(
        "\nUnsolvable task (hold the orange and have it in the bowl): "
        + ", ".join(f"{k}: {v}" for k, v in unsolvable.items())
    )
    print(
        "\nreceding loop with FastDownwardPlanner(anytime=False), median planner time per cycle: "
        + ", ".join(
            f"n={r['n']}: {r['loop_plan_ms']:.1f} ms ({r['loop_status']}, {r['loop_cycles']} cycles, "
            f"{r['loop_reused']} validations reused)"
            for r in rows
        )
    )
    print(
        "\ndriver: median own overhead per cycle (excluding planner, state source, executor); "
        + ", ".join(
            f"n={r['n']}: {r['driver_status']} in {r['driver_cycles']} cycles" for r in rows
        )
    )


if __name__ == "__main__":
    main()
