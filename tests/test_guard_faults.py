"""Stop on timeout, transient retries and reading validation in the guard; the fault injector."""

from __future__ import annotations

import contextlib
import dataclasses
import math
import threading
import time

import numpy as np
import pytest

from anchor.agent import AgentConfig, AnchorAgent, EpisodeResult
from anchor.errors import AnchorAdapterError, AnchorTimeoutError, AnchorValueError
from anchor.geometry import Pose2, Pose3
from anchor.planning import ReferencePlanner, TaskObject, TaskSpec
from anchor.planning.planner import PlanResult, PlanStatus
from anchor.predicates.state import Atom
from anchor.primitives.guard import AdapterTimeouts, GuardedRobot, mark_inline
from anchor.testing import (
    FaultInjector,
    FaultKind,
    Hang,
    InjectedFaultRecord,
    ScriptedScene,
)
from anchor.testing.scripted import ScriptedArm, ScriptedBase
from anchor.types import GripperReading, MotionResult, MotionStatus

FAST = AdapterTimeouts(
    query_s=0.5, observe_s=0.5, propose_s=0.5, motion_grace_s=0.1, stop_grace_s=0.3, retries=0
)


class OverlapBase(ScriptedBase):
    """A base double that records when each navigate_to runs and how many run at once."""

    def __init__(self, scene: ScriptedScene) -> None:
        super().__init__(scene)
        self.active = 0
        self.most_active = 0
        self.stop_times: list[float] = []
        self._lock = threading.Lock()

    def navigate_to(self, goal, *, via=(), timeout_s=60.0):
        with self._lock:
            self.active += 1
            self.most_active = max(self.most_active, self.active)
        try:
            return super().navigate_to(goal, via=via, timeout_s=timeout_s)
        finally:
            with self._lock:
                self.active -= 1

    def stop(self) -> None:
        self.stop_times.append(time.monotonic())
        super().stop()


class OverlapArm(ScriptedArm):
    def __init__(self, scene: ScriptedScene) -> None:
        super().__init__(scene)
        self.active = 0
        self.most_active = 0
        self._lock = threading.Lock()

    def move_to(self, T_armbase_ee, *, timeout_s=10.0):
        with self._lock:
            self.active += 1
            self.most_active = max(self.most_active, self.active)
        try:
            return super().move_to(T_armbase_ee, timeout_s=timeout_s)
        finally:
            with self._lock:
                self.active -= 1


def overlap_robot():
    scene = ScriptedScene()
    scene.base = OverlapBase(scene)
    scene.arm = OverlapArm(scene)
    return scene


def test_a_hung_navigation_is_stopped_within_the_grace_time_and_blocks_new_motions():
    scene = overlap_robot()
    hang = Hang(30.0)  # a dead controller: ignores stop
    scene.base.navigate.extend([hang])
    guard = GuardedRobot(scene.robot(), FAST)
    t0 = time.monotonic()
    with pytest.raises(AnchorTimeoutError, match=r"base.stop\(\) commanded.*refused until"):
        guard.navigate_to(Pose2(1.0, 0.0, 0.0), timeout_s=0.1)
    limit = 0.1 + FAST.motion_grace_s
    (stopped_at,) = scene.base.stop_times
    assert limit <= stopped_at - t0 <= limit + FAST.stop_grace_s
    assert guard.stops == ["base.navigate_to"]
    # while the hung call runs, a new motion never reaches the adapter; reads still do
    with pytest.raises(AnchorAdapterError, match="refused"):
        guard.navigate_to(Pose2(2.0, 0.0, 0.0), timeout_s=0.1)
    assert len(scene.base.navigation_commands) == 1
    assert guard.pose() == scene.base_pose
    hang.release()
    time.sleep(0.05)
    assert guard.navigate_to(Pose2(2.0, 0.0, 0.0), timeout_s=0.1).ok
    assert scene.base.most_active == 1


def test_a_stoppable_hang_returns_after_the_stop_and_the_next_motion_runs():
    scene = overlap_robot()
    hang = Hang(30.0, stoppable=True)
    scene.arm.move.extend([hang])
    guard = GuardedRobot(scene.robot(), FAST)
    T = Pose3.from_translation((0.4, 0.0, 0.2))
    with pytest.raises(AnchorTimeoutError, match=r"arm\.stop.*returned after the stop"):
        guard.move_to(T, timeout_s=0.1)
    assert hang.stopped and ("stop", None) in scene.arm.calls
    t0 = time.monotonic()
    assert guard.move_to(T, timeout_s=0.1).ok
    assert time.monotonic() - t0 < FAST.stop_grace_s  # not refused, not waited on
    assert scene.arm.most_active == 1


def test_an_arm_left_at_the_default_stop_is_named_in_the_timeout():
    scene = ScriptedScene()

    class OldArm(ScriptedArm):
        stop = ScriptedArm.__mro__[1].stop  # the interface's no-op default

    scene.arm = OldArm(scene)
    scene.arm.move.extend([Hang(0.6)])
    guard = GuardedRobot(scene.robot(), FAST)
    with pytest.raises(AnchorTimeoutError, match="no-op default"):
        guard.move_to(Pose3.from_translation((0.4, 0.0, 0.2)), timeout_s=0.1)


def test_transient_faults_are_retried_a_bounded_number_of_times():
    scene = ScriptedScene()
    scene.base.navigate.extend([RuntimeError("CAN frame lost")] * 2)
    guard = GuardedRobot(scene.robot(), AdapterTimeouts(retries=2))
    assert guard.navigate_to(Pose2(1.0, 0.0, 0.0)).ok
    assert guard.transient_faults == {"base.navigate_to": 2}
    scene.base.navigate.extend([RuntimeError("CAN frame lost")] * 3)
    with pytest.raises(AnchorAdapterError, match="failed 3 attempts"):
        guard.navigate_to(Pose2(2.0, 0.0, 0.0))
    assert len(scene.base.navigation_commands) == 1 + 2 + 3


def test_a_timeout_is_reported_as_a_timeout_after_its_retries():
    scene = ScriptedScene()
    # hangs far longer than the timeout (each ends when the guard's stop() arrives): on a
    # starved CPU a 0.3 s hang could finish before the waiting thread woke at 0.05 s
    scene.base.navigate.extend([Hang(5.0, stoppable=True) for _ in range(3)])
    guard = GuardedRobot(scene.robot(), dataclasses.replace(FAST, retries=2))
    with pytest.raises(AnchorTimeoutError, match="failed 3 attempts"):
        guard.navigate_to(Pose2(1.0, 0.0, 0.0), timeout_s=0.05)
    assert guard.stops == ["base.navigate_to"] * 3


def test_invalid_readings_are_rejected_before_they_reach_the_caller():
    scene = ScriptedScene()
    scene.add_object("orange", "orange", (1.0, 0.0, 0.45), (0.07, 0.07, 0.07))
    good = scene.observation(("orange",))
    far = dataclasses.replace(
        good.detections[0],
        points_world=good.detections[0].points_world + np.array([50.0, 0.0, 0.0]),
    )
    scene.perception.frames.extend(
        [
            dataclasses.replace(good, timestamp=math.nan),
            dataclasses.replace(good, detections=(far,)),
        ]
    )
    scene.arm.close.extend([GripperReading(0.5, 0.9, True)])
    scene.base.navigate.extend([MotionResult(MotionStatus.SUCCEEDED, "", math.nan)])
    guard = GuardedRobot(scene.robot(), AdapterTimeouts(retries=0))
    with pytest.raises(AnchorAdapterError, match="invalid reading: timestamp nan"):
        guard.observe(["orange"])
    with pytest.raises(AnchorAdapterError, match="detection 'orange' has points"):
        guard.observe(["orange"])
    obs = guard.observe(["orange"])  # the next frame is the scene's own
    assert obs.detections and math.isfinite(obs.timestamp)
    with pytest.raises(AnchorAdapterError, match=r"gripper width 0\.5"):
        guard.close_gripper()
    with pytest.raises(AnchorAdapterError, match="duration_s = nan"):
        guard.navigate_to(Pose2(1.0, 0.0, 0.0))


def test_adapter_timeouts_reject_bad_values():
    with pytest.raises(AnchorValueError, match="retries"):
        AdapterTimeouts(retries=-1)
    with pytest.raises(AnchorValueError, match="stop_grace_s"):
        AdapterTimeouts(stop_grace_s=0.0)


# -- the fault injector -----------------------------------------------------------------------
def test_injector_is_seeded_and_lower_rates_fault_a_subset():
    def faults(rate: float, seed: int) -> list[tuple[int, str, FaultKind]]:
        scene = ScriptedScene()
        injector = FaultInjector(scene.robot(), rate, seed=seed, kinds=("raise", "corrupt"))
        robot = injector.robot()
        for _ in range(200):
            with contextlib.suppress(Exception):
                robot.base.pose()
        return [(f.call, f.method, f.kind) for f in injector.faults]

    low, high = faults(0.05, 3), faults(0.2, 3)
    assert low == faults(0.05, 3)
    assert set(low) <= set(high) and len(high) > len(low) > 0
    assert low != faults(0.05, 4)
    assert 0.1 < len(high) / 200 < 0.3


def test_injector_validates_its_arguments():
    robot = ScriptedScene().robot()
    with pytest.raises(AnchorValueError, match=r"in \[0, 1\]"):
        FaultInjector(robot, 1.5)
    with pytest.raises(AnchorValueError, match="unknown method"):
        FaultInjector(robot, rates={"base.fly": 0.1})
    with pytest.raises(AnchorValueError, match="unknown fault kind"):
        FaultInjector(robot, kinds=("explode",))


def test_every_corrupted_reading_is_rejected_by_the_guard():
    scene = ScriptedScene()
    scene.add_object("orange", "orange", (1.0, 0.0, 0.45), (0.07, 0.07, 0.07))
    injector = FaultInjector(scene.robot(), 1.0, kinds=("corrupt",))
    guard = GuardedRobot(injector.robot(), AdapterTimeouts(retries=0))
    calls = [
        guard.pose,
        guard.gripper,
        guard.close_gripper,
        lambda: guard.observe(["orange"]),
        lambda: guard.navigate_to(Pose2(0.5, 0.0, 0.0)),
        lambda: guard.move_to(Pose3.from_translation((0.4, 0.0, 0.2))),
        lambda: guard.propose(np.zeros((5, 3))),
    ]
    for call in calls:
        with pytest.raises((AnchorAdapterError, AnchorValueError)):
            call()
    # an observation without detections gets a NaN timestamp, also rejected
    with pytest.raises(AnchorAdapterError, match="timestamp"):
        guard.observe(["cat"])


def test_an_injected_hang_on_an_inline_adapter_runs_in_a_worker_and_is_stopped():
    scene = ScriptedScene()
    mark_inline(scene.base, scene.arm, scene.perception, scene.grasps)
    injector = FaultInjector(
        scene.robot(), rates={"base.navigate_to": 1.0}, kinds=("hang",), hang_s=20.0
    )
    guard = GuardedRobot(injector.robot(), dataclasses.replace(FAST, motion_limit_s=0.2))
    seen: list[str] = []
    pose = scene.base.pose

    def spy() -> Pose2:
        seen.append(threading.current_thread().name)
        return pose()

    scene.base.pose = spy  # type: ignore[method-assign]
    t0 = time.monotonic()
    with pytest.raises(AnchorTimeoutError, match="returned after the stop"):
        guard.navigate_to(Pose2(1.0, 0.0, 0.0), timeout_s=60.0)
    assert time.monotonic() - t0 < 0.2 + FAST.stop_grace_s + 0.5  # motion_limit_s caps the wait
    assert ("stop", None) in scene.base.calls and scene.base.navigation_commands == []
    guard.pose()  # the other calls stay inline
    assert seen == [threading.current_thread().name]


# inline adapters have no wall-clock limit: only injected hangs wait these out (short, so the
# episodes stay fast); the stop grace stays long enough for a stopped hang's worker to return
EPISODE_TIMEOUTS = AdapterTimeouts(
    query_s=0.1, observe_s=0.1, propose_s=0.1, motion_grace_s=0.1, motion_limit_s=0.1,
    stop_grace_s=0.3, retries=2,
)  # fmt: skip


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


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_episodes_with_faulty_adapters_end_with_a_result_and_a_complete_trace(seed):
    scene = room()
    mark_inline(scene.base, scene.arm, scene.perception, scene.grasps)
    injector = FaultInjector(scene.robot(), 0.08, seed=seed, hang_s=1.0)
    timeouts = EPISODE_TIMEOUTS
    agent = AnchorAgent(
        injector.robot(),
        planner=ReferencePlanner(),
        config=AgentConfig(adapter_timeouts=timeouts),  # fault-free, this episode succeeds
    )
    result = agent.run("put the orange in the bowl")
    assert isinstance(result, EpisodeResult)
    assert result.trace[-1].kind == "end" and len(result.trace) == result.cycles + 1
    assert sum(injector.counts().values()) > 0
    assert result.success, result.reason  # 8 % of calls faulty: absorbed by the retries


SPEC = TaskSpec(
    (TaskObject("orange", "item", "orange"), TaskObject("bowl", "container", "bowl")),
    frozenset({Atom("in", ("orange", "bowl"))}),
)


def test_an_unsolvable_state_after_a_solvable_one_is_re_observed():
    from anchor.agent import _ReobservingPlanner

    class Flaky(ReferencePlanner):
        def __init__(self) -> None:
            super().__init__()
            self.unsolvable = 1

        def plan(self, spec, state):
            if state.holds("found", "orange") and self.unsolvable:
                self.unsolvable -= 1
                return PlanResult(PlanStatus.UNSOLVABLE, message="proved unsolvable")
            return super().plan(spec, state)

    scene = room()
    agent = AnchorAgent(scene.robot(), planner=Flaky(), config=AgentConfig())
    result = agent.run("put the orange in the bowl")
    assert result.success, result.reason
    notes = [r.note for r in result.trace if "re-observing" in r.note]
    assert len(notes) == 1 and "gained ['(found orange)']" in notes[0]
    # a state unsolvable from the first cycle is not a contradiction: it ends the episode
    planner = _ReobservingPlanner(Flaky(), 2)
    from anchor.predicates.state import SymbolicState

    state = SymbolicState(0.0, frozenset({Atom("found", ("orange",))}), {})
    assert planner.plan(SPEC, state).status is PlanStatus.UNSOLVABLE


def test_a_corrupted_reading_never_reaches_the_world_model():
    from anchor.predicates.evaluator import PredicateEvaluator
    from anchor.primitives import WorldModel
    from anchor.testing import scripted_shell

    scene = ScriptedScene()
    scene.add_object("orange", "orange", (1.0, 0.0, 0.45), (0.07, 0.07, 0.07))
    injector = FaultInjector(scene.robot(), rates={"perception.observe": 1.0}, kinds=("corrupt",))
    guard = GuardedRobot(injector.robot(), AdapterTimeouts(retries=1))
    world = WorldModel(guard, SPEC, PredicateEvaluator(shell=scripted_shell()))
    with pytest.raises(AnchorAdapterError, match="failed 2 attempts"):
        world.perceive()
    assert world.anchors is None and world.observations == 0 and not world.tracker.anchors()
    # the same frames uncorrupted: the orange is found
    injector.rates["perception.observe"] = 0.0
    world.refresh(3)
    assert world.holds("found", "orange")


def test_a_faulty_episode_on_inline_adapters_is_deterministic_per_seed():
    def run() -> tuple[list[tuple[str, str, tuple[str, ...]]], list[InjectedFaultRecord]]:
        scene = room()
        mark_inline(scene.base, scene.arm, scene.perception, scene.grasps)
        injector = FaultInjector(scene.robot(), 0.08, seed=5, hang_s=1.0)
        timeouts = EPISODE_TIMEOUTS
        agent = AnchorAgent(
            injector.robot(),
            planner=ReferencePlanner(),
            config=AgentConfig(adapter_timeouts=timeouts),
        )
        result = agent.run("put the orange in the bowl")
        return [(r.action, r.outcome, r.atoms) for r in result.trace], injector.faults

    first, second = run(), run()
    assert first == second and any(f.kind is FaultKind.HANG for f in first[1])
