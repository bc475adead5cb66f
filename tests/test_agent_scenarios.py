"""Scripted scenarios with known answers for the closed loop (issue 5's Tests section)."""

import math
import time

import numpy as np
import pytest

from anchor.agent import AgentConfig, AgentEventKind, AnchorAgent, EpisodeStatus
from anchor.planning import ReferencePlanner, TaskObject, TaskSpec
from anchor.predicates.state import Atom
from anchor.primitives.context import PrimitiveConfig
from anchor.primitives.guard import AdapterTimeouts
from anchor.recovery import FailureKind, RecoveryLayer
from anchor.testing import EMPTY, Hang, ScriptedScene
from anchor.trace import metrics
from anchor.types import GraspCandidates, MotionStatus

N = 2


def room(orange=True, bowl=True):
    s = ScriptedScene()
    s.add_wall((-3, -3), (3, -2.9))
    s.add_wall((-3, 2.9), (3, 3))
    s.add_wall((-3, -3), (-2.9, 3))
    s.add_wall((2.9, -3), (3, 3))
    s.add_furniture((1.2, -0.3, 0.0), (1.8, 0.3, 0.4))
    s.add_furniture((-0.3, 1.8, 0.0), (0.3, 2.4, 0.4))
    if orange:
        s.add_object("orange", "orange", (1.3, 0.0, 0.435), (0.07, 0.07, 0.07))
    if bowl:
        s.add_object("bowl", "bowl", (0.0, 1.92, 0.44), (0.2, 0.2, 0.08), container=True)
    return s


def agent_for(scene, events=None, **config):
    cfg = AgentConfig(retry_budget=N, **config)
    return AnchorAgent(
        scene.robot(),
        planner=ReferencePlanner(),
        config=cfg,
        ik_check=scene.ik_check,
        on_event=None if events is None else events.append,
    )


def cycles_of(result, action):
    return [
        r
        for r in result.trace
        if r.kind == "cycle"
        and (r.action == action or (r.decision and r.decision.action == action))
    ]


def test_nominal_episode_succeeds_with_every_stage():
    s = room()
    result = agent_for(s).run("put the orange in the bowl")
    assert result.status is EpisodeStatus.SUCCEEDED, result.reason
    assert dict(result.stages) == {"find": True, "align": True, "grasp": True, "place": True}
    assert "(in orange bowl)" in result.final_atoms
    assert s.held is None
    bowl = s.objects["bowl"].aabb()
    assert bowl.lo[0] <= s.objects["orange"].center[0] <= bowl.hi[0]
    m = metrics([result])
    assert m.sr == 1.0 and m.l1_total == 0 and m.l2_total == 0
    assert result.robot_time_s > 0 and result.trace[-1].kind == "end"


def test_empty_grasp_is_recovered_by_l1_without_navigation():
    s = room()
    s.arm.close.extend([EMPTY])
    events = []
    nav_at_action: list[tuple[str, str, int]] = []

    def on_event(e):
        events.append(e)
        if e.kind in (AgentEventKind.ACTION, AgentEventKind.OUTCOME):
            nav_at_action.append(
                (e.kind.value, e.data.get("action", ""), len(s.base.navigation_commands))
            )

    agent = AnchorAgent(
        s.robot(),
        planner=ReferencePlanner(),
        config=AgentConfig(retry_budget=N),
        ik_check=s.ik_check,
        on_event=on_event,
    )
    result = agent.run("put the orange in the bowl")
    assert result.status is EpisodeStatus.SUCCEEDED, result.reason
    grasps = [r for r in result.trace if r.action == "(grasp orange)"]
    assert [g.outcome for g in grasps] == ["failed", "succeeded"]
    assert grasps[0].failure.kind is FailureKind.EMPTY_GRASP
    assert grasps[0].decision.layer is RecoveryLayer.L1 and grasps[0].decision.attempt == 1
    assert grasps[1].mode == "l1_retry"
    # no navigation command from the failed grasp to the end of the successful re-grasp
    grasp_marks = [n for kind, a, n in nav_at_action if a == "(grasp orange)"]
    assert len(grasp_marks) == 4 and len(set(grasp_marks)) == 1
    m = metrics([result])
    assert (m.l1_recovered, m.l1_total, m.l2_total) == (1, 1, 0)


def test_repeated_empty_grasps_escalate_to_l2_after_exactly_n():
    s = room()
    s.arm.close.extend([EMPTY] * (N + 1))
    result = agent_for(s).run("put the orange in the bowl")
    decisions = [
        r.decision
        for r in result.trace
        if r.decision is not None and r.decision.action == "(grasp orange)"
    ]
    layers = [d.layer for d in decisions]
    assert layers[: N + 1] == [RecoveryLayer.L1] * N + [RecoveryLayer.L2]
    assert [d.attempt for d in decisions[:N]] == list(range(1, N + 1))
    # L2 refreshed A_t and replanned: the next dispatched action re-finds the orange
    after = [r for r in result.trace if r.kind == "cycle" and r.action][
        len([r for r in result.trace if r.action]) - 1 :
    ]
    index = next(i for i, r in enumerate(result.trace) if r.decision is decisions[N])
    nxt = next(r for r in result.trace[index + 1 :] if r.action)
    assert nxt.action == "(obj_find orange)" and nxt.mode == "plan"
    assert result.status is EpisodeStatus.SUCCEEDED, result.reason
    m = metrics([result])
    assert (m.l2_recovered, m.l2_total, m.l1_total) == (1, 1, 0)
    assert after  # trace kept every cycle


def test_object_displaced_after_arrival_replans_from_obj_find():
    s = room()
    moved = []

    def on_event(e):
        if e.kind is AgentEventKind.ACTION and e.data["action"] == "(grasp orange)" and not moved:
            s.move_object("orange", (1.3, 0.45, 0.435))  # along the table, 0.45 m away
            s.add_furniture((1.2, 0.3, 0.0), (1.8, 0.7, 0.4))
            moved.append(True)

    agent = AnchorAgent(
        s.robot(),
        planner=ReferencePlanner(),
        config=AgentConfig(retry_budget=N),
        ik_check=s.ik_check,
        on_event=on_event,
    )
    result = agent.run("put the orange in the bowl")
    first = next(r for r in result.trace if r.action == "(grasp orange)")
    assert first.failure.kind is FailureKind.TARGET_DISPLACED
    assert first.decision.layer is RecoveryLayer.L2
    index = result.trace.index(first)
    nxt = next(r for r in result.trace[index + 1 :] if r.action)
    assert nxt.action == "(obj_find orange)"
    assert result.status is EpisodeStatus.SUCCEEDED, result.reason
    m = metrics([result])
    assert (m.l2_recovered, m.l2_total) == (1, 1)


def test_target_never_found_terminates_as_missing_after_exploring():
    s = room(orange=False)
    result = agent_for(s).run("put the orange in the bowl")
    assert result.status is EpisodeStatus.TARGET_MISSING, result.reason
    last = [r for r in result.trace if r.failure is not None][-1]
    assert last.failure.kind is FailureKind.TARGET_MISSING
    assert last.decision.layer is RecoveryLayer.TERMINATE
    assert last.failure.evidence["viewpoints"] >= 2
    assert "every frontier explored" in last.failure.message
    assert result.stages["find"] is False and result.stages["grasp"] is None


def test_unsolvable_goal_terminates_as_unreachable():
    s = room()
    spec = TaskSpec(
        (TaskObject("orange", "item", "orange"), TaskObject("bowl", "container", "bowl")),
        frozenset({Atom("in", ("orange", "bowl")), Atom("holding", ("robot", "orange"))}),
    )
    result = agent_for(s).run(spec)
    assert result.status is EpisodeStatus.GOAL_UNREACHABLE
    assert result.steps == 0 and not s.base.navigation_commands


def test_no_recovery_ablation_terminates_on_first_anomaly():
    s = room()
    s.arm.close.extend([EMPTY])
    result = agent_for(s, hierarchical_recovery=False).run("put the orange in the bowl")
    assert result.status is EpisodeStatus.TERMINATED_ON_FAILURE
    m = metrics([result])
    assert (m.l1_recovered, m.l1_total) == (0, 1) and m.rr == 0.0


def test_base_alignment_ablation_uses_the_naive_endpoint():
    s = room()
    result = agent_for(s, base_alignment=False).run("put the orange in the bowl")
    aligns = [r for r in result.trace if r.action == "(align orange)"]
    assert aligns and "refined_pose" not in aligns[0].geometry
    goal = aligns[0].geometry["goal_pose"]
    assert abs(((goal[0] - 1.3) ** 2 + goal[1] ** 2) ** 0.5 - PrimitiveConfig().standoff_m) < 1e-6


def test_raising_adapter_becomes_a_typed_failure_and_is_recovered():
    s = room()
    # one more than the guard's transient retries: the error reaches the primitive
    s.arm.move.extend([RuntimeError("CAN frame lost")] * (AdapterTimeouts().retries + 1))
    result = agent_for(s).run("put the orange in the bowl")
    failures = [r.failure for r in result.trace if r.failure is not None]
    assert failures[0].kind is FailureKind.ADAPTER_ERROR and "CAN frame lost" in failures[0].message
    assert result.status is EpisodeStatus.SUCCEEDED, result.reason


def test_hanging_adapter_times_out_into_a_typed_failure():
    s = room()
    hang = Hang(60.0, stoppable=True)
    s.arm.move.extend([hang])
    timeouts = AdapterTimeouts(
        query_s=1.0, observe_s=1.0, propose_s=1.0, motion_grace_s=0.2, retries=0
    )
    cfg = dict(adapter_timeouts=timeouts, primitives=PrimitiveConfig(arm_timeout_s=0.2))
    t0 = time.monotonic()
    result = agent_for(s, **cfg).run("put the orange in the bowl")
    hang.release()
    failures = [r.failure for r in result.trace if r.failure is not None]
    assert failures[0].kind is FailureKind.TIMEOUT
    assert "arm.stop() commanded" in failures[0].message
    assert ("stop", None) in s.arm.calls and hang.stopped
    assert result.status is EpisodeStatus.SUCCEEDED, result.reason
    assert time.monotonic() - t0 < 20.0


def test_dead_perception_ends_in_error_not_an_exception():
    s = room()
    s.perception.frames.extend([RuntimeError("camera unplugged")] * 10)
    result = agent_for(s).run("put the orange in the bowl")
    assert result.status is EpisodeStatus.ERROR
    assert result.trace[-1].failure.kind is FailureKind.ADAPTER_ERROR
    assert "camera unplugged" in result.reason


def test_bad_instruction_is_an_error_result_and_bad_type_raises():
    s = room()
    agent = agent_for(s)
    assert agent.run("").status is EpisodeStatus.ERROR
    with pytest.raises(TypeError):
        agent.run(42)  # type: ignore[arg-type]


def test_callback_errors_do_not_break_the_loop():
    s = room()

    def boom(e):
        raise ValueError("bad callback")

    agent = AnchorAgent(s.robot(), planner=ReferencePlanner(), ik_check=s.ik_check, on_event=boom)
    assert agent.run("put the orange in the bowl").success
    assert agent.callback_errors and "bad callback" in agent.callback_errors[0]


def test_blocked_base_collision_is_attributed_to_execution():
    s = room()
    s.base.navigate.extend([MotionStatus.COLLISION])
    result = agent_for(s).run("put the orange in the bowl")
    kinds = [r.failure.kind for r in result.trace if r.failure is not None]
    assert FailureKind.COLLISION in kinds
    assert result.status is EpisodeStatus.SUCCEEDED, result.reason


def test_slip_in_transport_is_detected_and_replanned():
    s = room()
    dropped = []

    def on_event(e):
        if (
            e.kind is AgentEventKind.ACTION
            and e.data["action"] == "(obj_find bowl)"
            and not dropped
        ):
            s.drop_held()
            s.move_object("orange", (1.3, 0.1, 0.435))  # knocked back onto the table
            dropped.append(True)

    agent = AnchorAgent(
        s.robot(),
        planner=ReferencePlanner(),
        config=AgentConfig(retry_budget=N),
        ik_check=s.ik_check,
        on_event=on_event,
    )
    result = agent.run("put the orange in the bowl")
    slip = next(r for r in result.trace if r.failure is not None)
    assert slip.action == "(obj_find bowl)" and slip.failure.kind is FailureKind.SLIP
    assert slip.failure.evidence["object"] == "orange"
    assert slip.decision.layer is RecoveryLayer.L2
    index = result.trace.index(slip)
    nxt = next(r for r in result.trace[index + 1 :] if r.action)
    assert nxt.action == "(obj_find orange)"
    assert result.status is EpisodeStatus.SUCCEEDED, result.reason
    m = metrics([result])
    assert (m.l2_recovered, m.l2_total) == (1, 1)


def test_episode_trace_roundtrips_through_jsonl(tmp_path):
    from anchor.trace import read_jsonl, write_jsonl

    s = room()
    s.arm.close.extend([EMPTY])
    result = agent_for(s).run("put the orange in the bowl")
    path = tmp_path / "episode.jsonl"
    write_jsonl(result.trace, path)
    back = read_jsonl(path)
    assert [r.to_dict() for r in back] == [r.to_dict() for r in result.trace]
    assert metrics([back]) == metrics([result])
    grasp = next(r for r in back if r.action == "(grasp orange)" and r.outcome == "succeeded")
    assert len(grasp.geometry["grasp_position"]) == 3 and "base_pose" in grasp.geometry
    align = next(r for r in back if r.action == "(align orange)")
    assert len(align.geometry["refined_pose"]) == 3
    assert any(e["atom"] == "(handempty robot)" for e in back[0].evidence)


def test_agent_config_loads_from_a_mapping_and_rejects_bad_values(tmp_path):
    from anchor.config import load_config, save_config
    from anchor.errors import AnchorConfigError

    cfg = load_config(AgentConfig, {"retry_budget": 3, "primitives": {"look_headings": 6}})
    assert cfg.retry_budget == 3 and cfg.primitives.look_headings == 6
    save_config(cfg, tmp_path / "agent.yaml")
    assert load_config(AgentConfig, tmp_path / "agent.yaml") == cfg
    with pytest.raises(AnchorConfigError, match="retry_budget"):
        load_config(AgentConfig, {"retry_budget": -1})


def test_coordination_failure_is_re_aligned_locally_then_retried():
    s = room()
    blocked = [True]
    navs: list[int] = []

    def ik(T):
        return not blocked[0] and s.ik_check(T)

    def on_event(e):
        if e.kind is AgentEventKind.FAILURE:
            blocked[0] = False
            navs.append(len(s.base.navigation_commands))
        if (
            e.kind is AgentEventKind.OUTCOME
            and e.data["action"] == "(grasp orange)"
            and e.data["success"]
        ):
            navs.append(len(s.base.navigation_commands))

    agent = AnchorAgent(
        s.robot(),
        planner=ReferencePlanner(),
        config=AgentConfig(retry_budget=N),
        ik_check=ik,
        on_event=on_event,
    )
    result = agent.run("put the orange in the bowl")
    grasps = [r for r in result.trace if r.action == "(grasp orange)"]
    assert grasps[0].failure.kind is FailureKind.IK_INFEASIBLE
    assert grasps[0].decision.layer is RecoveryLayer.L1
    assert grasps[0].decision.steps == ("reperceive", "realign", "retry")
    assert grasps[1].mode == "l1_retry" and grasps[1].outcome == "succeeded"
    assert navs[1] > navs[0]  # the local re-alignment moved the base (no exploration)
    assert result.status is EpisodeStatus.SUCCEEDED, result.reason
    assert not [r for r in result.trace if r.action == "(obj_find orange)"][1:]
    m = metrics([result])
    assert (m.l1_recovered, m.l1_total) == (1, 1)


def test_flaky_perception_is_retried_and_noted_in_the_trace():
    s = room()
    # the guard retries a transient fault; one more than its retries reaches the agent, whose
    # observation retry notes it
    s.perception.frames.extend([RuntimeError("USB hiccup")] * (AdapterTimeouts().retries + 1))
    result = agent_for(s).run("put the orange in the bowl")
    assert result.status is EpisodeStatus.SUCCEEDED, result.reason
    assert "USB hiccup" in result.trace[0].note


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_grasp_uses_the_other_wrist_roll_when_the_proposed_one_is_out_of_reach(sign):
    # an arm that can only roll its wrist one way: the closing axis must point to +y (or -y) of
    # the arm base; the symmetric jaw reaches every proposal in one of its two rolls
    s = room()
    closings = []

    def ik(T):
        closings.append(float(T.rotation[1, 1]))
        return sign * T.rotation[1, 1] > 0.0 and s.ik_check(T)

    agent = AnchorAgent(s.robot(), planner=ReferencePlanner(), ik_check=ik)
    result = agent.run("put the orange in the bowl")
    assert result.status is EpisodeStatus.SUCCEEDED, result.reason
    # the scripted proposer's frames all close along one arm-base y sign: the other sign is
    # only reachable through the pi-roll
    assert any(sign * c > 0 for c in closings)


def test_a_retry_after_an_empty_grasp_tries_another_grasp_first():
    """The grasp that closed on nothing goes behind the other candidates on the L1 retry."""
    s = room()
    s.arm.close.extend([EMPTY])
    result = agent_for(s).run("put the orange in the bowl")
    assert result.status is EpisodeStatus.SUCCEEDED, result.reason
    grasps = [r for r in result.trace if r.action == "(grasp orange)"]
    assert [g.outcome for g in grasps] == ["failed", "succeeded"]
    assert grasps[0].failure.kind is FailureKind.EMPTY_GRASP
    first, second = (np.array(g.geometry["grasp_rotation"])[:, 0] for g in grasps)
    assert first @ second < math.cos(math.radians(20.0))  # another approach
    # the scripted proposer's four top-down grasps at the centroid repeat the failed one, each
    # seated on the pads and as proposed (seat_on_pads): eight candidates
    assert "repeats_empty_grasp" not in grasps[0].geometry
    assert grasps[1].geometry["repeats_empty_grasp"] == 8


def test_grasps_are_ranked_as_proposed_then_seated_on_the_pads():
    """Eq. (11) scores the proposed candidates; the executed pose is the seated one.

    The seat's advance depends on each frame's ``depth`` estimate, so two frames' seated poses
    differ more than the proposed ones: ranked after seating, the proposed pose of the pair would
    win the temporal-consistency score and the TCP would stop at the object's centre.
    """
    s = room()
    down = np.column_stack([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])

    def frame(depth):
        return GraspCandidates(
            np.array([0.9]),
            np.array([0.088]),
            np.array([0.03]),
            np.array([depth]),
            down[None],
            np.array([[1.3, 0.0, 0.435]]),
        )

    s.grasps.proposals.extend([frame(0.030), frame(0.036)] * 8)
    result = agent_for(s).run("put the orange in the bowl")
    assert result.status is EpisodeStatus.SUCCEEDED, result.reason
    grasp = next(r for r in result.trace if r.action == "(grasp orange)")
    # seated: the TCP 15-17 mm below the proposed grasp point (palm room 61 - 10 - depth mm)
    z = grasp.geometry["grasp_position"][2]
    assert 0.435 - 0.018 < z < 0.435 - 0.014
    assert grasp.geometry["grasp_seated"] is True


def test_both_oranges_ground_on_two_anchors_and_both_end_in_the_bowl():
    s = room()
    s.add_object("orange_b", "orange", (1.6, 0.1, 0.435), (0.07, 0.07, 0.07))
    result = agent_for(s).run("put both oranges in the bowl")
    assert result.status is EpisodeStatus.SUCCEEDED, result.reason
    assert {"(in orange_1 bowl)", "(in orange_2 bowl)"} <= set(result.final_atoms)
    bowl = s.objects["bowl"].center
    for name in ("orange", "orange_b"):  # ground truth: both physical oranges were moved
        assert np.linalg.norm(s.objects[name].center[:2] - bowl[:2]) < 0.15
