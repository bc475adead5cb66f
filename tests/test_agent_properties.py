"""Hypothesis over random outcome scripts: budgets hold and the trace accounts for everything."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from anchor.agent import AgentConfig, AgentEventKind, AnchorAgent, EpisodeStatus
from anchor.geometry import Pose3
from anchor.planning import ReferencePlanner
from anchor.recovery import RecoveryLayer
from anchor.testing import AUTO, EMPTY, MISS
from anchor.trace import metrics
from anchor.types import MotionStatus
from test_agent_scenarios import room

close = st.lists(st.sampled_from([EMPTY, AUTO]), max_size=6)
move = st.lists(
    st.sampled_from([AUTO, MotionStatus.UNREACHABLE, MotionStatus.COLLISION, "raise"]), max_size=6
)
navigate = st.lists(
    st.sampled_from([AUTO, MotionStatus.COLLISION, MotionStatus.TIMEOUT]), max_size=4
)
frames = st.lists(st.sampled_from([AUTO, MISS]), max_size=8)
proposals = st.lists(st.sampled_from([AUTO, EMPTY]), max_size=4)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    close=close,
    move=move,
    navigate=navigate,
    frames=frames,
    proposals=proposals,
    n=st.integers(0, 3),
    max_cycles=st.integers(3, 25),
    displace_at=st.one_of(st.none(), st.integers(1, 30)),
    hierarchical=st.booleans(),
)
def test_random_scripts(
    close, move, navigate, frames, proposals, n, max_cycles, displace_at, hierarchical
):
    s = room()
    s.arm.close.extend(close)
    s.arm.move.extend([RuntimeError("scripted") if m == "raise" else m for m in move])
    s.base.navigate.extend(navigate)
    s.perception.frames.extend(frames)
    s.grasps.proposals.extend(proposals)
    if displace_at is not None:
        s.schedule("observe", displace_at, lambda sc: sc.move_object("orange", (1.3, -0.2, 0.435)))
    events = []
    cfg = AgentConfig(retry_budget=n, max_cycles=max_cycles, hierarchical_recovery=hierarchical)
    agent = AnchorAgent(
        s.robot(),
        planner=ReferencePlanner(),
        config=cfg,
        ik_check=s.ik_check,
        on_event=events.append,
    )
    result = agent.run("put the orange in the bowl")

    cycles = [r for r in result.trace if r.kind == "cycle"]
    assert result.trace[-1].kind == "end" and len(result.trace) == len(cycles) + 1
    assert result.cycles == len(cycles) <= max_cycles
    assert result.steps <= max_cycles
    assert isinstance(result.status, EpisodeStatus)
    # never more than N L1 retries per action between a success and an escalation
    run: dict[str, int] = {}
    for rec in cycles:
        if rec.outcome == "succeeded":
            run[rec.action] = 0
        d = rec.decision
        if d is None:
            continue
        if d.layer is RecoveryLayer.L1:
            run[d.action] = run.get(d.action, 0) + 1
            assert run[d.action] <= n
        else:
            run[d.action] = 0
    # every failure has a decision in its record; every decision answers a failure or a lost retry
    for rec in cycles:
        if rec.failure is not None:
            assert rec.decision is not None
        if rec.decision is not None:
            assert rec.failure is not None or rec.outcome == "skipped"
    # every L1 decision is followed by its retry (executed or skipped) unless the episode ended
    for i, rec in enumerate(cycles[:-1]):
        if rec.decision is not None and rec.decision.layer is RecoveryLayer.L1:
            nxt = next((c for c in cycles[i + 1 :] if c.action or c.outcome == "skipped"), None)
            if nxt is not None:
                assert nxt.mode == "l1_retry"
                assert nxt.action in ("", rec.decision.action)
    # the trace accounts for every failure and decision reported live and made by the policy
    failures = [e for e in events if e.kind is AgentEventKind.FAILURE]
    decisions = [e for e in events if e.kind is AgentEventKind.RECOVERY]
    assert len(failures) == sum(r.failure is not None for r in cycles)
    assert (
        len(decisions) == sum(r.decision is not None for r in cycles) == len(agent.policy.history)
    )
    if not hierarchical:
        assert all(d.layer is RecoveryLayer.TERMINATE for d in agent.policy.history)
    if result.status is EpisodeStatus.TERMINATED_ON_FAILURE:
        assert (
            cycles[-1].decision is not None and cycles[-1].decision.layer is RecoveryLayer.TERMINATE
        )
    m = metrics([result])
    assert m.l1_recovered <= m.l1_total and m.l2_recovered <= m.l2_total
    assert m.sr == (1.0 if result.success else 0.0)


def test_batched_ik_check_answers_as_the_unbatched_one():
    from anchor.agent import _ArmIK
    from anchor.robots.go2_arx.model import arm_model

    arm = arm_model()
    rng = np.random.default_rng(11)
    poses = []
    for q in arm.random_configurations(20, rng):
        T = arm.fk(q)
        poses.append(Pose3(T.rotation, T.translation * (1.0 + 0.4 * rng.random())))
    plain, batched = _ArmIK(arm), _ArmIK(arm)
    batched.expect(poses + poses[:3])  # repeats are solved once
    got = [batched(T) for T in poses]
    assert got == [plain(T) for T in poses]
    assert got == [arm.ik(T, restarts=4).success for T in poses]
    assert any(got) and not all(got)
    # a pose that was never announced is solved on its own
    extra = arm.fk(arm.home_q)
    assert batched(extra) == arm.ik(extra, restarts=4).success
