"""The OK-Robot* pipeline on the scripted doubles: open loop, one grasp, no recovery."""

from __future__ import annotations

import math

from anchor.agent import EpisodeStatus
from anchor.baselines.okrobot import OKRobotBaseline
from anchor.recovery import FailureKind, RecoveryLayer
from anchor.testing import EMPTY, ScriptedScene
from anchor.trace import metrics


def room(orange: bool = True) -> ScriptedScene:
    s = ScriptedScene()
    s.add_wall((-3, -3), (3, -2.9))
    s.add_wall((-3, 2.9), (3, 3))
    s.add_wall((-3, -3), (-2.9, 3))
    s.add_wall((2.9, -3), (3, 3))
    s.add_furniture((1.2, -0.3, 0.0), (1.8, 0.3, 0.4))
    s.add_furniture((-0.3, 1.8, 0.0), (0.3, 2.4, 0.4))
    if orange:
        s.add_object("orange", "orange", (1.3, 0.0, 0.435), (0.07, 0.07, 0.07))
    s.add_object("bowl", "bowl", (0.0, 1.92, 0.44), (0.2, 0.2, 0.08), container=True)
    return s


def run(scene: ScriptedScene):
    return OKRobotBaseline(scene.robot(), ik_check=scene.ik_check).run("put the orange in the bowl")


def test_nominal_script_succeeds_without_align() -> None:
    s = room()
    result = run(s)
    assert result.status is EpisodeStatus.SUCCEEDED, result.reason
    actions = [r.action for r in result.trace if r.kind == "cycle"]
    assert actions == [
        "(obj_find orange)",
        "(obj_find bowl)",  # both localised with the hand empty, as in OK-Robot's memory lookup
        "(navigate orange)",
        "(grasp orange)",
        "(navigate bowl)",
        "(place orange bowl)",
    ]
    assert dict(result.stages) == {"find": True, "align": None, "grasp": True, "place": True}
    bowl = s.objects["bowl"].aabb()
    assert bowl.lo[0] <= s.objects["orange"].center[0] <= bowl.hi[0]
    nav = next(r for r in result.trace if r.action == "(navigate orange)")
    gx, gy, gtheta = nav.geometry["goal_pose"]
    # OK-Robot's rule stands >= 0.4 m from the target cell, facing the target.
    assert math.hypot(1.3 - gx, 0.0 - gy) >= 0.4 - 1e-9
    assert abs(math.atan2(0.0 - gy, 1.3 - gx) - gtheta) < 0.2
    grasp = next(r for r in result.trace if r.action == "(grasp orange)")
    assert grasp.geometry["in_mask"] >= 1
    m = metrics([result])
    assert m.sr == 1.0 and m.mean_steps == 6.0


def test_first_anomaly_terminates_with_a_single_grasp_attempt() -> None:
    s = room()
    s.arm.close.extend([EMPTY])
    result = run(s)
    assert result.status is EpisodeStatus.TERMINATED_ON_FAILURE
    grasps = [r for r in result.trace if r.action == "(grasp orange)"]
    assert len(grasps) == 1
    assert grasps[0].failure is not None and grasps[0].failure.kind is FailureKind.EMPTY_GRASP
    assert grasps[0].decision is not None
    assert grasps[0].decision.layer is RecoveryLayer.TERMINATE
    m = metrics([result])
    assert (m.l1_recovered, m.l1_total, m.sr) == (0, 1, 0.0)
    assert not any(r.action.startswith("(place") for r in result.trace)


def test_missing_target_ends_as_target_missing() -> None:
    result = run(room(orange=False))
    assert result.status is EpisodeStatus.TARGET_MISSING
    assert [r.action for r in result.trace if r.kind == "cycle"] == ["(obj_find orange)"]


def test_missing_receptacle_ends_before_anything_is_picked_up() -> None:
    s = room()
    del s.objects["bowl"]
    result = run(s)
    assert result.status is EpisodeStatus.TARGET_MISSING
    actions = [r.action for r in result.trace if r.kind == "cycle"]
    assert actions == ["(obj_find orange)", "(obj_find bowl)"]
    assert ("close_gripper", None) not in s.arm.calls and s.held is None


def test_no_alignment_ablation_aligns_at_okrobots_endpoint() -> None:
    from anchor.agent import AgentConfig
    from anchor.evaluation.methods import _endpoint_agent

    s = room()
    agent = _endpoint_agent()(
        s.robot(), config=AgentConfig(base_alignment=False), ik_check=s.ik_check
    )
    assert type(agent.build_primitives()["align"]).__name__ == "EndpointAlign"
    result = agent.run("put the orange in the bowl")
    assert result.status is EpisodeStatus.SUCCEEDED, result.reason
    align = next(r for r in result.trace if r.action == "(align orange)")
    assert align.outcome == "succeeded"
    gx, gy, gtheta = align.geometry["goal_pose"]
    # OK-Robot's rule, not a refined pose: >= 0.4 m from the target cell, facing the target
    assert math.hypot(1.3 - gx, 0.0 - gy) >= 0.4 - 1e-9
    assert abs(math.atan2(0.0 - gy, 1.3 - gx) - gtheta) < 0.2
