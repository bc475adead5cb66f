"""Household simulator: scenarios, physics, sensors, disturbances, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from anchor.errors import AnchorConfigError, AnchorValueError
from anchor.geometry import Pose2, Pose3
from anchor.sim import (
    DisplaceObject,
    HouseholdSim,
    OccludeTarget,
    SimSettings,
    Trigger,
    generate_scenario,
    load_scenario,
)
from anchor.sim.scenario import scenario_from_mapping, scenario_to_mapping
from anchor.types import MotionStatus


@pytest.fixture(scope="module")
def office():
    return load_scenario("home_office")


def test_builtin_scenarios_have_five_categories_and_containers(office):
    lab = load_scenario("lab")
    for sc in (lab, office):
        assert len({o.category for o in sc.objects}) >= 5
        assert {c.category for c in sc.containers} <= {"bowl", "basket", "box"}
        assert sc.rooms and sc.regions and sc.walls and sc.furniture
        kinds = {f.kind for f in sc.furniture}
        assert kinds & {"table", "desk"} and kinds & {"shelf"} and kinds & {"counter"}


def test_scenario_roundtrip(office):
    again = scenario_from_mapping(scenario_to_mapping(office))
    for a, b in zip(office.objects, again.objects, strict=True):
        assert a.id == b.id and np.allclose(a.position, b.position) and np.allclose(a.size, b.size)


def test_schema_error_names_bad_field(office):
    data = scenario_to_mapping(office)
    data["objects"][2]["size"] = [0.05, -1.0, 0.05]
    with pytest.raises(AnchorConfigError, match=r"objects\[2\]\.size"):
        scenario_from_mapping(data)
    data = scenario_to_mapping(office)
    data["objects"][1]["size"] = "big"
    with pytest.raises(AnchorConfigError, match=r"objects\[1\]\.size"):
        scenario_from_mapping(data)
    data = scenario_to_mapping(office)
    data["containers"][0]["category"] = "teapot"
    with pytest.raises(AnchorConfigError, match=r"containers\[0\]\.category.*teapot"):
        scenario_from_mapping(data)
    data = scenario_to_mapping(office)
    data["furniture"][0]["colour"] = "red"
    with pytest.raises(AnchorConfigError, match=r"furniture\[0\]\.colour"):
        scenario_from_mapping(data)


def test_schema_error_from_yaml_file(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(
        "name: x\nrooms: [{id: r, box: [0, 0, 4, 4]}]\n"
        "furniture: [{id: t, kind: table, center: [2, 3.5], size: [1, 0.6, 0.7]}]\n"
        "objects: [{id: o, category: orange, support: t, xy: [9, 9]}]\n"
        "containers: [{id: b, category: bowl, support: t, xy: [2, 3.5]}]\n"
        "robot_start: [1, 1, 0]\n"
    )
    with pytest.raises(AnchorConfigError, match=r"objects\[0\]\.xy"):
        load_scenario(path)
    with pytest.raises(AnchorConfigError, match="not a built-in"):
        load_scenario("no_such_scenario")


def test_generate_scenario_is_seeded():
    a, b, c = generate_scenario(3), generate_scenario(3), generate_scenario(4)
    assert scenario_to_mapping(a) == scenario_to_mapping(b)
    assert scenario_to_mapping(a) != scenario_to_mapping(c)
    for seed in range(6):
        sc = generate_scenario(seed, n_rooms=3)
        HouseholdSim(sc, seed=seed)  # start pose is collision-free


def test_base_navigates_and_stops_at_walls(office):
    sim = HouseholdSim(office, seed=0)
    robot = sim.robot()
    res = robot.base.navigate_to(Pose2(3.0, 2.0, 0.5))
    assert res.status is MotionStatus.SUCCEEDED
    assert sim.true_base_pose.distance_to(Pose2(3.0, 2.0)) < 0.05
    # straight through the west wall: contact stops the base
    res = robot.base.navigate_to(Pose2(-1.0, 2.0, math.pi))
    assert res.status is MotionStatus.COLLISION
    assert sim.true_base_pose.x > 0.3


def test_grasp_pose_outside_workspace_fails_ik(office):
    sim = HouseholdSim(office, seed=0)
    arm = sim.robot().arm
    q_before = sim.arm_q
    far = Pose3.from_rpy(0.0, math.pi / 2, 0.0, (1.5, 0.0, 0.2))
    res = arm.move_to(far)
    assert res.status is MotionStatus.UNREACHABLE
    assert np.array_equal(sim.arm_q, q_before)
    near = Pose3.from_rpy(0.0, 0.0, 0.0, (0.45, 0.0, 0.3))
    assert arm.move_to(near).ok
    assert np.allclose(arm.tcp_pose().translation, near.translation, atol=0.01)


def test_determinism_per_seed(office):
    def run(seed: int):
        sim = HouseholdSim(office, seed=seed)
        r = sim.robot()
        r.base.navigate_to(Pose2(6.0, 2.2, 0.0), via=[Pose2(4.0, 2.0), Pose2(5.5, 2.05)])
        obs = r.perception.observe(["orange", "bowl"])
        return sim.true_base_pose.as_array(), obs.cloud_world, [d.label for d in obs.detections]

    a, b, c = run(1), run(1), run(2)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and a[2] == b[2]
    assert not np.array_equal(a[0], c[0])


def test_occluded_object_is_not_detected(office):
    start = Pose2(4.1, 1.9, -math.pi / 2)
    settings = SimSettings(
        detect_recall_max=1.0,
        confusion=(),
        detect_occlusion_exponent=0.0,
        detect_half_range_m=100.0,
    )
    sim = HouseholdSim(office, settings, seed=0, start=start)
    seen = sum(
        any(d.label == "orange" for d in sim.robot().perception.observe(["orange"]).detections)
        for _ in range(5)
    )
    assert seen >= 4
    sim = HouseholdSim(
        office,
        settings,
        seed=0,
        start=start,
        disturbances=[OccludeTarget("orange_1", Trigger(at_time_s=0.0), duration_s=5.0)],
    )
    sim.advance(0.1)
    obs = sim.robot().perception.observe(["orange"])
    assert not any(d.label == "orange" for d in obs.detections)
    sim.advance(6.0)
    seen = sum(
        any(d.label == "orange" for d in sim.robot().perception.observe(["orange"]).detections)
        for _ in range(5)
    )
    assert seen >= 4


def test_scheduled_displacement_moves_object(office):
    sim = HouseholdSim(
        office,
        seed=0,
        disturbances=[DisplaceObject("mug_1", Trigger(at_time_s=1.0), distance_m=0.4)],
    )
    before = sim.state().object_positions["mug_1"].copy()
    sim.advance(0.5)
    assert np.array_equal(sim.state().object_positions["mug_1"], before)
    sim.advance(1.0)
    after = sim.state().object_positions["mug_1"]
    assert np.linalg.norm(after[:2] - before[:2]) > 0.2
    assert any(r.event == "disturbance" for r in sim.step_log)


def test_bad_start_pose_rejected(office):
    with pytest.raises(AnchorValueError, match="collision"):
        HouseholdSim(office, start=Pose2(2.0, 4.1, 0.0))
