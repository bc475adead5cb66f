"""The closed-loop ANCHOR agent: Algorithm 1 with the primitives and minimum-responsible-layer recovery.

:class:`AnchorAgent` builds on :class:`~anchor.planning.receding.RecedingHorizonDriver`: every
cycle it re-anchors (one observation through the guarded adapters: tracker, occupancy grid,
scene-graph belief, A_t) and evaluates S_t = G(A_t); the driver stops when the goal holds, else
plans from S_t and dispatches only the first action to the matching primitive. A failed primitive
returns a typed :class:`~anchor.recovery.Failure`; the :class:`~anchor.recovery.RecoveryPolicy`
decides L1 (re-dispatch the same action next cycle without replanning, after re-perception and,
for a coordination-layer failure of ``grasp``/``place``, a local re-alignment; only if its
preconditions still hold in the refreshed S_t, otherwise escalate), L2 (forget the stale
anchors of the action's objects, refresh, replan: e.g. ``grasp`` reverts to ``obj_find``) or
terminate. Every cycle becomes a :class:`~anchor.trace.TraceRecord`; ``on_event`` reports progress
live.

Ablations (:class:`AgentConfig`): ``base_alignment=False`` navigates to the detection's endpoint
and grasps from there (``align`` drives to a naive stand-off pose; ``aligned`` is taken to be
``near``); ``hierarchical_recovery=False`` terminates on the first anomaly.
"""

from __future__ import annotations

import dataclasses
import enum
import itertools
import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from anchor.alignment.refine import BasePoseRefiner, RefinerConfig
from anchor.errors import AnchorError, AnchorTypeError, AnchorValueError
from anchor.geometry import FloatArray, Pose3, points_in_box
from anchor.interfaces import Robot
from anchor.planning.planner import PlannedAction, Planner, PlanResult, PlanStatus
from anchor.planning.receding import (
    ActionExecutor,
    ActionOutcome,
    CycleRecord,
    DriverStatus,
    RecedingHorizonDriver,
    RecoveryHook,
    ReplanKind,
)
from anchor.planning.receding import RecoveryDecision as DriverDecision
from anchor.planning.spec import TaskSpec
from anchor.predicates.evaluator import PredicateEvaluator
from anchor.predicates.state import ROBOT, Atom, SymbolicState
from anchor.predicates.thresholds import Thresholds
from anchor.primitives.align import Align
from anchor.primitives.context import (
    ArmPathCheck,
    Primitive,
    PrimitiveConfig,
    PrimitiveResult,
    WorldModel,
)
from anchor.primitives.find import ObjFind
from anchor.primitives.grasp import Grasp, hand_boxes
from anchor.primitives.guard import AdapterTimeouts, GuardedRobot
from anchor.primitives.place import Place
from anchor.reachability.shell import DualEllipsoidShell, Ellipsoid
from anchor.recovery.failures import Failure, FailureKind, RecoveryLayer
from anchor.recovery.policy import (
    NoRecoveryPolicy,
    RecoveryConfig,
    RecoveryDecision,
    RecoveryPolicy,
    TerminationCause,
)
from anchor.trace import STAGES, TraceRecord, stage_of
from anchor.world.scene_graph import SceneGraph

__all__ = [
    "AgentConfig",
    "AgentEvent",
    "AgentEventKind",
    "AnchorAgent",
    "EpisodeResult",
    "EpisodeStatus",
    "shrunk_shell",
]


class EpisodeStatus(enum.Enum):
    """How an episode ended."""

    SUCCEEDED = "succeeded"
    """The goal holds in S_t."""
    GOAL_UNREACHABLE = "goal_unreachable"
    """The planner proved the goal unreachable from S_t."""
    TARGET_MISSING = "target_missing"
    """Exploration was exhausted without a stable anchor of the target."""
    BUDGET_EXHAUSTED = "budget_exhausted"
    """The cycle, wall-clock or L2 replan budget ran out."""
    TERMINATED_ON_FAILURE = "terminated_on_failure"
    """The recovery policy terminated on an anomaly (the no-recovery ablation)."""
    ERROR = "error"
    """The episode could not run (instruction not understood, planner broken, perception dead)."""


@dataclass(frozen=True, slots=True)
class AgentConfig:
    """Budgets, timeouts and ablation switches of :class:`AnchorAgent`."""

    base_alignment: bool = True
    """Operability-aware base alignment; ``False``: drive to the detection's endpoint."""
    hierarchical_recovery: bool = True
    """L1/L2 recovery; ``False``: terminate on the first anomaly."""
    max_cycles: int = 40
    """Cycle budget (one S_t and at most one dispatched action per cycle)."""
    wall_clock_s: float = 1800.0
    """Wall-clock budget of an episode [s] (host clock)."""
    find_timeout_s: float = 600.0
    """Wall-clock budget of one ``obj_find`` run [s]."""
    align_timeout_s: float = 120.0
    """Wall-clock budget of one ``align`` run [s]."""
    grasp_timeout_s: float = 120.0
    """Wall-clock budget of one ``grasp`` run [s]."""
    place_timeout_s: float = 120.0
    """Wall-clock budget of one ``place`` run [s]."""
    retry_budget: int = 2
    """N: L1 attempts per action before escalating to L2."""
    max_l2_replans: int = 4
    """L2 recovery replans per episode before terminating."""
    seed: int = 0
    """Seed of every stochastic step (the refiner's swarms)."""
    observe_retries: int = 1
    """Extra attempts at the cycle's observation when the perception adapter fails."""
    unsolvable_reobservations: int = 2
    """Re-observations per episode when the planner proves S_t unsolvable right after a cycle
    whose S_t it solved (the contradiction is taken for a corrupted reading; the next cycle
    observes afresh, and an S_t still unsolvable then ends the episode)."""
    primitives: PrimitiveConfig = field(default_factory=PrimitiveConfig)
    """Settings of the four primitives."""
    adapter_timeouts: AdapterTimeouts = field(default_factory=AdapterTimeouts)
    """Host-side timeouts of adapter calls."""
    refiner: RefinerConfig | None = None
    """Base-pose refiner settings (``None``: defaults with ``seed``)."""
    use_arm_model: bool = True
    """IK-check grasp and drop poses with the URDF's arm model when it loads (else the shell)."""

    def __post_init__(self) -> None:
        for name in (
            "max_cycles",
            "retry_budget",
            "max_l2_replans",
            "observe_retries",
            "unsolvable_reobservations",
        ):
            value = getattr(self, name)
            low = 1 if name == "max_cycles" else 0
            if not isinstance(value, int) or value < low:
                raise AnchorValueError(f"AgentConfig.{name} must be an int >= {low}, got {value!r}")
        for name in (
            "wall_clock_s",
            "find_timeout_s",
            "align_timeout_s",
            "grasp_timeout_s",
            "place_timeout_s",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value > 0 and not math.isnan(value)):
                raise AnchorValueError(f"AgentConfig.{name} must be > 0 s, got {value!r}")

    def timeout_for(self, action: str) -> float:
        """The wall-clock budget [s] of one run of ``action``."""
        return {
            "obj_find": self.find_timeout_s,
            "align": self.align_timeout_s,
            "grasp": self.grasp_timeout_s,
            "place": self.place_timeout_s,
        }.get(action, self.align_timeout_s)


class AgentEventKind(enum.Enum):
    """What an :class:`AgentEvent` reports."""

    CYCLE_START = "cycle_start"
    """A cycle began (S_t about to be observed)."""
    PREDICATES = "predicates"
    """Atoms changed since the previous cycle (``data``: ``added``, ``removed``)."""
    ACTION = "action"
    """An action was dispatched (``data``: ``action``, ``mode``)."""
    OUTCOME = "outcome"
    """An action finished (``data``: ``action``, ``success``, ``geometry``)."""
    FAILURE = "failure"
    """A failure was detected (``data``: the failure record)."""
    RECOVERY = "recovery"
    """The recovery policy decided (``data``: the decision record)."""
    DONE = "done"
    """The episode ended (``data``: ``status``, ``success``)."""


_log = logging.getLogger("anchor.agent")
"""Every :class:`AgentEvent` is also logged here (the record carries ``anchor_event``, the kind,
and ``anchor_data``, the event's data); ``on_event`` is called as well."""

_EVENT_LEVELS = {
    AgentEventKind.CYCLE_START: logging.DEBUG,
    AgentEventKind.PREDICATES: logging.DEBUG,
    AgentEventKind.ACTION: logging.INFO,
    AgentEventKind.OUTCOME: logging.INFO,
    AgentEventKind.FAILURE: logging.WARNING,
    AgentEventKind.RECOVERY: logging.WARNING,
    AgentEventKind.DONE: logging.INFO,
}
"""Log level of each event kind (failures and recovery decisions are warnings)."""


@dataclass(frozen=True, slots=True)
class AgentEvent:
    """One live progress report."""

    kind: AgentEventKind
    """What happened."""
    cycle: int
    """Cycle index."""
    t: float
    """Robot time [s] of the latest observation."""
    message: str
    """One line for humans."""
    data: Mapping[str, Any] = field(default_factory=dict)
    """Details (JSON-ready)."""


@dataclass(frozen=True, slots=True, eq=False)
class EpisodeResult:
    """The outcome of :meth:`AnchorAgent.run`."""

    success: bool
    """Whether the goal was reached."""
    status: EpisodeStatus
    """How the episode ended."""
    reason: str
    """Why, in words."""
    cycles: int
    """Cycles run."""
    steps: int
    """Actions dispatched (retries included)."""
    robot_time_s: float
    """Robot time from the first to the last observation [s] (observation timestamps)."""
    wall_time_s: float
    """Host wall-clock time of the episode [s]."""
    trace: tuple[TraceRecord, ...]
    """Every cycle's record plus the end record."""
    stages: Mapping[str, bool | None]
    """Per stage (find, align, grasp, place): succeeded, failed, or ``None`` if never attempted."""
    spec: TaskSpec | None = None
    """The task that was run."""
    final_atoms: tuple[str, ...] = ()
    """The last S_t's true atoms."""
    episode: str = ""
    """Episode id (shared by the trace records)."""


_PRECONDITIONS: Mapping[str, Callable[[SymbolicState, tuple[str, ...]], bool]] = MappingProxyType(
    {
        "obj_find": lambda s, a: True,
        "align": lambda s, a: s.holds("found", a[0]),
        "grasp": lambda s, a: s.holds("aligned", ROBOT, a[0]) and s.holds("handempty", ROBOT),
        "place": lambda s, a: s.holds("holding", ROBOT, a[0]) and s.holds("aligned", ROBOT, a[1]),
    }
)
"""The fixed domain's preconditions (``domain.pddl``), checked before an L1 retry."""


@dataclass(frozen=True, slots=True)
class _PreconditionsLost:
    action: str
    reason: str


@dataclass(slots=True)
class _CycleInfo:
    state: SymbolicState | None = None
    base_pose: list[float] | None = None
    result: PrimitiveResult | None = None
    failure: Failure | None = None
    decision: RecoveryDecision | None = None
    skipped: bool = False
    base_pose_after: list[float] | None = None
    notes: list[str] = field(default_factory=list)


class _Episode(ActionExecutor, RecoveryHook):
    """One episode's glue: state source, executor and recovery hook for the driver."""

    def __init__(
        self,
        agent: AnchorAgent,
        world: WorldModel,
        primitives: Mapping[str, Primitive],
        policy: RecoveryPolicy,
        episode: str,
    ) -> None:
        self.agent = agent
        self.world = world
        self.primitives = primitives
        self.policy = policy
        self.episode = episode
        self.infos: list[_CycleInfo] = []
        self.pending_retry = False
        self.realign_pending = False
        self.last_decision: RecoveryDecision | None = None
        self.previous_atoms: frozenset[Atom] = frozenset()
        self.observe_error: AnchorError | None = None

    # -- state source --------------------------------------------------------------------
    def state(self) -> SymbolicState:
        cycle = len(self.infos)
        info = _CycleInfo()
        self.infos.append(info)
        self.agent._emit(AgentEventKind.CYCLE_START, cycle, self.world.t_last, f"cycle {cycle}")
        attempts = self.agent.config.observe_retries + 1
        for attempt in range(attempts):
            try:
                state = self.world.refresh(1)
                break
            except AnchorError as exc:
                self.observe_error = exc
                info.notes.append(f"observation attempt {attempt + 1} failed: {exc}")
                if attempt == attempts - 1:
                    raise
        if not self.agent.config.base_alignment:
            state = _aligned_is_near(state)
        info.state = state
        if self.world.anchors is not None:
            info.base_pose = self.world.anchors.robot.base_pose.as_array().tolist()
        added = sorted(str(a) for a in state.atoms - self.previous_atoms)
        removed = sorted(str(a) for a in self.previous_atoms - state.atoms)
        if added or removed:
            self.agent._emit(
                AgentEventKind.PREDICATES,
                cycle,
                state.t,
                " ".join([*(f"+{a}" for a in added), *(f"-{a}" for a in removed)]),
                {"added": added, "removed": removed},
            )
        self.previous_atoms = frozenset(state.atoms)
        return state

    # -- executor ------------------------------------------------------------------------
    def execute(self, action: PlannedAction, state: SymbolicState) -> ActionOutcome:
        info = self.infos[-1]
        cycle = len(self.infos) - 1
        text = str(action)
        retry = self.pending_retry
        self.pending_retry = False
        check = _PRECONDITIONS.get(action.name)
        if retry and check is not None and not check(state, action.args):
            info.skipped = True
            why = f"L1 retry of {text} skipped: its preconditions no longer hold in S_t"
            return ActionOutcome(False, why, _PreconditionsLost(text, why), 0.0)
        primitive = self.primitives.get(action.name)
        if primitive is None:
            raise AnchorValueError(
                f"no primitive for action {action.name!r}; known: {sorted(self.primitives)}"
            )
        mode = "l1_retry" if retry else "plan"
        self.agent._emit(
            AgentEventKind.ACTION, cycle, state.t, f"{mode}: {text}", {"action": text, "mode": mode}
        )
        realign = self.realign_pending and retry
        self.realign_pending = False
        result = None
        if realign:
            result = self._realign(action, text)
        if result is None:
            result = primitive.run(
                self.world, action.args, self.agent.config.timeout_for(action.name)
            )
        info.result = result
        try:
            info.base_pose_after = self.world.robot.pose().as_array().tolist()
        except AnchorError as exc:
            info.notes.append(f"pose after the action unavailable: {exc}")
        self.agent._emit(
            AgentEventKind.OUTCOME,
            cycle,
            self.world.t_last,
            f"{text} {'succeeded' if result.ok else 'failed'}: {result.message}",
            {"action": text, "success": result.ok, "geometry": dict(result.geometry)},
        )
        if result.ok:
            self.policy.notify_success(text)
            return ActionOutcome(True, result.message, None, result.duration_s)
        failure = result.failure
        assert failure is not None
        info.failure = failure
        self.agent._emit(
            AgentEventKind.FAILURE,
            cycle,
            failure.time,
            f"{failure.kind.value} ({failure.responsible_layer.value}): {failure.message}",
            failure.to_dict(),
        )
        return ActionOutcome(False, failure.message, failure, result.duration_s)

    def _realign(self, action: PlannedAction, text: str) -> PrimitiveResult | None:
        """L1 re-alignment before retrying a manipulation whose coordination layer failed.

        ``align`` on the manipulated object (the container for ``place``): a local refinement
        and a short SE(2) motion, with no exploration. Returns its failure (attributed to the
        retried action), or ``None`` to go on with the retry.
        """
        target = {"grasp": 0, "place": 1}.get(action.name)
        aligner = self.primitives.get("align")
        if target is None or aligner is None or not self.agent.config.base_alignment:
            return None
        result = aligner.run(
            self.world, (action.args[target],), self.agent.config.timeout_for("align")
        )
        if result.ok or result.failure is None:
            return None
        failure = dataclasses.replace(
            result.failure, action=text, message=f"re-alignment failed: {result.failure.message}"
        )
        return PrimitiveResult.failed(failure, realign=True, **dict(result.geometry))

    # -- recovery hook -------------------------------------------------------------------
    def reset(self) -> None:
        self.policy.reset()

    def decide(
        self, action: PlannedAction, outcome: ActionOutcome, state: SymbolicState
    ) -> DriverDecision:
        if outcome.success:
            return DriverDecision.CONTINUE
        info = self.infos[-1]
        cycle = len(self.infos) - 1
        if isinstance(outcome.failure, _PreconditionsLost):
            decision = self.policy.escalate(outcome.failure.action, outcome.failure.reason)
        elif isinstance(outcome.failure, Failure):
            decision = self.policy.decide(outcome.failure)
        else:
            decision = self.policy.decide(
                Failure(FailureKind.ADAPTER_ERROR, str(action), {}, outcome.message, state.t)
            )
        info.decision = decision
        self.last_decision = decision
        self.agent._emit(
            AgentEventKind.RECOVERY,
            cycle,
            self.world.t_last,
            f"{decision.layer.value} (attempt {decision.attempt}): {decision.reason}",
            decision.to_dict(),
        )
        if decision.layer is RecoveryLayer.L1:
            self.pending_retry = True
            self.realign_pending = "realign" in decision.steps
            return DriverDecision.RETRY
        if decision.layer is RecoveryLayer.L2:
            failure = outcome.failure if isinstance(outcome.failure, Failure) else None
            self._refresh_for_replan(action, failure)
            return DriverDecision.REPLAN
        return DriverDecision.TERMINATE

    def _refresh_for_replan(self, action: PlannedAction, failure: Failure | None) -> None:
        """L2: forget the stale anchors so S_t is re-derived.

        The object a failure names (``evidence["object"]``, e.g. the item that slipped) is
        forgotten, else every (not held) object argument of the action.
        """
        named = failure.evidence.get("object") if failure is not None else None
        names = (str(named),) if isinstance(named, str) else action.args
        for name in names:
            if name == ROBOT or self.world.held == name:
                continue
            self.world.forget(name)
        self.world.evaluator.reset()

    # -- trace ---------------------------------------------------------------------------
    def record(self, rec: CycleRecord, wall: float) -> TraceRecord:
        info = self.infos[rec.index] if rec.index < len(self.infos) else _CycleInfo()
        geometry: dict[str, Any] = {}
        if info.base_pose is not None:
            geometry["base_pose"] = info.base_pose
        if info.result is not None:
            geometry.update(dict(info.result.geometry))
        if info.base_pose_after is not None:
            geometry["base_pose_after"] = info.base_pose_after
        mode = "l1_retry" if rec.replan is ReplanKind.RETRY else ("plan" if rec.action else "")
        outcome = ""
        if rec.outcome is not None:
            outcome = "succeeded" if rec.outcome.success else "failed"
        action = "" if rec.action is None or info.skipped else str(rec.action)
        if info.skipped:
            outcome = "skipped"
        t = info.state.t if info.state is not None else rec.state_t
        return TraceRecord.cycle_record(
            self.episode,
            rec.index,
            t,
            info.state,
            problem_hash=rec.problem_hash,
            plan=tuple(str(a) for a in rec.plan),
            mode=mode,
            action=action,
            outcome=outcome,
            failure=info.failure,
            decision=info.decision,
            timings={
                "perceive_s": rec.timings.observe_s,
                "plan_s": rec.timings.plan_s,
                "execute_s": rec.timings.execute_s,
                "cycle_s": rec.timings.total_s,
            },
            geometry=geometry,
            wall=wall,
            note="; ".join(
                [*info.notes, *([rec.plan_result.message] if rec.plan_result is not None else [])]
            ).strip("; "),
        )


class _ReobservingPlanner(Planner):
    """The agent's planner as the driver sees it: a contradicting unsolvable S_t is re-observed.

    When the inner planner proves S_t unsolvable although it solved the S_t of an earlier cycle,
    one of the two states is wrong: the world did not become impossible in one action, a reading
    did (a corrupted observation the guards did not catch). The result is then an ``ERROR``
    (the driver's transient planner failure: it observes again next cycle) naming the atoms that
    changed, at most once in a row and ``budget`` times per episode; an S_t still unsolvable after
    the re-observation is reported as it is.
    """

    def __init__(self, inner: Planner, budget: int) -> None:
        super().__init__(cache_size=0, validate=False)
        self.inner = inner
        self.left = budget
        self._solved: frozenset[Atom] | None = None
        self._reobserved = False

    def plan(self, spec: TaskSpec, state: SymbolicState) -> PlanResult:
        result = self.inner.plan(spec, state)
        if result.status is not PlanStatus.UNSOLVABLE:
            if result.status is PlanStatus.SOLVED:
                self._solved, self._reobserved = frozenset(state.atoms), False
            return result
        before = self._solved
        if before is None or self._reobserved or self.left <= 0:
            return result
        self.left -= 1
        self._reobserved = True
        gained = sorted(str(a) for a in state.atoms - before)
        lost = sorted(str(a) for a in before - state.atoms)
        return dataclasses.replace(
            result,
            status=PlanStatus.ERROR,
            message=(
                f"S_t proved unsolvable ({result.message}) after a solvable S_t "
                f"(gained {gained}, lost {lost}): re-observing before ending the episode"
            ),
        )

    def _solve(self, problem: Any) -> Any:  # pragma: no cover - plan() never calls it
        raise AnchorValueError("_ReobservingPlanner delegates plan() and never solves itself")


def _aligned_is_near(state: SymbolicState) -> SymbolicState:
    """The base-alignment ablation's state: ``aligned`` replaced by ``near`` (grasp from there)."""
    atoms = {a for a in state.atoms if a.predicate != "aligned"}
    atoms |= {Atom("aligned", a.args) for a in state.atoms if a.predicate == "near"}
    return SymbolicState(state.t, frozenset(atoms), state.evidence)


def _offset_ellipsoid(ellipsoid: Ellipsoid, delta_m: float) -> Ellipsoid:
    """The ellipsoid with every semi-axis changed by ``delta_m`` [m] (same centre and axes)."""
    eig, vec = np.linalg.eigh(ellipsoid.matrix)
    axes = 1.0 / np.sqrt(eig) + delta_m
    return Ellipsoid(ellipsoid.center, vec @ np.diag(1.0 / axes**2) @ vec.T)


def shrunk_shell(shell: DualEllipsoidShell, margin_m: float) -> DualEllipsoidShell:
    """The shell with about ``margin_m`` [m] of clearance on both surfaces.

    The outer semi-axes are shortened and the inner ones lengthened by the margin. The refiner aims at it so that a refined pose leaves the margin the ``aligned`` predicate
    demands (points ``shell_margin_m`` around the target inside the shell). A shell whose outer
    ellipsoid is thinner than the margin is returned unchanged.
    """
    if margin_m <= 0.0 or float(np.min(shell.outer.semi_axes)) <= 2.0 * margin_m:
        return shell
    inner = None if shell.inner is None else _offset_ellipsoid(shell.inner, margin_m)
    return DualEllipsoidShell(
        _offset_ellipsoid(shell.outer, -margin_m),
        inner,
        shell.mu_threshold,
        shell.robot,
        shell.arm_base_frame,
        shell.ee_frame,
        shell.fit,
        shell.sampling,
    )


def _load_shell(robot: Robot, thresholds: Thresholds) -> DualEllipsoidShell:
    path = robot.model.shell_path
    if path is not None and Path(path).exists():
        return DualEllipsoidShell.from_json(Path(path))
    return DualEllipsoidShell(Ellipsoid.sphere(np.zeros(3), thresholds.max_reach_m))


class _ArmIK:
    """The arm model's IK (``restarts=4``) as a feasibility test, memoised on the pose's bytes.

    The solve is deterministic (fixed seeds) and the primitives ask about the same poses many
    times (feasibility, clearance, retries). A caller about to test a ranked list of poses in
    order (the grasp choice) announces it with :meth:`expect`; a miss on an announced pose then
    solves it with all the announced ones after it (at most :attr:`batch_max`) in one
    :meth:`~anchor.reachability.kinematics.ArmModel.ik_many` call, whose results are those of
    solving the poses one by one. One call beats several smaller ones even when half of its
    poses are never asked about: a solve costs about 8 ms plus 0.25 ms per pose (X5, 4 seeds).
    """

    batch_max = 128
    """Most poses solved in one :meth:`~anchor.reachability.kinematics.ArmModel.ik_many` call."""

    def __init__(self, arm: Any) -> None:
        self.arm = arm
        self._memo: dict[bytes, Any] = {}
        self._upcoming: list[tuple[bytes, Pose3]] = []
        self._position: dict[bytes, int] = {}

    @staticmethod
    def _key(T: Pose3) -> bytes:
        return T.rotation.tobytes() + T.translation.tobytes()

    def expect(self, poses: Sequence[Pose3]) -> None:
        """Announce the poses (arm-base frame) about to be tested, in order."""
        self._upcoming = [(self._key(T), T) for T in poses]
        self._position = {}
        for i, (key, _) in enumerate(self._upcoming):
            self._position.setdefault(key, i)

    def solution(self, T: Pose3) -> Any:
        """The :class:`~anchor.reachability.kinematics.IKResult` of ``T`` (arm-base frame)."""
        key = self._key(T)
        hit = self._memo.get(key)
        if hit is not None:
            return hit
        if len(self._memo) >= 4096:
            self._memo.clear()
        i = self._position.get(key)
        if i is None:
            hit = self.arm.ik(T, restarts=4)
            self._memo[key] = hit
            return hit
        batch: dict[bytes, Pose3] = {}
        for k, pose in self._upcoming[i:]:
            if k not in self._memo and k not in batch:
                batch[k] = pose
                if len(batch) >= self.batch_max:
                    break
        for k, res in zip(batch, self.arm.ik_many(list(batch.values()), restarts=4), strict=True):
            self._memo[k] = res
        return self._memo[key]

    def __call__(self, T: Pose3) -> bool:
        """Whether ``T`` (arm-base frame) has a collision-free IK solution."""
        return bool(self.solution(T).success)


LOAD_CLEARANCE_M = 0.02
"""A load carried in the hand keeps this far from the robot's own body [m] (its box is the
held object's anchor box, which the depth error at the grasp leaves about 1 cm loose)."""

LOAD_SAMPLE_M = 0.02
"""Spacing of the points that stand for a carried load's box in the body test [m] (at most the
body margin, so no body box slips between them)."""

ARM_CLEARANCE_M = 0.03
"""Arm motions keep the links this far from every observed obstacle point [m]: the obstacle
map keeps one point per 3 cm voxel (up to 2.6 cm from the surface it stands for) and the
D435i's depth error at 1 m is about 1 cm (1 % RMS, Intel's datasheet)."""


class AnchorAgent:
    """The closed loop of paper Algorithm 1 with hierarchical recovery.

    Args:
        robot: The robot's adapters and model (:class:`~anchor.interfaces.Robot`).
        generator: Instruction -> :class:`~anchor.planning.TaskSpec` (default: the template
            generator).
        planner: The planner (default: Fast Downward, ``seq-sat-lama-2011``).
        policy: The recovery policy (default: :class:`~anchor.recovery.RecoveryPolicy` with the
            config's N; :class:`~anchor.recovery.NoRecoveryPolicy` when
            ``config.hierarchical_recovery`` is off).
        config: Budgets, timeouts, ablation switches.
        thresholds: Predicate thresholds (default :class:`~anchor.predicates.Thresholds`).
        on_event: Called with every :class:`AgentEvent` (exceptions it raises are recorded in
            :attr:`callback_errors` and otherwise ignored).
        scene_graph_factory: Builds the episode's scene graph (rooms, regions, priors) for
            belief-guided exploration; ``None``: no regions (nearest frontier first).
        ik_check: ``f(T_armbase_ee) -> bool`` for grasp and drop poses; default: the URDF's
            :class:`~anchor.reachability.kinematics.ArmModel` IK when it loads, else membership
            in the shell's outer ellipsoid.
    """

    def __init__(
        self,
        robot: Robot,
        *,
        generator: Any | None = None,
        planner: Planner | None = None,
        policy: RecoveryPolicy | None = None,
        config: AgentConfig | None = None,
        thresholds: Thresholds | None = None,
        on_event: Callable[[AgentEvent], None] | None = None,
        scene_graph_factory: Callable[[], SceneGraph] | None = None,
        ik_check: Callable[[Pose3], bool] | None = None,
    ) -> None:
        if not isinstance(robot, Robot):
            raise AnchorTypeError(f"robot must be an anchor.interfaces.Robot, got {robot!r}")
        self.robot = robot
        self.config = AgentConfig() if config is None else config
        if not isinstance(self.config, AgentConfig):
            raise AnchorTypeError(f"config must be an AgentConfig, got {type(config).__name__}")
        self.thresholds = Thresholds() if thresholds is None else thresholds
        if generator is None:
            from anchor.planning.generators import TemplateProblemGenerator

            generator = TemplateProblemGenerator()
        self.generator = generator
        if planner is None:
            from anchor.planning.fast_downward import FastDownwardPlanner

            planner = FastDownwardPlanner()
        if not isinstance(planner, Planner):
            raise AnchorTypeError(f"planner must be a Planner, got {type(planner).__name__}")
        self.planner = planner
        recovery = RecoveryConfig(self.config.retry_budget, self.config.max_l2_replans)
        if not self.config.hierarchical_recovery:
            policy = NoRecoveryPolicy(recovery)
        elif policy is None:
            policy = RecoveryPolicy(recovery)
        if not isinstance(policy, RecoveryPolicy):
            raise AnchorTypeError(f"policy must be a RecoveryPolicy, got {type(policy).__name__}")
        self.policy = policy
        self.on_event = on_event
        self.scene_graph_factory = scene_graph_factory
        self.callback_errors: list[str] = []
        self.shell = _load_shell(robot, self.thresholds)
        self._ik: Callable[[Pose3], bool] | None = ik_check
        self._arm_model: Any = False
        self._arm_ik: _ArmIK | None = None
        self._episodes = itertools.count()
        self._cycle = 0
        self.world: WorldModel | None = None
        """The world model of the running (or last) episode: A_t, the occupancy grid, the
        anchors, for viewers and debugging (``None`` before the first :meth:`run`)."""

    # -- helpers -------------------------------------------------------------------------
    def _emit(
        self,
        kind: AgentEventKind,
        cycle: int,
        t: float,
        message: str,
        data: Mapping[str, Any] | None = None,
    ) -> None:
        level = _EVENT_LEVELS[kind]
        if _log.isEnabledFor(level):
            _log.log(
                level,
                "cycle %d t=%.2f %s: %s",
                cycle,
                t,
                kind.value,
                message,
                extra={"anchor_event": kind.value, "anchor_data": dict(data or {})},
            )
        if self.on_event is None:
            return
        try:
            t = t if math.isfinite(t) else 0.0
            self.on_event(AgentEvent(kind, cycle, t, message, dict(data or {})))
        except Exception as exc:  # a user's callback must not break the loop
            self.callback_errors.append(f"{kind.value}: {type(exc).__name__}: {exc}")

    def _arm(self) -> Any:
        """The URDF's :class:`~anchor.reachability.kinematics.ArmModel`, or ``None``."""
        if self._arm_model is False:
            model = self.robot.model
            self._arm_model = None
            if self.config.use_arm_model and Path(model.urdf_path).exists():
                try:
                    from anchor.reachability.kinematics import ArmModel

                    self._arm_model = ArmModel.from_urdf(
                        model.urdf_path, model.arm_base_frame, model.ee_frame
                    )
                except AnchorError:
                    self._arm_model = None
        return self._arm_model

    def _ik_solution(self, arm: Any, T_armbase_ee: Pose3) -> Any:
        """``arm.ik(T, restarts=4)``, memoised (see :class:`_ArmIK`)."""
        if self._arm_ik is None or self._arm_ik.arm is not arm:
            self._arm_ik = _ArmIK(arm)
        return self._arm_ik.solution(T_armbase_ee)

    def ik_check(self) -> Callable[[Pose3], bool]:
        """``f(T_armbase_ee) -> bool``: the arm model's IK when the URDF loads, else the shell."""
        if self._ik is not None:
            return self._ik
        shell = self.shell

        def in_shell(T: Pose3) -> bool:
            return bool(shell.d_out(T.translation[None])[0] <= 1.0)

        check: Callable[[Pose3], bool] = in_shell
        arm = self._arm()
        if arm is not None:
            if self._arm_ik is None or self._arm_ik.arm is not arm:
                self._arm_ik = _ArmIK(arm)
            check = self._arm_ik
        self._ik = check
        return check

    def arm_clearance(self) -> Callable[[Pose3, Any], bool] | None:
        """``f(T_armbase_ee, obstacles_armbase (N, 3)) -> bool`` from the arm model, or ``None``.

        Solves IK for the pose and checks that no obstacle point (the latest depth cloud without
        the target) lies within ``ARM_CLEARANCE_M`` of the arm's links up to the wrist (their
        collision geometries' boxes, :meth:`~anchor.reachability.ArmModel.points_near_links`).
        The hand beyond the wrist (housing and fingers) is checked by the grasp primitive's box
        model (:func:`~anchor.primitives.grasp.hand_clear`), which knows the open stroke and the
        object it closes on.
        """
        arm = self._arm()
        if arm is None:
            return None

        def clear(T: Pose3, obstacles: Any) -> bool:
            pts = np.asarray(obstacles, dtype=np.float64).reshape(-1, 3)
            if pts.shape[0] == 0:
                return True
            ik = self._ik_solution(arm, T)
            if not ik.success:
                return False
            return bool(arm.points_near_links(ik.q, pts, ARM_CLEARANCE_M, hand=False) == 0)

        return clear

    def arm_path_clearance(self) -> ArmPathCheck | None:
        """``f(poses, obstacles_armbase (N, 3), load=None) -> bool`` along the arm's joint-space path.

        The arm moving through the TCP poses in order (arm-base frame; ``None`` is the stowed
        configuration ``home_q``) as a joint-space controller does: each pose's IK solution is
        the one nearest the previous configuration (as the reference adapter solves it), and the
        joints move linearly between them. Every configuration along the way, sampled so no joint
        moves more than 0.05 rad between samples, keeps the links ``ARM_CLEARANCE_M`` from every
        obstacle point, the test of :meth:`arm_clearance` at the goal. The open hand (:func:`~anchor.primitives.grasp.hand_boxes`: fingers and housing,
        grown by ``hand_clearance_m``) holds at most ``max_obstacle_points`` of them at every
        configuration too, except on a segment that starts or ends at a given pose: the final
        approach and the first move away, where the hand is at the object by design (the grasp's
        :func:`~anchor.primitives.grasp.hand_clear` checks that approach). ``load``, the box
        ``(2, 3)`` (lo, hi) of a carried object in the TCP frame, keeps ``LOAD_CLEARANCE_M`` from
        the robot's own body (:meth:`~anchor.reachability.ArmModel.body_boxes`) at every
        configuration, and holds at most ``max_obstacle_points`` obstacle points where the hand
        is checked: a bottle swung from the stowed arm to a drop pose beside the body must not
        sweep through the head or a hip. ``None`` without an arm model.
        """
        arm = self._arm()
        if arm is None:
            return None
        step_rad = 0.05
        pcfg = self.config.primitives
        boxes = hand_boxes(float(self.robot.model.gripper_max_width_m), pcfg)
        hand_lo = boxes[:, 0] - pcfg.hand_clearance_m
        hand_hi = boxes[:, 1] + pcfg.hand_clearance_m

        def hand_hits(T: Any, pts: Any) -> int:
            local = (pts - T.translation) @ T.rotation
            near = local[points_in_box(local, hand_lo.min(axis=0), hand_hi.max(axis=0))]
            if near.shape[0] == 0:
                return 0
            inside = np.all(
                (near[:, None, :] >= hand_lo[None]) & (near[:, None, :] <= hand_hi[None]), axis=2
            )
            return int(np.count_nonzero(np.any(inside, axis=1)))

        body = arm.body_boxes()

        def load_points(load: Any) -> Any:
            box = np.asarray(load, dtype=np.float64).reshape(2, 3)
            axes = [
                np.linspace(lo, hi, max(2, math.ceil((hi - lo) / LOAD_SAMPLE_M) + 1))
                for lo, hi in zip(box[0], box[1], strict=True)
            ]
            grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
            return grid.reshape(-1, 3)

        def load_hits_body(T: Any, pts_tcp: Any) -> bool:
            pts = pts_tcp @ T.rotation.T + T.translation
            for _, T_geom, lo, hi in body:
                local = (pts - T_geom.translation) @ T_geom.rotation
                inside = (local >= lo - LOAD_CLEARANCE_M) & (local <= hi + LOAD_CLEARANCE_M)
                if bool(np.any(np.all(inside, axis=1))):
                    return True
            return False

        def load_hits(T: Any, box: Any, pts: Any) -> int:
            local = (pts - T.translation) @ T.rotation
            return int(np.count_nonzero(points_in_box(local, box[0], box[1])))

        def configurations(poses: Sequence[Pose3 | None]) -> list[Any] | None:
            qs = []
            q = np.asarray(arm.home_q, dtype=np.float64)
            for T in poses:
                if T is None:
                    q = np.asarray(arm.home_q, dtype=np.float64)
                else:
                    ik = arm.ik(T, q0=q, rng=0, restarts=1)
                    if not ik.success:
                        ik = arm.ik(T, q0=q, rng=0, restarts=8)
                    if not ik.success:
                        return None
                    q = np.asarray(ik.q, dtype=np.float64)
                qs.append(q)
            return qs

        def clear(
            poses: Sequence[Pose3 | None],
            obstacles_armbase: FloatArray,
            load: FloatArray | None = None,
        ) -> bool:
            pts = np.asarray(obstacles_armbase, dtype=np.float64).reshape(-1, 3)
            qs = configurations(poses)
            if qs is None:
                return False
            box = None if load is None else np.asarray(load, dtype=np.float64).reshape(2, 3)
            if pts.shape[0] == 0 and box is None:
                return True
            samples = [(qs[0][None], False)]
            last = len(qs) - 2
            for i, (a, b) in enumerate(itertools.pairwise(qs)):
                n = max(1, math.ceil(float(np.max(np.abs(b - a))) / step_rad))
                at_pose = (i == 0 and poses[0] is not None) or (i == last and poses[-1] is not None)
                samples.append((a + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a), not at_pose))
            load_pts = None if box is None else load_points(box)
            grown = None if box is None else box + np.array([[-1.0], [1.0]]) * ARM_CLEARANCE_M
            for segment, check_hand in samples:
                for q in segment:
                    # the TCP pose once per sample, for the hand's and the load's tests
                    T = arm.fk(q) if check_hand or load_pts is not None else None
                    if load_pts is not None and load_hits_body(T, load_pts):
                        return False
                    if pts.shape[0] == 0:
                        continue
                    if arm.points_near_links(q, pts, ARM_CLEARANCE_M, hand=False) > 0:
                        return False
                    if check_hand and hand_hits(T, pts) > pcfg.max_obstacle_points:
                        return False
                    if (
                        check_hand
                        and grown is not None
                        and load_hits(T, grown, pts) > pcfg.max_obstacle_points
                    ):
                        return False
            return True

        return clear

    def _spec(self, instruction: str | TaskSpec) -> TaskSpec:
        if isinstance(instruction, TaskSpec):
            return instruction
        if not isinstance(instruction, str):
            raise AnchorTypeError(
                f"run() takes an instruction string or a TaskSpec, got {type(instruction).__name__}"
            )
        spec = self.generator.generate(instruction)
        if not isinstance(spec, TaskSpec):
            raise AnchorTypeError(f"the generator returned {type(spec).__name__}, not a TaskSpec")
        return spec

    def build_primitives(self) -> dict[str, Primitive]:
        """The four primitives, configured for this agent (ablations applied)."""
        cfg = self.config
        refiner = fallback = None
        boxed: tuple[BasePoseRefiner, ...] = ()
        if cfg.base_alignment:
            refiner_cfg = cfg.refiner if cfg.refiner is not None else RefinerConfig(seed=cfg.seed)
            model = self.robot.model
            refiner = BasePoseRefiner(
                shrunk_shell(self.shell, 2.0 * self.thresholds.shell_margin_m),
                model.T_base_armbase,
                model.footprint_radius_m,
                refiner_cfg,
            )
            fallback = BasePoseRefiner(
                shrunk_shell(self.shell, self.thresholds.shell_margin_m),
                model.T_base_armbase,
                model.footprint_radius_m,
                refiner_cfg,
            )
            if model.footprint_box is not None:
                boxed = tuple(
                    BasePoseRefiner(
                        r.shell,
                        model.T_base_armbase,
                        model.footprint_radius_m,
                        refiner_cfg,
                        footprint_box=model.footprint_box,
                    )
                    for r in (refiner, fallback)
                )
        ik = self.ik_check()
        return {
            "obj_find": ObjFind(cfg.primitives, ik),
            "align": Align(
                cfg.primitives,
                refiner,
                fallback_refiner=fallback,
                box_refiners=boxed,
                use_refiner=cfg.base_alignment,
                rng=np.random.default_rng(cfg.seed),
                grasp_ik=ik,
                arm_clear=self.arm_clearance(),
            ),
            "grasp": Grasp(cfg.primitives, ik, arm_clear=self.arm_clearance()),
            "place": Place(cfg.primitives, ik),
        }

    # -- the loop ------------------------------------------------------------------------
    def run(self, instruction: str | TaskSpec) -> EpisodeResult:
        """Run one episode until the goal holds or a stop condition fires.

        Returns:
            The episode's result; adapter trouble, unsolvable tasks and exhausted budgets are
            statuses, never exceptions.

        Raises:
            AnchorTypeError: ``instruction`` is neither a string nor a TaskSpec.
        """
        start = time.monotonic()
        episode = f"episode-{self.config.seed}-{next(self._episodes)}"
        try:
            spec = self._spec(instruction)
        except AnchorTypeError:
            raise
        except AnchorError as exc:
            return self._finish(episode, None, [], EpisodeStatus.ERROR, str(exc), start, None)
        guarded = GuardedRobot(self.robot, self.config.adapter_timeouts)
        world = WorldModel(
            guarded,
            spec,
            PredicateEvaluator(self.thresholds, self.shell),
            tracker_config=self.thresholds.tracker_config(),
            scene_graph=None if self.scene_graph_factory is None else self.scene_graph_factory(),
            config=self.config.primitives,
        )
        world.arm_path_clear = self.arm_path_clearance()
        self.world = world
        glue = _Episode(self, world, self.build_primitives(), self.policy, episode)
        records: list[TraceRecord] = []

        def on_cycle(rec: CycleRecord) -> None:
            records.append(glue.record(rec, time.monotonic() - start))

        driver = RecedingHorizonDriver(
            _ReobservingPlanner(self.planner, self.config.unsolvable_reobservations),
            glue.state,
            glue,
            recovery=glue,
            max_cycles=self.config.max_cycles,
            max_wall_s=self.config.wall_clock_s,
            on_cycle=on_cycle,
        )
        try:
            result = driver.run(spec)
        except AnchorError as exc:
            failure = Failure(
                FailureKind.TIMEOUT if isinstance(exc, TimeoutError) else FailureKind.ADAPTER_ERROR,
                "",
                {"error": type(exc).__name__},
                str(exc),
                world.t_last,
            )
            return self._finish(
                episode, spec, records, EpisodeStatus.ERROR, str(exc), start, world, failure
            )
        status, reason = self._status(result.status, result.message, glue.last_decision)
        return self._finish(episode, spec, records, status, reason, start, world)

    @staticmethod
    def _status(
        status: DriverStatus, message: str, decision: RecoveryDecision | None
    ) -> tuple[EpisodeStatus, str]:
        if status is DriverStatus.SUCCEEDED:
            return EpisodeStatus.SUCCEEDED, message
        if status is DriverStatus.UNREACHABLE:
            return EpisodeStatus.GOAL_UNREACHABLE, message
        if status in (DriverStatus.CYCLE_BUDGET, DriverStatus.TIME_BUDGET):
            return EpisodeStatus.BUDGET_EXHAUSTED, message
        if status is DriverStatus.TERMINATED and decision is not None:
            cause = decision.cause
            reason = decision.reason
            if cause is TerminationCause.TARGET_MISSING:
                return EpisodeStatus.TARGET_MISSING, reason
            if cause is TerminationCause.BUDGET_EXHAUSTED:
                return EpisodeStatus.BUDGET_EXHAUSTED, reason
            return EpisodeStatus.TERMINATED_ON_FAILURE, reason
        return EpisodeStatus.ERROR, message

    def _finish(
        self,
        episode: str,
        spec: TaskSpec | None,
        records: list[TraceRecord],
        status: EpisodeStatus,
        reason: str,
        start: float,
        world: WorldModel | None,
        failure: Failure | None = None,
    ) -> EpisodeResult:
        wall = time.monotonic() - start
        t_first = world.t_first if world is not None else math.nan
        t_last = world.t_last if world is not None and world.observations else math.nan
        robot_time = t_last - t_first if math.isfinite(t_first) and math.isfinite(t_last) else 0.0
        t_end = t_last if math.isfinite(t_last) else 0.0
        success = status is EpisodeStatus.SUCCEEDED
        final_atoms = records[-1].atoms if records else ()
        end = TraceRecord(
            "end",
            episode,
            len(records),
            t_end,
            atoms=final_atoms,
            failure=failure,
            status=status.value,
            success=success,
            wall=wall,
            note=reason,
        )
        trace = (*records, end)
        stages: dict[str, bool | None] = {}
        for stage in STAGES:
            done: dict[str, bool] = {}
            for rec in records:
                if rec.action and stage_of(rec.action) == stage:
                    done[rec.action] = done.get(rec.action, False) or rec.outcome == "succeeded"
            stages[stage] = None if not done else all(done.values())
        steps = sum(1 for r in records if r.action)
        self._emit(
            AgentEventKind.DONE,
            len(records),
            t_end,
            f"{status.value}: {reason}",
            {"status": status.value, "success": success},
        )
        return EpisodeResult(
            success,
            status,
            reason,
            len(records),
            steps,
            robot_time,
            wall,
            trace,
            MappingProxyType(stages),
            spec,
            final_atoms,
            episode,
        )
