"""The OK-Robot* pipeline (paper §IV-B): OK-Robot's script on the agent's perception and memory.

Reproduces the sequence of ``ok-robot-hw/run.py::run``: navigate to the object, pick it up,
navigate to the receptacle, place it; each step once, no planner, no recovery.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from types import MappingProxyType
from typing import TYPE_CHECKING

from anchor.baselines.okrobot.config import OKRobotConfig
from anchor.baselines.okrobot.manipulation import OKRobotGrasp, OKRobotPlace
from anchor.baselines.okrobot.memory import OKRobotWorld
from anchor.baselines.okrobot.navigation import OKRobotNavigate
from anchor.errors import AnchorValueError
from anchor.geometry import Pose3
from anchor.interfaces import Robot
from anchor.primitives.context import Primitive
from anchor.primitives.find import ObjFind as ObjFindPrimitive
from anchor.world.scene_graph import SceneGraph

if TYPE_CHECKING:
    from anchor.agent import AgentConfig, EpisodeResult
    from anchor.predicates.thresholds import Thresholds

__all__ = ["OKRobotBaseline"]


class OKRobotBaseline:
    """OK-Robot* (paper §IV-B): OK-Robot's rules run open loop on the agent's stack.

    A fixed script, no planner, no recovery: ``obj_find(item)``, ``obj_find(container)``,
    ``navigate(item)`` (OK-Robot's endpoint rule, no base refinement), ``grasp(item)`` (OK-Robot's
    retry loop around its grasp ranking), ``navigate(container)``, ``place(item, container)``
    (the retry loop around its place point). A step's failure terminates the episode
    (:class:`~anchor.recovery.NoRecoveryPolicy`); the grasp and the place do not check their
    outcome (open loop), so an episode's success is the simulator's ground truth, not the trace.
    Both objects are localised before the robot picks anything up: OK-Robot looks the object and
    the receptacle up in the semantic memory it built before the task, and never searches with an
    item in the hand; here that memory is the agent's world model filled by the shared
    exploration (``obj_find``), hand empty.
    The perception, world model, exploration, IK check and thresholds are the agent's own
    (built by an :class:`~anchor.agent.AnchorAgent` with recovery off), so only the navigation
    endpoint, the manipulation retries, the grasp choice, the place point, the missing checks and
    the missing recovery differ. The trace has the agent's format, so :func:`anchor.trace.metrics`
    applies unchanged.

    Adaptations to this platform, each documented where it lives: the endpoint rule sees the
    shared grid plus OK-Robot's point-cloud obstacle map (:class:`OKRobotWorld`), inflated by the
    robot's own footprint; the wrist camera is aimed by the arm where OK-Robot tilts its head
    camera, and the base steps sideways where the Stretch drives along its axis
    (:mod:`anchor.baselines.okrobot.retry`); the hand's collision, width and IK checks stand in
    for AnyGrasp's collision detection (:class:`OKRobotGrasp`).

    Args:
        robot: The robot.
        config: Baseline settings.
        agent_config: The agent configuration whose stack is shared (recovery is forced off).
        scene_graph_factory: As for :class:`~anchor.agent.AnchorAgent`.
        ik_check: As for :class:`~anchor.agent.AnchorAgent` (default: the arm model's IK).
        thresholds: Predicate thresholds (default: the agent's).
    """

    def __init__(
        self,
        robot: Robot,
        config: OKRobotConfig | None = None,
        *,
        agent_config: AgentConfig | None = None,
        scene_graph_factory: Callable[[], SceneGraph] | None = None,
        ik_check: Callable[[Pose3], bool] | None = None,
        thresholds: Thresholds | None = None,
    ) -> None:
        from anchor.agent import AgentConfig as _AgentConfig
        from anchor.agent import AnchorAgent

        self.config = OKRobotConfig() if config is None else config
        base = _AgentConfig() if agent_config is None else agent_config
        self.agent = AnchorAgent(
            robot,
            config=dataclasses.replace(base, hierarchical_recovery=False),
            scene_graph_factory=scene_graph_factory,
            ik_check=ik_check,
            thresholds=thresholds,
        )
        self.robot = robot

    def script(self, item: str, container: str) -> list[tuple[str, tuple[str, ...]]]:
        """The fixed action sequence (primitive name, arguments)."""
        return [
            ("obj_find", (item,)),
            ("obj_find", (container,)),
            ("navigate", (item,)),
            ("grasp", (item,)),
            ("navigate", (container,)),
            ("place", (item, container)),
        ]

    def primitives(self) -> dict[str, Primitive]:
        """The primitives of the script (``obj_find`` is the agent's)."""
        prim_cfg = self.agent.config.primitives
        ik = self.agent.ik_check()
        return {
            "obj_find": ObjFindPrimitive(prim_cfg),
            "navigate": OKRobotNavigate(prim_cfg, self.config),
            "grasp": OKRobotGrasp(prim_cfg, ik, self.config, arm_clear=self.agent.arm_clearance()),
            "place": OKRobotPlace(prim_cfg, ik, self.config),
        }

    def run(self, instruction: str) -> EpisodeResult:
        """Run one episode of the script; failures end it (statuses, never exceptions)."""
        from anchor.agent import EpisodeResult, EpisodeStatus
        from anchor.predicates.evaluator import PredicateEvaluator
        from anchor.primitives.guard import GuardedRobot
        from anchor.recovery.policy import NoRecoveryPolicy, TerminationCause
        from anchor.trace import STAGES, TraceRecord, stage_of

        start = time.monotonic()
        agent = self.agent
        episode = f"okrobot-{self.config.seed}"
        spec = agent.generator.generate(instruction)
        goal = sorted(a for a in spec.goal if a.predicate == "in")
        if not goal:
            raise AnchorValueError(
                f"OK-Robot* runs pick-and-place tasks; {instruction!r} has no (in item container)"
            )
        item, container = goal[0].args
        guarded = GuardedRobot(self.robot, agent.config.adapter_timeouts)
        world = OKRobotWorld(
            guarded,
            spec,
            PredicateEvaluator(agent.thresholds, agent.shell),
            tracker_config=agent.thresholds.tracker_config(),
            scene_graph=None if agent.scene_graph_factory is None else agent.scene_graph_factory(),
            config=agent.config.primitives,
            okrobot=self.config,
        )
        prims = self.primitives()
        policy = NoRecoveryPolicy()
        steps = self.script(item, container)
        plan = tuple("(" + " ".join((n, *a)) + ")" for n, a in steps)
        records: list[TraceRecord] = []
        status, reason, success = EpisodeStatus.SUCCEEDED, "script completed", True
        for index, (name, args) in enumerate(steps):
            t0 = time.monotonic()
            state = world.refresh(1)
            t_obs = time.monotonic()
            timeout = (
                self.config.find_timeout_s if name == "obj_find" else self.config.step_timeout_s
            )
            result = prims[name].run(world, args, timeout)
            t_end = time.monotonic()
            decision = None
            if result.failure is not None:
                decision = policy.decide(result.failure)
            records.append(
                TraceRecord.cycle_record(
                    episode,
                    index,
                    state.t,
                    state,
                    plan=plan[index:],
                    mode="script",
                    action=plan[index],
                    outcome="succeeded" if result.ok else "failed",
                    failure=result.failure,
                    decision=decision,
                    timings={
                        "perceive_s": t_obs - t0,
                        "plan_s": 0.0,
                        "execute_s": t_end - t_obs,
                        "cycle_s": t_end - t0,
                    },
                    geometry=dict(result.geometry),
                    wall=t_end - start,
                )
            )
            if result.failure is not None:
                success = False
                cause = None if decision is None else decision.cause
                status = (
                    EpisodeStatus.TARGET_MISSING
                    if cause is TerminationCause.TARGET_MISSING
                    else EpisodeStatus.TERMINATED_ON_FAILURE
                )
                reason = f"{plan[index]}: {result.failure.kind.value}: {result.failure.message}"
                break
        wall = time.monotonic() - start
        t_first, t_last = world.t_first, world.t_last
        robot_time = t_last - t_first if math.isfinite(t_first) and math.isfinite(t_last) else 0.0
        t_end_robot = t_last if math.isfinite(t_last) else 0.0
        final_atoms = records[-1].atoms if records else ()
        end = TraceRecord(
            "end",
            episode,
            len(records),
            t_end_robot,
            atoms=final_atoms,
            status=status.value,
            success=success,
            wall=wall,
            note=reason,
        )
        stages: dict[str, bool | None] = {}
        for stage in STAGES:
            done = [r.outcome == "succeeded" for r in records if stage_of(r.action) == stage]
            stages[stage] = all(done) if done else None
        return EpisodeResult(
            success,
            status,
            reason,
            len(records),
            len(records),
            robot_time,
            wall,
            (*records, end),
            MappingProxyType(stages),
            spec,
            final_atoms,
            episode,
        )
