"""The receding-horizon driver (Algorithm 1) against scripted doubles."""

from __future__ import annotations

import os
from collections.abc import Callable

import pytest

from anchor.errors import AnchorAdapterError, AnchorTypeError, AnchorValueError
from anchor.planning import (
    ActionExecutor,
    ActionOutcome,
    DriverStatus,
    FastDownwardPlanner,
    PlannedAction,
    PlanStatus,
    RecedingHorizonDriver,
    RecoveryDecision,
    RecoveryHook,
    ReferencePlanner,
    ReplanKind,
    TaskObject,
    TaskSpec,
)
from anchor.planning.search import apply_action
from anchor.predicates.state import Atom, SymbolicState

ORANGE = TaskObject("orange", "item", "orange")
APPLE = TaskObject("apple", "item", "apple")
BOWL = TaskObject("bowl", "container", "bowl")
SPEC = TaskSpec(
    (ORANGE, APPLE, BOWL),
    frozenset({Atom("in", ("orange", "bowl")), Atom("in", ("apple", "bowl"))}),
)
KINDS = {"orange": "item", "apple": "item", "bowl": "container"}


class FakeWorld(ActionExecutor):
    """A world whose true state follows the domain's effects, with scripted deviations.

    ``disturb(index, action, atoms)`` may edit the state right after each executed action;
    ``fail`` is the set of action indices that fail (the state does not change).
    """

    def __init__(
        self,
        atoms: list[str],
        *,
        disturb: Callable[[int, PlannedAction, set[Atom]], None] | None = None,
        fail: set[int] | None = None,
    ) -> None:
        self.atoms = {Atom.parse(a) for a in atoms}
        self.disturb = disturb
        self.fail = fail or set()
        self.executed: list[PlannedAction] = []
        self.t = 0.0

    def observe(self) -> SymbolicState:
        self.t += 1.0
        return SymbolicState(self.t, frozenset(self.atoms))

    def execute(self, action: PlannedAction, state: SymbolicState) -> ActionOutcome:
        index = len(self.executed)
        self.executed.append(action)
        if index in self.fail:
            return ActionOutcome(False, f"{action} failed", failure={"index": index})
        nxt = apply_action(frozenset(self.atoms), action, KINDS)
        if nxt is None:
            return ActionOutcome(False, f"{action} is not applicable", failure="precondition")
        self.atoms = set(nxt)
        if self.disturb is not None:
            self.disturb(index, action, self.atoms)
        return ActionOutcome(True, "ok")


def _driver(world: FakeWorld, planner=None, **kwargs) -> RecedingHorizonDriver:  # type: ignore[no-untyped-def]
    return RecedingHorizonDriver(planner or ReferencePlanner(), world.observe, world, **kwargs)


def test_nominal_run_executes_the_optimal_plan_one_action_per_cycle() -> None:
    world = FakeWorld(["(handempty robot)"])
    seen: list[int] = []
    result = _driver(world, on_cycle=lambda r: seen.append(r.index)).run(SPEC)
    assert result.status is DriverStatus.SUCCEEDED and result.succeeded
    assert len(result.actions) == 11 and result.actions == tuple(world.executed)
    assert result.cycles[-1].goal_satisfied and result.cycles[-1].action is None
    assert seen == list(range(12))
    assert [c.replan for c in result.cycles[:2]] == [ReplanKind.INITIAL, ReplanKind.ROUTINE]
    for record in result.cycles[:-1]:
        assert record.action == record.plan[0]  # only the first action is dispatched
        assert record.plan_result is not None and record.plan_result.status is PlanStatus.SOLVED
        assert record.atoms == tuple(sorted(record.atoms))
    # the plan shrinks by one action per nominal cycle: each replanned from the new S_t
    lengths = [len(c.plan) for c in result.cycles[:-1]]
    assert lengths == list(range(11, 0, -1))
    assert len({c.problem_hash for c in result.cycles[:-1]}) == 11


def test_disturbance_undoing_a_step_forces_a_plan_from_the_new_state() -> None:
    placed: list[str] = []

    def knock_out(index: int, action: PlannedAction, atoms: set[Atom]) -> None:
        if action.name == "place" and not placed:  # the first placed item is carried off
            placed.append(action.args[0])
            atoms.discard(Atom("in", action.args))
            atoms.discard(Atom("found", action.args[:1]))

    world = FakeWorld(["(handempty robot)"], disturb=knock_out)
    result = _driver(world).run(SPEC)
    assert result.status is DriverStatus.SUCCEEDED
    (item,) = placed
    first_place = next(i for i, a in enumerate(world.executed) if a.name == "place")
    after = result.cycles[first_place + 1]
    stale_next = result.cycles[first_place].plan[1]
    assert Atom("in", (item, "bowl")) not in after.atoms
    assert after.plan_result is not None and not after.plan_result.from_cache
    assert Atom("in", (item, "bowl")) in after.plan_result.problem.goal  # type: ignore[union-attr]
    # the stale plan would fetch the other item; the new plan first re-finds the lost one
    assert stale_next.args != (item,)
    assert after.action == PlannedAction("obj_find", (item,))
    assert world.executed.count(PlannedAction("place", (item, "bowl"))) == 2
    assert Atom("in", (item, "bowl")) in result.final_state.atoms  # type: ignore[union-attr]


def test_failure_triggers_recovery_replanning() -> None:
    world = FakeWorld(["(handempty robot)"], fail={4})  # the first grasp fails once
    result = _driver(world).run(SPEC)
    assert result.status is DriverStatus.SUCCEEDED
    failed = result.cycles[4]
    assert failed.outcome is not None and not failed.outcome.success
    assert failed.outcome.failure == {"index": 4} and failed.decision is RecoveryDecision.REPLAN
    assert result.cycles[5].replan is ReplanKind.RECOVERY and result.recovery_replans == 1
    assert result.cycles[5].plan_result is not None and result.cycles[5].plan_result.from_cache


class ScriptedRecovery(RecoveryHook):
    def __init__(self, decisions: list[RecoveryDecision]) -> None:
        self.decisions = list(decisions)
        self.resets = 0

    def reset(self) -> None:
        self.resets += 1

    def decide(
        self, action: PlannedAction, outcome: ActionOutcome, state: SymbolicState
    ) -> RecoveryDecision:
        if outcome.success:
            return RecoveryDecision.CONTINUE
        return self.decisions.pop(0)


def test_retry_redispatches_without_planning_and_terminate_stops() -> None:
    world = FakeWorld(["(handempty robot)"], fail={0, 1, 2})
    recovery = ScriptedRecovery(
        [RecoveryDecision.RETRY, RecoveryDecision.RETRY, RecoveryDecision.TERMINATE]
    )
    result = _driver(world, recovery=recovery).run(SPEC)
    assert result.status is DriverStatus.TERMINATED and recovery.resets == 1
    assert [c.replan for c in result.cycles] == [
        ReplanKind.INITIAL,
        ReplanKind.RETRY,
        ReplanKind.RETRY,
    ]
    assert result.cycles[1].plan_result is None and result.cycles[1].timings.plan_s == 0.0
    assert len(set(world.executed)) == 1


def test_default_recovery_terminates_after_consecutive_failures() -> None:
    world = FakeWorld(["(handempty robot)"], fail={0, 1, 2, 3})
    result = _driver(world).run(SPEC)
    assert result.status is DriverStatus.TERMINATED and len(result.cycles) == 3


def test_unreachable_goal_ends_the_run() -> None:
    spec = TaskSpec(
        (ORANGE, BOWL),
        frozenset({Atom("in", ("orange", "bowl")), Atom("holding", ("robot", "orange"))}),
    )
    world = FakeWorld(["(handempty robot)"])
    result = _driver(world).run(spec)
    assert result.status is DriverStatus.UNREACHABLE and world.executed == []


def test_budgets() -> None:
    world = FakeWorld(["(handempty robot)"])
    assert _driver(world, max_cycles=3).run(SPEC).status is DriverStatus.CYCLE_BUDGET
    ticks = iter(range(1000))
    clock_world = FakeWorld(["(handempty robot)"])
    result = _driver(clock_world, max_wall_s=10.0, clock=lambda: float(next(ticks))).run(SPEC)
    assert result.status is DriverStatus.TIME_BUDGET and len(result.cycles) < 11


def test_goal_already_true_needs_no_planning() -> None:
    world = FakeWorld(["(handempty robot)", "(in orange bowl)", "(in apple bowl)"])
    result = _driver(world).run(SPEC)
    assert result.status is DriverStatus.SUCCEEDED and len(result.cycles) == 1
    assert result.cycles[0].plan_result is None


def test_planner_failures_are_budgeted() -> None:
    world = FakeWorld(["(handempty robot)"])
    planner = ReferencePlanner(max_expansions=1)  # always gives up: TIMEOUT
    result = _driver(world, planner=planner, max_planner_failures=2).run(SPEC)
    assert result.status is DriverStatus.PLANNER_FAILED and len(result.cycles) == 2
    assert "timeout" in result.message


def test_misbehaving_adapters_are_wrapped() -> None:
    class Raising(ActionExecutor):
        def execute(self, action: PlannedAction, state: SymbolicState) -> ActionOutcome:
            raise RuntimeError("motor driver fault")

    class WrongType(ActionExecutor):
        def execute(self, action: PlannedAction, state: SymbolicState) -> ActionOutcome:
            return True  # type: ignore[return-value]

    world = FakeWorld(["(handempty robot)"])
    with pytest.raises(AnchorAdapterError, match="motor driver fault"):
        RecedingHorizonDriver(ReferencePlanner(), world.observe, Raising()).run(SPEC)
    with pytest.raises(AnchorAdapterError, match="expected an ActionOutcome"):
        RecedingHorizonDriver(ReferencePlanner(), world.observe, WrongType()).run(SPEC)

    def broken_source() -> SymbolicState:
        raise OSError("camera unplugged")

    with pytest.raises(AnchorAdapterError, match="camera unplugged"):
        RecedingHorizonDriver(ReferencePlanner(), broken_source, world).run(SPEC)
    with pytest.raises(AnchorAdapterError, match="expected a SymbolicState"):
        RecedingHorizonDriver(ReferencePlanner(), lambda: {"atoms": []}, world).run(SPEC)  # type: ignore[arg-type,return-value]


def test_constructor_checks() -> None:
    world = FakeWorld([])
    with pytest.raises(AnchorTypeError):
        RecedingHorizonDriver(object(), world.observe, world)  # type: ignore[arg-type]
    with pytest.raises(AnchorTypeError):
        RecedingHorizonDriver(ReferencePlanner(), world.observe, object())  # type: ignore[arg-type]
    with pytest.raises(AnchorValueError):
        RecedingHorizonDriver(ReferencePlanner(), world.observe, world, max_cycles=0)
    with pytest.raises(AnchorTypeError):
        _driver(world).run("put the orange in the bowl")  # type: ignore[arg-type]


def test_fast_downward_nominal_episode_reuses_validated_suffixes() -> None:
    from anchor.planning import validate_plan

    world = FakeWorld(["(handempty robot)"])
    planner = FastDownwardPlanner(time_budget_s=1.0)
    result = _driver(world, planner=planner).run(SPEC)
    assert result.status is DriverStatus.SUCCEEDED and len(result.actions) == 11
    assert planner.validations_reused >= 5  # nominal cycles: S_t is the validator's predicted state
    for record in result.cycles[:-1]:  # and every plan, reused verdict or not, really is valid
        assert record.plan_result is not None and record.plan_result.problem is not None
        assert validate_plan(record.plan_result.problem, record.plan).valid


def test_with_fast_downward_the_disturbed_episode_succeeds() -> None:
    pushed: list[int] = []

    def knock_out(index: int, action: PlannedAction, atoms: set[Atom]) -> None:
        if action == PlannedAction("align", ("bowl",)) and not pushed:  # pushed away
            pushed.append(index)
            atoms.discard(Atom("aligned", ("robot", "bowl")))
            atoms.discard(Atom("near", ("robot", "bowl")))

    world = FakeWorld(["(handempty robot)"], disturb=knock_out)
    planner = FastDownwardPlanner(time_budget_s=1.0)
    result = _driver(world, planner=planner).run(SPEC)
    assert result.status is DriverStatus.SUCCEEDED
    assert sum(a.name == "place" for a in result.actions) == 2
    assert sum(a.name == "align" for a in result.actions) == 5  # one extra align after the push
    assert result.actions[pushed[0] + 1] == PlannedAction("align", ("bowl",))
    pgid = planner.last_search_pid
    assert pgid is not None
    with pytest.raises(ProcessLookupError):
        os.killpg(pgid, 0)  # the last search's process group is gone
