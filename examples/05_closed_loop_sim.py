"""Example 05: the closed loop (paper Algorithm 1) with recovery, on the built-in simulator.

The Go2 + ARX X5 reference robot stands in the ``home_office`` scenario of :mod:`anchor.sim`,
placed by :func:`anchor.sim.levels.episode` for one of the paper's difficulty levels; its adapters
(:mod:`anchor.robots.go2_arx.adapters`) are the same classes a real robot would use, only their
transports talk to the simulator. :class:`~anchor.agent.AnchorAgent` then runs the loop:
re-anchor (A_t), evaluate S_t = G(A_t), stop when the goal holds, else plan from S_t and execute
only the first action through its primitive; a failed primitive is classified and handled by the
minimum-responsible-layer recovery policy (L1 local retry, L2 replan, terminate).

Every cycle's decision is printed live (``on_event``), the trace is written as JSON Lines and the
paper's metrics (SR, SSR per stage, RR) are computed from it. With ``fast`` the episode is a
Level 1 trial (the target in the first camera frame) with a short cycle budget; otherwise a Level 3
trial (out of sight, with unannounced disturbances) planned by Fast Downward.

Run it with ``python examples/05_closed_loop_sim.py [trace.jsonl]``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from anchor.agent import AgentConfig, AgentEvent, AnchorAgent, EpisodeResult
from anchor.planning import FastDownwardPlanner, Planner, ReferencePlanner
from anchor.predicates import Thresholds
from anchor.sim import load_scenario
from anchor.sim.command import scene_graph_factory
from anchor.sim.levels import episode
from anchor.trace import metrics, read_jsonl, write_jsonl


def print_event(event: AgentEvent) -> None:
    """Live progress: one line per event."""
    print(f"[cycle {event.cycle:2d} t={event.t:6.1f} s] {event.kind.value:<11} {event.message}")


def main(fast: bool = False, trace_path: str | Path = "05_trace.jsonl") -> EpisodeResult:
    """Run one episode; returns its result.

    Args:
        fast: Level 1, a short cycle budget and the in-process planner (the test suite's
            setting); otherwise Level 3 with Fast Downward.
        trace_path: Where the JSON Lines trace goes.
    """
    level = 1 if fast else 3
    setup = episode(load_scenario("home_office"), level, 0, "orange", container_category="bowl")
    print(f"level {level}: {setup.instruction!r}, {len(setup.disturbances)} disturbance(s)")
    sim = setup.make_sim()
    planner: Planner = ReferencePlanner() if fast else FastDownwardPlanner(time_budget_s=1.0)
    agent = AnchorAgent(
        sim.robot(),
        planner=planner,
        # the simulator's small depth image gives tens of points per object, not hundreds
        thresholds=Thresholds(stability_min_points=8),
        config=AgentConfig(max_cycles=10 if fast else 40, seed=0),
        on_event=print_event,
        # rooms and regions for belief-guided exploration (obj_find)
        scene_graph_factory=scene_graph_factory(setup.scenario),
    )
    result = agent.run(setup.instruction)
    print(f"\n{result.status.value}: {result.reason}")
    print(
        f"{result.cycles} cycles, {result.steps} actions, {result.robot_time_s:.1f} s robot time, "
        f"{result.wall_time_s:.1f} s wall time; stages {dict(result.stages)}"
    )
    written = write_jsonl(result.trace, trace_path)
    summary = metrics([read_jsonl(trace_path)])
    print(f"wrote {written} trace records to {trace_path}; metrics {summary.to_dict()}")
    return result


if __name__ == "__main__":
    main(trace_path=sys.argv[1] if len(sys.argv) > 1 else "05_trace.jsonl")
