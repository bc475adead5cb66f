"""Run one method on one episode of the simulator: the trial function the executors map.

Every method gets the same simulator episode for the same :class:`TrialSpec` (scenario, level,
seed, category: :func:`anchor.sim.levels.episode`) and the same calibrated
:class:`~anchor.sim.SimSettings`; only the robot's software differs:

* ``okrobot`` — :class:`anchor.baselines.okrobot.OKRobotBaseline`;
* ``anchor`` — :class:`anchor.agent.AnchorAgent` with base alignment and hierarchical recovery;
* ``anchor_no_align`` — the agent with ``AgentConfig(base_alignment=False)``;
* ``anchor_no_recovery`` — the agent with ``AgentConfig(hierarchical_recovery=False)``.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable, Mapping
from typing import Any

from anchor.evaluation.protocol import Method, TrialSpec
from anchor.evaluation.trial import TrialJob, TrialOutcome, error_outcome
from anchor.world.scene_graph import SceneGraph

__all__ = ["BENCH_HOST_TIMEOUT_S", "run_method", "run_trial", "scene_graph_factory"]

BENCH_HOST_TIMEOUT_S = 300.0
"""Host-side adapter timeouts in the benchmark [s]: the simulator cannot hang, so the guards are
loosened to keep machine load from changing any outcome (results depend on the seed only)."""


def scene_graph_factory(scenario: Any) -> Callable[[], SceneGraph]:
    """The scene graph every method starts from: the scenario's rooms and regions, no objects.

    Each region starts at the uninformative target-existence prior 0.5; observation updates it
    (room -> region layout as a semantic map would give it, nothing about where the target is).
    """

    def build() -> SceneGraph:
        graph = SceneGraph()
        for room in scenario.rooms:
            graph.add_room(room.id, room.box)
        for region in scenario.regions:
            graph.add_region(region.room, region.id, region.box, prior=0.5)
        return graph

    return build


def run_method(method: Method, spec: TrialSpec, settings: Any) -> Any:
    """Build the episode of ``spec`` with ``settings`` and run ``method`` on it.

    Returns:
        The episode result (``success``, ``status``, ``trace``): an
        :class:`anchor.agent.EpisodeResult`.
    """
    from anchor.agent import AgentConfig, AnchorAgent
    from anchor.baselines.okrobot import OKRobotBaseline, OKRobotConfig
    from anchor.primitives.guard import AdapterTimeouts
    from anchor.sim import load_scenario
    from anchor.sim.levels import episode

    scenario = load_scenario(spec.scenario)
    setup = episode(scenario, spec.level, spec.seed, spec.category, settings=settings)
    robot = setup.make_sim(settings).robot()
    graphs = scene_graph_factory(setup.scenario)
    timeouts = AdapterTimeouts(*(BENCH_HOST_TIMEOUT_S,) * 4)
    if method is Method.OKROBOT:
        return OKRobotBaseline(
            robot,
            OKRobotConfig(seed=spec.seed),
            agent_config=AgentConfig(seed=spec.seed, adapter_timeouts=timeouts),
            scene_graph_factory=graphs,
        ).run(setup.instruction)
    config = AgentConfig(
        base_alignment=method is not Method.ANCHOR_NO_ALIGN,
        hierarchical_recovery=method is not Method.ANCHOR_NO_RECOVERY,
        seed=spec.seed,
        adapter_timeouts=timeouts,
    )
    return AnchorAgent(robot, config=config, scene_graph_factory=graphs).run(setup.instruction)


def run_trial(job: TrialJob) -> TrialOutcome:
    """Run one trial; an exception is caught and reported as an ``"error"`` outcome.

    The episode is built from ``job.spec`` alone, so the same spec gives the same episode for
    every method and on every worker.
    """
    spec = job.spec
    start = time.perf_counter()
    try:
        records, success, status = _run(spec, job.settings)
    except Exception:
        return error_outcome(spec, traceback.format_exc(), time.perf_counter() - start)
    return TrialOutcome(spec, success, status, records, time.perf_counter() - start)


def _run(
    spec: TrialSpec, settings_map: Mapping[str, Any]
) -> tuple[tuple[dict[str, Any], ...], bool, str]:
    from anchor.config import load_config
    from anchor.sim.settings import SimSettings

    settings = load_config(SimSettings, dict(settings_map))
    result = run_method(Method(spec.method), spec, settings)
    records = tuple(rec.to_dict() for rec in result.trace)
    for rec in records:
        rec["episode"] = spec.key
    return records, bool(result.success), str(getattr(result.status, "value", result.status))
