"""Receding-horizon execution: the closed loop of paper Algorithm 1.

Every cycle the driver reads S_t from a :data:`StateSource`, stops if the goal holds, plans from
S_t (the planner's cache makes an unchanged S_t cheap), dispatches **only the first action** to an
:class:`ActionExecutor`, asks a :class:`RecoveryHook` what to do with the outcome, and records the
cycle. A plan is never continued from a previous cycle: a disturbance that undoes an achieved
step is seen in the next S_t and the next plan starts from there.

Extension points for the agent (primitives, recovery):

* :class:`ActionExecutor` - ``execute(action, state) -> ActionOutcome``; wraps the primitives.
  ``ActionOutcome.failure`` is opaque to the driver (e.g. a ``recovery.Failure``).
* :class:`RecoveryHook` - ``decide(action, outcome, state) -> RecoveryDecision``:
  ``CONTINUE`` (routine replanning next cycle), ``RETRY`` (re-dispatch the same action next cycle
  without planning: an L1 local retry), ``REPLAN`` (recovery-triggered replanning: L2) or
  ``TERMINATE``. The default, :class:`DefaultRecovery`, continues on success and replans on
  failure.
* ``on_cycle`` - called with every :class:`CycleRecord` as soon as it is complete (traces).

Example:
    >>> driver = RecedingHorizonDriver(planner, state_source, executor)  # doctest: +SKIP
    >>> result = driver.run(spec)  # doctest: +SKIP
    >>> result.status, [str(c.action) for c in result.cycles]  # doctest: +SKIP
"""

from __future__ import annotations

import abc
import enum
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from anchor.errors import AnchorAdapterError, AnchorError, AnchorTypeError, AnchorValueError
from anchor.planning.planner import PlannedAction, Planner, PlanResult, PlanStatus
from anchor.planning.spec import TaskSpec
from anchor.predicates.state import Atom, SymbolicState

__all__ = [
    "ActionExecutor",
    "ActionOutcome",
    "CycleRecord",
    "CycleTimings",
    "DefaultRecovery",
    "DriverResult",
    "DriverStatus",
    "RecedingHorizonDriver",
    "RecoveryDecision",
    "RecoveryHook",
    "ReplanKind",
    "StateSource",
]

StateSource = Callable[[], SymbolicState]
"""Produces the current S_t = G(A_t) (re-anchoring included); called once per cycle."""


@dataclass(frozen=True, slots=True)
class ActionOutcome:
    """What happened when one action was executed."""

    success: bool
    """Whether the primitive reports success (the next S_t is still the judge of the effects)."""
    message: str = ""
    """Human-readable detail."""
    failure: object | None = None
    """Opaque failure information for the recovery hook (e.g. a ``Failure`` value); the driver
    only stores it."""
    duration_s: float | None = None
    """How long the primitive ran [s], if the executor measured it."""


class RecoveryDecision(enum.Enum):
    """What the loop does after an outcome."""

    CONTINUE = "continue"
    """Routine receding-horizon replanning at the next cycle."""
    RETRY = "retry"
    """Re-dispatch the same action at the next cycle without planning (L1 local retry)."""
    REPLAN = "replan"
    """Recovery-triggered replanning at the next cycle (L2 task-level recovery)."""
    TERMINATE = "terminate"
    """Stop the episode as a failure."""


class ReplanKind(enum.Enum):
    """Why the plan used in a cycle was made."""

    INITIAL = "initial"
    """The first cycle of the episode."""
    ROUTINE = "routine"
    """Routine receding-horizon replanning after a nominal step."""
    RECOVERY = "recovery"
    """Replanning requested by the recovery hook after a failure (L2)."""
    RETRY = "retry"
    """No planning: the previous action was re-dispatched (L1)."""


class ActionExecutor(abc.ABC):
    """Executes one planned action on the robot (the primitives plug in here)."""

    @abc.abstractmethod
    def execute(self, action: PlannedAction, state: SymbolicState) -> ActionOutcome:
        """Run ``action`` once, starting from S_t = ``state``.

        Args:
            action: The first action of the current plan, e.g. ``(grasp orange)``.
            state: The state the plan was made from.

        Returns:
            The outcome; failures are outcomes, not exceptions (an escaping exception is wrapped
            into :class:`~anchor.errors.AnchorAdapterError` and ends the run).
        """


class RecoveryHook(abc.ABC):
    """Maps an outcome to a :class:`RecoveryDecision` (the recovery policy plugs in here)."""

    @abc.abstractmethod
    def decide(
        self, action: PlannedAction, outcome: ActionOutcome, state: SymbolicState
    ) -> RecoveryDecision:
        """Decide what the loop does next after ``action`` produced ``outcome`` from ``state``."""

    def reset(self) -> None:  # noqa: B027 - optional hook with a no-op default
        """Called once at the start of every run (clear retry counters here)."""


class DefaultRecovery(RecoveryHook):
    """Continue after a success; replan after a failure; terminate after too many in a row.

    Args:
        max_consecutive_failures: Failures in a row tolerated before terminating.
    """

    def __init__(self, max_consecutive_failures: int = 3) -> None:
        if not isinstance(max_consecutive_failures, int) or max_consecutive_failures < 1:
            raise AnchorValueError(
                f"max_consecutive_failures must be an int >= 1, got {max_consecutive_failures!r}"
            )
        self.max_consecutive_failures = max_consecutive_failures
        self._failures = 0

    def reset(self) -> None:
        """Clear the failure counter."""
        self._failures = 0

    def decide(
        self, action: PlannedAction, outcome: ActionOutcome, state: SymbolicState
    ) -> RecoveryDecision:
        """CONTINUE on success, REPLAN on failure, TERMINATE past the failure budget."""
        if outcome.success:
            self._failures = 0
            return RecoveryDecision.CONTINUE
        self._failures += 1
        if self._failures >= self.max_consecutive_failures:
            return RecoveryDecision.TERMINATE
        return RecoveryDecision.REPLAN


class DriverStatus(enum.Enum):
    """How a run ended."""

    SUCCEEDED = "succeeded"
    """The goal holds in S_t."""
    UNREACHABLE = "unreachable"
    """The planner proved the goal unreachable from S_t."""
    TERMINATED = "terminated"
    """The recovery hook terminated the run."""
    PLANNER_FAILED = "planner_failed"
    """The planner timed out or failed on too many consecutive cycles."""
    CYCLE_BUDGET = "cycle_budget"
    """``max_cycles`` cycles ran without reaching the goal."""
    TIME_BUDGET = "time_budget"
    """``max_wall_s`` elapsed without reaching the goal."""


@dataclass(frozen=True, slots=True)
class CycleTimings:
    """Durations of one cycle's phases [s] (wall clock of the driver's clock)."""

    observe_s: float
    """Getting S_t from the state source."""
    plan_s: float
    """The planner call (0 on a RETRY cycle or when the goal already held)."""
    execute_s: float
    """The executor call."""
    total_s: float
    """The whole cycle, including the driver's own bookkeeping and the hooks."""


@dataclass(frozen=True, slots=True)
class CycleRecord:
    """Everything that happened in one cycle t."""

    index: int
    """Cycle number, from 0."""
    state_t: float
    """Timestamp of S_t [s] (``SymbolicState.t``)."""
    atoms: tuple[Atom, ...]
    """The atoms of S_t, sorted."""
    goal_satisfied: bool
    """Whether the goal held in S_t (then no action was dispatched)."""
    replan: ReplanKind
    """Why this cycle's plan was made (or RETRY when no planning happened)."""
    plan_result: PlanResult | None
    """The planner's result (``None`` on RETRY cycles and when the goal held)."""
    action: PlannedAction | None
    """The dispatched action, if any."""
    outcome: ActionOutcome | None
    """The executor's outcome, if an action was dispatched."""
    decision: RecoveryDecision | None
    """The recovery hook's decision, if an action was dispatched."""
    timings: CycleTimings
    """Phase durations of this cycle."""

    @property
    def problem_hash(self) -> str:
        """Hash of the cycle's ``problem.pddl`` (empty when no planning happened)."""
        return self.plan_result.problem_hash if self.plan_result is not None else ""

    @property
    def plan(self) -> tuple[PlannedAction, ...]:
        """The plan made this cycle (empty when no planning happened)."""
        return self.plan_result.plan if self.plan_result is not None else ()


@dataclass(frozen=True, slots=True)
class DriverResult:
    """The result of one run of the receding-horizon loop."""

    status: DriverStatus
    """How the run ended."""
    cycles: tuple[CycleRecord, ...]
    """One record per cycle, in order."""
    final_state: SymbolicState | None
    """The last S_t read (``None`` if no state was read)."""
    wall_s: float
    """Duration of the run [s]."""
    message: str = ""
    """Human-readable detail on how it ended."""
    spec: TaskSpec | None = field(default=None, repr=False)
    """The task that was run."""

    @property
    def succeeded(self) -> bool:
        """Whether the goal was reached."""
        return self.status is DriverStatus.SUCCEEDED

    @property
    def actions(self) -> tuple[PlannedAction, ...]:
        """Every dispatched action, in order."""
        return tuple(c.action for c in self.cycles if c.action is not None)

    @property
    def recovery_replans(self) -> int:
        """How many cycles planned because the recovery hook asked for it."""
        return sum(c.replan is ReplanKind.RECOVERY for c in self.cycles)


class RecedingHorizonDriver:
    """Runs Algorithm 1: observe, plan, dispatch the first action, repeat until the goal holds.

    Args:
        planner: Plans from a task and S_t (e.g. ``FastDownwardPlanner``).
        state_source: Returns the current S_t; called once at the start of every cycle.
        executor: Executes one action.
        recovery: Decides what follows an outcome; defaults to :class:`DefaultRecovery`.
        max_cycles: Cycle budget (a cycle observes S_t and dispatches at most one action).
        max_wall_s: Wall-clock budget for the run [s]; checked at the start of every cycle.
        max_planner_failures: Consecutive planner TIMEOUT/ERROR cycles tolerated.
        on_cycle: Called with each completed :class:`CycleRecord` (e.g. a trace writer).
        clock: Monotonic clock [s]; injectable for tests.
    """

    def __init__(
        self,
        planner: Planner,
        state_source: StateSource,
        executor: ActionExecutor,
        *,
        recovery: RecoveryHook | None = None,
        max_cycles: int = 50,
        max_wall_s: float = 600.0,
        max_planner_failures: int = 2,
        on_cycle: Callable[[CycleRecord], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not isinstance(planner, Planner):
            raise AnchorTypeError(f"planner must be a Planner, got {type(planner).__name__}")
        if not callable(state_source):
            raise AnchorTypeError("state_source must be a callable returning a SymbolicState")
        if not isinstance(executor, ActionExecutor):
            raise AnchorTypeError(
                f"executor must be an ActionExecutor, got {type(executor).__name__}"
            )
        if recovery is not None and not isinstance(recovery, RecoveryHook):
            raise AnchorTypeError(f"recovery must be a RecoveryHook, got {type(recovery).__name__}")
        if not isinstance(max_cycles, int) or max_cycles < 1:
            raise AnchorValueError(f"max_cycles must be an int >= 1, got {max_cycles!r}")
        if not max_wall_s > 0:
            raise AnchorValueError(f"max_wall_s must be > 0 s, got {max_wall_s!r}")
        if not isinstance(max_planner_failures, int) or max_planner_failures < 1:
            raise AnchorValueError(
                f"max_planner_failures must be an int >= 1, got {max_planner_failures!r}"
            )
        self.planner = planner
        self.state_source = state_source
        self.executor = executor
        self.recovery = recovery if recovery is not None else DefaultRecovery()
        self.max_cycles = max_cycles
        self.max_wall_s = float(max_wall_s)
        self.max_planner_failures = max_planner_failures
        self.on_cycle = on_cycle
        self.clock = clock

    def run(self, spec: TaskSpec) -> DriverResult:
        """Run the loop for ``spec`` until the goal holds or a stop condition fires.

        Returns:
            The status, every cycle's record and the last S_t.

        Raises:
            AnchorTypeError: ``spec`` is not a TaskSpec.
            AnchorAdapterError: The state source or the executor raised, or returned the wrong
                type (the message names the cycle and the action).
        """
        if not isinstance(spec, TaskSpec):
            raise AnchorTypeError(f"run expects a TaskSpec, got {type(spec).__name__}")
        self.recovery.reset()
        clock = self.clock
        start = clock()
        cycles: list[CycleRecord] = []
        state: SymbolicState | None = None
        pending_retry: PlannedAction | None = None
        next_kind = ReplanKind.INITIAL
        planner_failures = 0

        def finish(status: DriverStatus, message: str) -> DriverResult:
            return DriverResult(status, tuple(cycles), state, clock() - start, message, spec)

        for index in range(self.max_cycles):
            if clock() - start > self.max_wall_s:
                return finish(DriverStatus.TIME_BUDGET, f"{self.max_wall_s} s budget exhausted")
            t0 = clock()
            state = self._observe(index)
            t1 = clock()
            atoms = tuple(sorted(state.atoms))
            if state.satisfies(spec.goal):
                record = CycleRecord(
                    index, state.t, atoms, True, next_kind, None, None, None, None,
                    CycleTimings(t1 - t0, 0.0, 0.0, clock() - t0),
                )  # fmt: skip
                self._emit(cycles, record)
                return finish(DriverStatus.SUCCEEDED, f"goal holds after {index} cycle(s)")
            result: PlanResult | None = None
            plan_s = 0.0
            if pending_retry is not None:
                action, kind = pending_retry, ReplanKind.RETRY
            else:
                kind = next_kind
                tp = clock()
                result = self.planner.plan(spec, state)
                plan_s = clock() - tp
                if result.status is not PlanStatus.SOLVED or not result.plan:
                    record = CycleRecord(
                        index, state.t, atoms, False, kind, result, None, None, None,
                        CycleTimings(t1 - t0, plan_s, 0.0, clock() - t0),
                    )  # fmt: skip
                    self._emit(cycles, record)
                    if result.status is PlanStatus.UNSOLVABLE:
                        return finish(DriverStatus.UNREACHABLE, result.message or "no plan exists")
                    planner_failures += 1
                    if planner_failures >= self.max_planner_failures:
                        return finish(
                            DriverStatus.PLANNER_FAILED,
                            f"planner {result.status.value} on {planner_failures} consecutive "
                            f"cycle(s): {result.message}",
                        )
                    continue
                planner_failures = 0
                action = result.plan[0]
            te = clock()
            outcome = self._execute(index, action, state)
            execute_s = clock() - te
            decision = self.recovery.decide(action, outcome, state)
            if not isinstance(decision, RecoveryDecision):
                raise AnchorAdapterError(
                    f"recovery hook returned {decision!r}, expected a RecoveryDecision"
                )
            record = CycleRecord(
                index, state.t, atoms, False, kind, result, action, outcome, decision,
                CycleTimings(t1 - t0, plan_s, execute_s, clock() - t0),
            )  # fmt: skip
            self._emit(cycles, record)
            pending_retry = action if decision is RecoveryDecision.RETRY else None
            if decision is RecoveryDecision.TERMINATE:
                return finish(
                    DriverStatus.TERMINATED, f"terminated after {action}: {outcome.message}"
                )
            next_kind = (
                ReplanKind.RECOVERY if decision is RecoveryDecision.REPLAN else ReplanKind.ROUTINE
            )
        return finish(DriverStatus.CYCLE_BUDGET, f"{self.max_cycles} cycle(s) without the goal")

    def _observe(self, index: int) -> SymbolicState:
        try:
            state = self.state_source()
        except AnchorError:
            raise
        except Exception as exc:
            raise AnchorAdapterError(
                f"state source raised {type(exc).__name__} at cycle {index}: {exc}"
            ) from exc
        if not isinstance(state, SymbolicState):
            raise AnchorAdapterError(
                f"state source returned {type(state).__name__} at cycle {index}, "
                "expected a SymbolicState"
            )
        return state

    def _execute(self, index: int, action: PlannedAction, state: SymbolicState) -> ActionOutcome:
        try:
            outcome = self.executor.execute(action, state)
        except AnchorError:
            raise
        except Exception as exc:
            raise AnchorAdapterError(
                f"executor raised {type(exc).__name__} on {action} at cycle {index}: {exc}"
            ) from exc
        if not isinstance(outcome, ActionOutcome):
            raise AnchorAdapterError(
                f"executor returned {type(outcome).__name__} for {action} at cycle {index}, "
                "expected an ActionOutcome"
            )
        return outcome

    def _emit(self, cycles: list[CycleRecord], record: CycleRecord) -> None:
        cycles.append(record)
        if self.on_cycle is not None:
            self.on_cycle(record)
