"""Example 05: the closed loop (paper Algorithm 1) with recovery, on the built-in simulator.

The Go2 + ARX X5 reference robot stands in the ``lab`` scenario of :mod:`anchor.sim`; its
adapters (:mod:`anchor.robots.go2_arx.adapters`) are the same classes a real robot would use, only
their transports talk to the simulator. :class:`~anchor.agent.AnchorAgent` then runs the loop:
re-anchor (A_t), evaluate S_t = G(A_t), stop when the goal holds, else plan from S_t and execute
only the first action through its primitive; a failed primitive is classified and handled by the
minimum-responsible-layer recovery policy (L1 local retry, L2 replan, terminate).

Every cycle's decision is printed live (``on_event``), the trace is written as JSON Lines and the
paper's metrics (SR, SSR per stage, RR) are computed from it. Without ``fast``, the target is also
displaced once while the robot approaches it (a Level-3 style disturbance).

Run it with ``python examples/05_closed_loop_sim.py [trace.jsonl]``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from anchor.agent import AgentConfig, AgentEvent, AnchorAgent, EpisodeResult
from anchor.planning import FastDownwardPlanner, Planner
from anchor.predicates import Thresholds
from anchor.sim import DisplaceObject, HouseholdSim, SimSettings, Trigger, load_scenario
from anchor.testing import BreadthFirstPlanner
from anchor.trace import metrics, read_jsonl, write_jsonl

INSTRUCTION = "put the apple in the bowl"
"""The task; the lab scenario has an apple on the workbench and a bowl on the island."""


def print_event(event: AgentEvent) -> None:
    """Live progress: one line per event."""
    print(f"[cycle {event.cycle:2d} t={event.t:6.1f} s] {event.kind.value:<11} {event.message}")


def main(fast: bool = False, trace_path: str | Path = "05_trace.jsonl") -> EpisodeResult:
    """Run one episode; returns its result.

    Args:
        fast: A short cycle budget, the in-process planner and no disturbance (the test
            suite's setting); otherwise Fast Downward and a displaced target.
        trace_path: Where the JSON Lines trace goes.
    """
    scenario = load_scenario("lab")
    disturbances = () if fast else (DisplaceObject("apple_1", Trigger(near_m=1.0, delay_s=0.5)),)
    sim = HouseholdSim(scenario, SimSettings(), seed=0, disturbances=disturbances)
    planner: Planner = BreadthFirstPlanner() if fast else FastDownwardPlanner(time_budget_s=1.0)
    agent = AnchorAgent(
        sim.robot(),
        planner=planner,
        # the simulator's small depth image gives tens of points per object, not hundreds
        thresholds=Thresholds(stability_min_points=8),
        config=AgentConfig(max_cycles=6 if fast else 40, seed=0),
        on_event=print_event,
    )
    result = agent.run(INSTRUCTION)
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
