"""FastDownwardPlanner, the reference planner, the plan cache and plan validation."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from anchor.errors import AnchorPlanningError, AnchorValueError
from anchor.planning import (
    FastDownwardPlanner,
    PlannedAction,
    PlanStatus,
    ReferencePlanner,
    TaskObject,
    TaskSpec,
    render_problem,
    validate_plan,
)
from anchor.planning.fast_downward import default_downward_binary, read_plan_files
from anchor.planning.planner import Planner, SearchOutcome, plan_cost
from anchor.planning.render import ProblemText
from anchor.planning.search import apply_action
from anchor.predicates.state import Atom, SymbolicState

ORANGE = TaskObject("orange", "item", "orange")
APPLE = TaskObject("apple", "item", "apple")
BOWL = TaskObject("bowl", "container", "bowl")
BOX = TaskObject("box", "container", "box")
HANDEMPTY = "(handempty robot)"
SEEN_PIDS: set[int] = set()


def _downward_processes() -> list[tuple[int, int, int]]:
    """(pid, ppid, pgid) of every live Fast Downward search process."""
    binary = str(default_downward_binary()).encode()
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes()
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if cmdline.startswith(binary) and fields[0] != "Z":
            found.append((int(entry.name), int(fields[1]), int(fields[2])))
    return found


def _ours(processes: list[tuple[int, int, int]]) -> list[tuple[int, int, int]]:
    return [p for p in processes if p[1] == os.getpid() or p[2] in SEEN_PIDS]


@pytest.fixture(scope="module", autouse=True)
def no_fast_downward_survives() -> Iterator[None]:
    yield
    assert _ours(_downward_processes()) == [], "a Fast Downward process outlived its call"


def _planner(**kwargs: object) -> FastDownwardPlanner:
    planner = FastDownwardPlanner(**kwargs)  # type: ignore[arg-type]
    return planner


def _run(planner: FastDownwardPlanner, spec: TaskSpec, atoms: list[str]):  # type: ignore[no-untyped-def]
    result = planner.plan(spec, SymbolicState.from_atoms(atoms))
    if planner.last_search_pid is not None:
        SEEN_PIDS.add(planner.last_search_pid)
    assert _ours(_downward_processes()) == []
    return result


def _spec(objects: tuple[TaskObject, ...], *goal: str) -> TaskSpec:
    return TaskSpec(objects, frozenset(Atom.parse(g) for g in goal))


def _chain(n_items: int) -> TaskSpec:
    items = tuple(TaskObject(f"item{i}", "item", f"item {i}") for i in range(n_items))
    return TaskSpec((*items, BOWL), frozenset(Atom("in", (o.name, "bowl")) for o in items))


# name, spec, init, optimal cost (by hand: find 4, align 3, grasp 2, place 2)
GOLDEN = [
    ("one-item", _spec((ORANGE, BOWL), "(in orange bowl)"), [HANDEMPTY], 18),
    ("two-items", _spec((ORANGE, APPLE, BOWL), "(in orange bowl)", "(in apple bowl)"), [HANDEMPTY], 32),
    ("holding-place", _spec((ORANGE, BOWL), "(in orange bowl)"),
     ["(holding robot orange)", "(found bowl)", "(found orange)"], 5),
    ("aligned-pick", _spec((ORANGE,), "(holding robot orange)"),
     [HANDEMPTY, "(found orange)", "(near robot orange)", "(aligned robot orange)"], 2),
    ("move-between-containers", _spec((ORANGE, BOWL, BOX), "(in orange bowl)"),
     [HANDEMPTY, "(in orange box)", "(found orange)", "(found bowl)", "(found box)",
      "(aligned robot orange)", "(near robot orange)"], 7),
    ("wrong-item-in-hand", _spec((ORANGE, APPLE, BOWL), "(in orange bowl)"),
     ["(holding robot apple)", "(found orange)", "(found bowl)", "(aligned robot bowl)",
      "(near robot bowl)"], 12),
    ("two-containers", _spec((ORANGE, APPLE, BOWL, BOX), "(in orange bowl)", "(in apple box)"),
     [HANDEMPTY, "(found orange)", "(found apple)", "(found bowl)", "(found box)"], 20),
    ("five-items", _chain(5), [HANDEMPTY], 6 * 4 + 5 * 10),
]  # fmt: skip


@pytest.fixture(scope="module")
def anytime() -> FastDownwardPlanner:
    return _planner(time_budget_s=2.0)


@pytest.mark.parametrize(("name", "spec", "init", "optimum"), GOLDEN, ids=[g[0] for g in GOLDEN])
def test_golden_problems_reach_the_known_optimum(
    anytime: FastDownwardPlanner, name: str, spec: TaskSpec, init: list[str], optimum: int
) -> None:
    result = _run(anytime, spec, init)
    assert result.status is PlanStatus.SOLVED, result.message
    assert result.cost == optimum
    assert plan_cost(result.plan) == optimum
    assert min(c.cost for c in result.candidates) == optimum
    found = [c.cost for c in result.candidates if c.source == "planner"]
    assert found == sorted(found, reverse=True)  # the anytime search only ever improves
    problem = render_problem(spec, SymbolicState.from_atoms(init))
    assert validate_plan(problem, result.plan).valid
    state = frozenset(problem.init)
    for action in result.plan:  # the plan also runs in the reference semantics
        nxt = apply_action(state, action, dict(problem.objects))
        assert nxt is not None, action
        state = nxt
    assert frozenset(problem.goal) <= state


@pytest.mark.parametrize(
    ("name", "spec", "init", "optimum"), GOLDEN[:7], ids=[g[0] for g in GOLDEN[:7]]
)
def test_reference_uniform_cost_agrees_on_the_optimum(
    name: str, spec: TaskSpec, init: list[str], optimum: int
) -> None:
    result = ReferencePlanner(validate=True).plan(spec, SymbolicState.from_atoms(init))
    assert result.status is PlanStatus.SOLVED and result.cost == optimum


def test_two_items_is_one_plan_finding_then_fetching_each_item(
    anytime: FastDownwardPlanner,
) -> None:
    spec = GOLDEN[1][1]
    result = _run(anytime, spec, [HANDEMPTY])
    names = [a.name for a in result.plan]
    assert len(result.plan) == 11 and names.count("obj_find") == 3
    # every grasp is preceded by aligning to that item, every place by aligning to the bowl
    for i, action in enumerate(result.plan):
        if action.name == "grasp":
            assert result.plan[i - 1] == PlannedAction("align", action.args)
        if action.name == "place":
            assert result.plan[i - 1] == PlannedAction("align", ("bowl",))


def test_first_plan_mode_is_valid_and_no_better_than_anytime() -> None:
    first = _planner(anytime=False)
    result = _run(first, _chain(5), [HANDEMPTY])
    assert result.status is PlanStatus.SOLVED
    assert sum(c.source == "planner" for c in result.candidates) == 1
    assert result.cost is not None and result.cost >= 74


@pytest.mark.parametrize(
    "goal",
    [
        ("(holding robot orange)", "(in orange bowl)"),
        ("(holding robot orange)", "(holding robot apple)"),
    ],
)
def test_unsolvable_goals_are_reported(anytime: FastDownwardPlanner, goal: tuple[str, ...]) -> None:
    result = _run(anytime, _spec((ORANGE, APPLE, BOWL), *goal), [HANDEMPTY])
    assert result.status is PlanStatus.UNSOLVABLE and result.plan == () and result.cost is None
    reference = ReferencePlanner().plan(
        _spec((ORANGE, APPLE, BOWL), *goal), SymbolicState.from_atoms([HANDEMPTY])
    )
    assert reference.status is PlanStatus.UNSOLVABLE


def test_goal_already_satisfied_is_an_empty_plan(anytime: FastDownwardPlanner) -> None:
    result = _run(
        anytime, _spec((ORANGE, BOWL), "(in orange bowl)"), [HANDEMPTY, "(in orange bowl)"]
    )
    assert result.status is PlanStatus.SOLVED and result.plan == () and result.cost == 0


def test_timeout_without_plan_kills_the_search() -> None:
    slow = _planner(search="astar(blind())", time_budget_s=0.3)
    result = _run(slow, _chain(9), [HANDEMPTY])
    assert result.status is PlanStatus.TIMEOUT and "0.3 s" in result.message
    assert result.timings["search_s"] < 2.0


def test_anytime_budget_keeps_the_plans_found_so_far() -> None:
    planner = _planner(time_budget_s=0.5)
    result = _run(planner, _chain(9), [HANDEMPTY])
    assert result.status is PlanStatus.SOLVED and result.candidates
    assert result.cost == min(c.cost for c in result.candidates) >= 10 * 4 + 9 * 10
    assert result.timings["search_s"] < 2.0


@pytest.mark.slow
def test_memory_limit_is_an_error_status() -> None:
    planner = _planner(search="astar(blind())", time_budget_s=30, memory_limit_mb=80)
    result = _run(planner, _chain(13), [HANDEMPTY])
    assert result.status is PlanStatus.ERROR and "out of memory" in result.message


def test_cache_hit_on_unchanged_state(anytime: FastDownwardPlanner) -> None:
    planner = _planner(time_budget_s=1.0)
    spec = GOLDEN[0][1]
    first = _run(planner, spec, [HANDEMPTY, "(found bowl)"])
    again = planner.plan(spec, SymbolicState.from_atoms(["(found bowl)", HANDEMPTY], t=5.0))
    assert not first.from_cache and again.from_cache
    assert again.plan == first.plan and again.problem_hash == first.problem_hash
    assert planner.cache_hits == 1 and planner.cache_misses == 1
    changed = _run(planner, spec, [HANDEMPTY])
    assert not changed.from_cache and changed.cost == 18
    planner.clear_cache()
    assert not _run(planner, spec, [HANDEMPTY]).from_cache


def test_bad_settings_are_rejected(tmp_path: Path) -> None:
    with pytest.raises(AnchorValueError, match="time_budget_s"):
        FastDownwardPlanner(time_budget_s=0)
    with pytest.raises(AnchorValueError, match="time_budget_s"):
        FastDownwardPlanner(time_budget_s=float("nan"))
    with pytest.raises(AnchorValueError, match="memory_limit_mb"):
        FastDownwardPlanner(memory_limit_mb=10)
    with pytest.raises(AnchorPlanningError, match="not executable"):
        FastDownwardPlanner(downward=tmp_path / "nope")


def test_broken_search_expression_is_an_error_status() -> None:
    result = _run(_planner(search="no_such_search()"), GOLDEN[0][1], [HANDEMPTY])
    assert result.status is PlanStatus.ERROR and "exit code" in result.message


def test_read_plan_files_orders_numerically_and_skips_cut_plans(tmp_path: Path) -> None:
    (tmp_path / "plan.1").write_text(
        "(obj_find orange)\n(align orange)\n; cost = 7 (general cost)\n"
    )
    (tmp_path / "plan.10").write_text("(obj_find orange)\n; cost = 4 (general cost)\n")
    (tmp_path / "plan.2").write_text("(obj_find orange)\n; cost = 5 (general cost)\n")
    (tmp_path / "plan.11").write_text("(obj_find orange)\n(ali")  # killed mid-write
    (tmp_path / "search.log").write_text("noise")
    plans = read_plan_files(tmp_path)
    assert [p.cost for p in plans] == [7.0, 5.0, 4.0]
    assert plans[0].actions == (
        PlannedAction("obj_find", ("orange",)),
        PlannedAction("align", ("orange",)),
    )
    single = tmp_path / "single"
    single.mkdir()
    (single / "plan").write_text("(grasp orange)\n; cost = 2 (unit cost)\n")
    assert [p.cost for p in read_plan_files(single)] == [2.0]


class _FixedPlanner(Planner):
    """A backend double returning scripted candidates."""

    def __init__(self, outcome: SearchOutcome) -> None:
        super().__init__()
        self.outcome = outcome
        self.calls = 0

    def _solve(self, problem: ProblemText) -> SearchOutcome:
        self.calls += 1
        return self.outcome


def test_driver_picks_cheapest_valid_candidate_and_rejects_invalid_ones() -> None:
    from anchor.planning import CandidatePlan

    spec = GOLDEN[2][1]
    init = ["(holding robot orange)", "(found bowl)", "(found orange)"]
    good = CandidatePlan(
        (PlannedAction.parse("(align bowl)"), PlannedAction.parse("(place orange bowl)")), 5
    )
    worse = CandidatePlan((PlannedAction.parse("(obj_find bowl)"), *good.actions), 9)
    bogus = CandidatePlan((PlannedAction.parse("(place orange bowl)"),), 2)  # not aligned
    planner = _FixedPlanner(SearchOutcome(PlanStatus.SOLVED, (worse, bogus, good)))
    result = planner.plan(spec, SymbolicState.from_atoms(init))
    assert result.status is PlanStatus.SOLVED and result.plan == good.actions and result.cost == 5
    only_bogus = _FixedPlanner(SearchOutcome(PlanStatus.SOLVED, (bogus,)))
    failed = only_bogus.plan(spec, SymbolicState.from_atoms(init))
    assert failed.status is PlanStatus.ERROR and "inapplicable" in failed.message
    failed_again = only_bogus.plan(spec, SymbolicState.from_atoms(init))
    assert only_bogus.calls == 2 and not failed_again.from_cache  # errors are not cached


def test_validate_plan_reasons() -> None:
    problem = render_problem(GOLDEN[0][1], SymbolicState.from_atoms([HANDEMPTY]))
    assert not validate_plan(problem, (PlannedAction("fly", ("orange",)),)).valid
    assert "unknown object" in validate_plan(problem, (PlannedAction("align", ("pear",)),)).reason
    short = validate_plan(problem, (PlannedAction("obj_find", ("orange",)),))
    assert not short.valid and "goal" in short.reason


def test_validated_suffix_is_reused_only_for_the_same_state_and_actions() -> None:
    from anchor.planning import CandidatePlan

    spec = GOLDEN[0][1]  # orange into bowl, from (handempty robot): 18
    plan = tuple(
        PlannedAction.parse(a)
        for a in ("(obj_find orange)", "(obj_find bowl)", "(align orange)", "(grasp orange)",
                  "(align bowl)", "(place orange bowl)")
    )  # fmt: skip
    planner = _FixedPlanner(SearchOutcome(PlanStatus.SOLVED, (CandidatePlan(plan, 18),)))
    planner.plan(spec, SymbolicState.from_atoms([HANDEMPTY]))
    s1 = ["(handempty robot)", "(found orange)"]  # the state after (obj_find orange)
    planner.outcome = SearchOutcome(PlanStatus.SOLVED, (CandidatePlan(plan[1:], 14),))
    reused = planner.plan(spec, SymbolicState.from_atoms(s1))
    assert (
        reused.status is PlanStatus.SOLVED and reused.cost == 14 and planner.validations_reused == 1
    )
    # same state, different (invalid) actions: validated afresh and rejected
    bogus = (plan[1], plan[3], *plan[4:])
    planner.outcome = SearchOutcome(PlanStatus.SOLVED, (CandidatePlan(bogus, 9),))
    planner.clear_cache()
    planner.plan(spec, SymbolicState.from_atoms([HANDEMPTY]))  # nothing reusable after clear
    planner.outcome = SearchOutcome(PlanStatus.SOLVED, (CandidatePlan(plan, 18),))
    planner.plan(spec, SymbolicState.from_atoms([HANDEMPTY, "(near robot bowl)"]))  # other S_0
    planner.outcome = SearchOutcome(PlanStatus.SOLVED, (CandidatePlan(bogus, 9),))
    rejected = planner.plan(spec, SymbolicState.from_atoms(s1))
    assert rejected.status is PlanStatus.ERROR and planner.validations_reused == 1
    # a different state that happens to admit the suffix is validated, not assumed
    planner.outcome = SearchOutcome(PlanStatus.SOLVED, (CandidatePlan(plan[1:], 14),))
    other = planner.plan(spec, SymbolicState.from_atoms([*s1, "(near robot orange)"]))
    assert other.status is PlanStatus.SOLVED and planner.validations_reused == 1


LAMA_FIRST_6 = (
    "(obj_find bowl) (obj_find item0) (obj_find item1) (obj_find item2) (obj_find item3) "
    "(obj_find item4) (align item4) (grasp item4) (align item3) (align bowl) (place item4 bowl) "
    "(align item3) (grasp item3) (align item2) (align bowl) (place item3 bowl) (align item2) "
    "(grasp item2) (align item1) (align bowl) (place item2 bowl) (align item1) (grasp item1) "
    "(align item0) (align bowl) (place item1 bowl) (align item0) (grasp item0) (align bowl) "
    "(place item0 bowl)"
)  # LAMA's first plan for five items (cost 86): four pointless aligns


def _parse_plan(text: str) -> tuple[PlannedAction, ...]:
    return tuple(PlannedAction.parse("(" + a) for a in text.split("(")[1:])


def test_action_elimination_removes_the_pointless_aligns() -> None:
    from anchor.planning.search import eliminate_redundant_actions

    problem = render_problem(_chain(5), SymbolicState.from_atoms([HANDEMPTY]))
    plan = _parse_plan(LAMA_FIRST_6)
    assert plan_cost(plan) == 86 and validate_plan(problem, plan).valid
    reduced = eliminate_redundant_actions(problem, plan)
    assert plan_cost(reduced) == 74 and len(reduced) == len(plan) - 4
    assert validate_plan(problem, reduced).valid
    assert eliminate_redundant_actions(problem, plan[1:]) == plan[1:]  # invalid: unchanged
    assert eliminate_redundant_actions(problem, reduced) == reduced  # nothing left to drop


@pytest.mark.parametrize("seed", range(6))
def test_action_elimination_strips_inserted_detours(seed: int) -> None:
    import random

    from anchor.planning.search import eliminate_redundant_actions

    rng = random.Random(seed)
    spec = _spec((ORANGE, APPLE, BOWL, BOX), "(in orange bowl)", "(in apple box)")
    problem = render_problem(spec, SymbolicState.from_atoms([HANDEMPTY]))
    kinds = dict(problem.objects)
    base = ReferencePlanner().plan(spec, SymbolicState.from_atoms([HANDEMPTY])).plan
    states = [frozenset(problem.init)]
    for action in base:
        states.append(apply_action(states[-1], action, kinds))  # type: ignore[arg-type]
    padded: list[PlannedAction] = []
    for position, action in enumerate(base):
        if rng.random() < 0.5:  # a detour that restores the state: look at X, come back
            target = rng.choice(sorted(kinds))
            padded += [PlannedAction("obj_find", (target,)), PlannedAction("align", (target,))]
            back = [a.args[1] for a in states[position] if a.predicate == "aligned"]
            padded += [PlannedAction("align", (back[0],))] if back else []
        padded.append(action)
    padded_plan = tuple(padded)
    assert validate_plan(problem, padded_plan).valid
    reduced = eliminate_redundant_actions(problem, padded_plan)
    assert validate_plan(problem, reduced).valid
    assert plan_cost(reduced) <= plan_cost(base) and len(reduced) <= len(base)


def test_planner_without_elimination_returns_lamas_own_plan() -> None:
    spec = _chain(5)
    plain = _run(_planner(anytime=False, eliminate_redundant=False), spec, [HANDEMPTY])
    improved = _run(_planner(anytime=False), spec, [HANDEMPTY])
    assert all(c.source == "planner" for c in plain.candidates)
    assert improved.cost is not None and plain.cost is not None and improved.cost <= plain.cost
    assert improved.cost == 74


def test_translator_failure_is_an_error_status() -> None:
    planner = _planner()
    broken = ProblemText(
        "(define (problem p) (:domain anchor) (:objects x - nothing)", "0" * 64, (), (), ()
    )
    outcome = planner._solve(broken)
    assert outcome.status is PlanStatus.ERROR and "translator failed" in outcome.message
