"""SCENE_CHANGED and AMBIGUOUS_TARGET: the checks, and scenarios where each is produced and recovered."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import pytest

from anchor.agent import AgentConfig, AnchorAgent, EpisodeStatus
from anchor.errors import AnchorValueError
from anchor.interfaces import Perception, Robot
from anchor.planning import ReferencePlanner
from anchor.recovery import FailureKind, RecoveryLayer
from anchor.testing import ScriptedScene
from anchor.types import Detection, Observation
from anchor.world.scene_graph import ObjectNode, diff_nodes


def _node(xy: Sequence[float], region: str | None = "desk") -> ObjectNode:
    return ObjectNode("bowl#0", "bowl", np.asarray(xy, dtype=np.float64), region)


def test_diff_nodes_reports_moves_beyond_the_threshold_and_disappearances():
    assert diff_nodes(_node((0, 0)), _node((0.2, 0)), moved_m=0.3) == ()
    (moved,) = diff_nodes(_node((0, 0)), _node((0.5, 0)), moved_m=0.3)
    assert moved.kind == "moved" and moved.distance_m == pytest.approx(0.5)
    (gone,) = diff_nodes(_node((0, 0)), None, moved_m=0.3, belief=0.02)
    assert (gone.kind, gone.region, gone.belief) == ("gone", "desk", 0.02)
    (new,) = diff_nodes(None, _node((1, 1)), moved_m=0.3)
    assert new.kind == "appeared"
    assert diff_nodes(None, None, moved_m=0.3) == ()
    with pytest.raises(AnchorValueError, match="moved_m"):
        diff_nodes(_node((0, 0)), None, moved_m=float("nan"))


def room() -> ScriptedScene:
    s = ScriptedScene()
    s.add_wall((-3, -3), (3, -2.9))
    s.add_wall((-3, 2.9), (3, 3))
    s.add_wall((-3, -3), (-2.9, 3))
    s.add_wall((2.9, -3), (3, 3))
    s.add_furniture((1.2, -0.3, 0.0), (1.8, 0.3, 0.4))
    s.add_furniture((-0.3, 1.8, 0.0), (0.3, 2.4, 0.4))
    s.add_object("orange", "orange", (1.3, 0.0, 0.435), (0.07, 0.07, 0.07))
    s.add_object("bowl", "bowl", (0.0, 1.92, 0.44), (0.2, 0.2, 0.08), container=True)
    return s


def agent_for(robot: Robot, scene: ScriptedScene) -> AnchorAgent:
    return AnchorAgent(
        robot,
        planner=ReferencePlanner(),
        config=AgentConfig(retry_budget=2),
        ik_check=scene.ik_check,
    )


def failures(result) -> list[FailureKind]:
    return [r.failure.kind for r in result.trace if r.kind == "cycle" and r.failure is not None]


def decisions(result, kind: FailureKind):
    return [
        r.decision
        for r in result.trace
        if r.kind == "cycle" and r.decision is not None and r.decision.failure_kind is kind
    ]


def test_a_container_moved_before_the_place_gives_scene_changed_and_l2_recovers():
    s = room()

    def move_bowl(scene: ScriptedScene) -> None:
        scene.objects["bowl"].center = np.array([-0.8, 1.92, 0.44])

    # the bowl is moved 0.8 m (within view) once the robot has aligned to it with the orange
    s.schedule("navigate_to", 3, move_bowl)
    result = agent_for(s.robot(), s).run("put the orange in the bowl")
    assert FailureKind.SCENE_CHANGED in failures(result), failures(result)
    (decision, *_) = decisions(result, FailureKind.SCENE_CHANGED)
    assert decision.layer is RecoveryLayer.L2
    assert result.status is EpisodeStatus.SUCCEEDED, result.reason
    # ground truth: the orange is in the bowl where the bowl now is
    assert np.linalg.norm(s.objects["orange"].center[:2] - np.array([-0.8, 1.92])) < 0.12


@dataclasses.dataclass
class LookAlike(Perception):
    """The scene's perception, plus a look-alike (a ``decoy``) reported as the queried phrase
    in a fraction of frames with a slightly lower confidence (the simulator's confusion)."""

    scene: ScriptedScene
    decoy: str
    phrase: str
    rate: float
    seed: int

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    def observe(self, queries: Sequence[str]) -> Observation:
        obs = self.scene.perception.observe(queries)
        thing = self.scene.objects[self.decoy]
        if self.phrase in queries and self.scene.visible(thing) and self.rng.random() < self.rate:
            fake = Detection(self.phrase, 0.82, thing.points(), len(obs.detections))
            obs = dataclasses.replace(obs, detections=(*obs.detections, fake))
        return obs


def test_a_look_alike_gives_ambiguous_target_and_l1_disambiguation_recovers():
    produced = 0
    for seed in range(6):
        scene = room()
        scene.add_object("cup", "cup", (1.55, 0.2, 0.435), (0.07, 0.07, 0.07))
        base = scene.robot()
        robot = Robot(
            base.base, base.arm, LookAlike(scene, "cup", "orange", 0.35, seed), base.grasps,
            base.model,
        )  # fmt: skip
        result = agent_for(robot, scene).run("put the orange in the bowl")
        if FailureKind.AMBIGUOUS_TARGET not in failures(result):
            continue
        produced += 1
        first = decisions(result, FailureKind.AMBIGUOUS_TARGET)[0]
        assert first.layer is RecoveryLayer.L1 and "disambiguate" in first.steps
        assert result.status is EpisodeStatus.SUCCEEDED, result.reason
        # ground truth: the real orange, not the look-alike, went into the bowl
        bowl = scene.objects["bowl"].center[:2]
        assert np.linalg.norm(scene.objects["orange"].center[:2] - bowl) < 0.12
        assert np.linalg.norm(scene.objects["cup"].center[:2] - np.array([1.55, 0.2])) < 1e-9
    assert produced >= 2
