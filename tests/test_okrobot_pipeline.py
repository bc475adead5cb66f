"""The OK-Robot* pipeline on the scripted doubles: open loop, OK-Robot's retries, no recovery."""

from __future__ import annotations

import math

import pytest

from anchor.agent import EpisodeStatus
from anchor.baselines.okrobot import OKRobotBaseline
from anchor.geometry import Pose2
from anchor.recovery import FailureKind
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


def test_open_loop_an_empty_grasp_and_its_place_go_unnoticed() -> None:
    s = room()
    s.arm.close.extend([EMPTY])
    result = run(s)
    # OK-Robot reads neither the gripper nor the scene after acting: the script runs to the end
    # and claims success; the ground truth (the orange still on the table) says otherwise
    assert result.status is EpisodeStatus.SUCCEEDED, result.reason
    grasp = next(r for r in result.trace if r.action == "(grasp orange)")
    assert grasp.outcome == "succeeded"
    assert grasp.geometry["gripper_signal"] == FailureKind.EMPTY_GRASP.value
    assert sum(1 for name, _ in s.arm.calls if name == "close_gripper") == 1
    place = next(r for r in result.trace if r.action == "(place orange bowl)")
    assert place.outcome == "succeeded" and place.failure is None
    bowl = s.objects["bowl"].aabb()
    assert not bowl.lo[0] <= s.objects["orange"].center[0] <= bowl.hi[0]
    assert s.objects["orange"].center[0] > 1.2  # still on the table
    assert metrics([result]).l1_total == 0  # no anomaly detected: nothing is checked


def test_no_pose_retries_follow_okrobots_schedule_and_bring_the_base_back(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from anchor.baselines.okrobot import OKRobotConfig, OKRobotGrasp, view_schedule

    monkeypatch.setattr(OKRobotGrasp, "_try", lambda self, *args: None)  # never a pose
    s = room()
    result = run(s)
    grasp = next(r for r in result.trace if r.action == "(grasp orange)")
    assert grasp.failure is not None
    assert grasp.failure.kind is FailureKind.NO_GRASP_CANDIDATE
    log = grasp.geometry["try_log"]
    assert grasp.geometry["tries"] == len(log) == 11  # the centring image + 10 tries
    assert "centre_shift_m" in log[0]
    views = [(e["base_offset_m"], e["tilt_rad"]) for e in log[1:]]
    assert views == [(v.base_offset_m, v.tilt_rad) for v in view_schedule(OKRobotConfig())]
    assert all(e["detected"] == "fresh" for e in log)
    # lateral steps to +0.1, -0.1 and 0 m about the endpoint (here already centred on the
    # orange), heading kept: the base ends where the step began
    nav = next(r for r in result.trace if r.action == "(navigate orange)")
    x, y, theta = nav.geometry["base_pose_after"]
    moves = s.base.navigation_commands[-3:]
    lateral = [-math.sin(theta) * (g.x - x) + math.cos(theta) * (g.y - y) for g in moves]
    assert lateral == pytest.approx([0.1, -0.1, 0.0], abs=1e-9)
    assert all(g.theta == theta for g in moves)
    assert s.base_pose.distance_to(Pose2(x, y, theta)) < 1e-9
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
