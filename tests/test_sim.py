"""Household simulator: scenarios, physics, sensors, disturbances, determinism."""

from __future__ import annotations

import math
import re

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
from anchor.sim.core import BODY_OFFSET_M, BODY_SIZE_M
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
    from anchor.sim import contacts

    # straight at the bookshelf and the west wall: the lidar stop halts the base short of them
    res = robot.base.navigate_to(Pose2(-1.0, 2.0, math.pi))
    assert res.status is MotionStatus.ABORTED and "obstacle ahead" in res.message
    assert contacts(sim.step_log) == []
    here = sim.true_base_pose
    assert not sim.world.base_in_collision(here, BODY_SIZE_M, BODY_OFFSET_M)
    # without it, contact stops the base; the contact is logged once, naming part and element
    robot.base.lidar = None
    res = robot.base.navigate_to(Pose2(-1.0, 2.0, math.pi))
    assert res.status is MotionStatus.COLLISION
    assert sim.true_base_pose.x > 0.3 and sim.true_base_pose.x < here.x
    found = contacts(sim.step_log)
    assert [(c["part"], c["with"]) for c in found] == [("base chassis", "bookshelf")]
    assert 0.0 < found[0]["t"] <= sim.time_s


def test_arm_contact_names_the_link_and_the_furniture(office):
    from anchor.sim import contacts

    # facing the desk (front edge y = 3.75) with the chassis nose 3 cm short of it
    sim = HouseholdSim(office, seed=0, start=Pose2(2.0, 3.38, math.pi / 2))
    arm = sim.robot().arm
    res = arm.move_to(Pose3.from_rpy(0.0, 0.0, 0.0, (0.45, 0.0, 0.1)))  # into the desk top
    assert res.status is MotionStatus.COLLISION
    assert [(c["part"], c["with"]) for c in contacts(sim.step_log)] == [("arm link6", "desk")]
    assert [r.detail for r in sim.step_log if r.event == "arm_collision"] == ["arm link6 hit desk"]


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


@pytest.mark.parametrize("scenario_name", ["lab", "home_office"])
def test_displaced_objects_stay_within_reach_of_an_accessible_edge(scenario_name):
    """Every displacement lands on a surface, off the others, at most displace_max_depth_m in
    from an edge with free floor in front of it (never deep on a table against a wall)."""
    from anchor.sim import load_scenario

    scenario = load_scenario(scenario_name)
    limit = SimSettings().displace_max_depth_m
    for obj in [o.id for o in scenario.objects][:4]:
        for seed in range(6):
            sim = HouseholdSim(scenario, seed=seed)
            spot = sim.free_spot_near(obj, 0.6, np.random.default_rng(seed))
            surfs = [
                s for s in sim.world.surfaces if abs(s.z - spot[2]) < 1e-9 and s.contains(spot[:2])
            ]
            assert surfs, f"{obj} seed {seed}: {spot} is on no surface"
            assert min(sim.edge_depth(s, spot[:2]) for s in surfs) <= limit + 1e-9


def test_edge_depth_of_a_table_against_a_wall():
    """The lab workbench (y 5.15-5.95) stands against the north wall: its back edge is not
    accessible, so a point 0.1 m from the back is 0.7 m from the nearest usable (front) edge
    unless a short end is nearer."""
    from anchor.sim import load_scenario

    sim = HouseholdSim(load_scenario("lab"), seed=0)
    bench = next(s for s in sim.world.surfaces if s.owner == "workbench")
    assert sim.edge_depth(bench, np.array([2.0, 5.85])) == pytest.approx(0.7, abs=1e-9)
    assert sim.edge_depth(bench, np.array([2.0, 5.2])) == pytest.approx(0.05, abs=1e-9)
    assert sim.edge_depth(bench, np.array([1.1, 5.85])) == pytest.approx(0.1, abs=1e-9)


def test_bad_start_pose_rejected(office):
    with pytest.raises(AnchorValueError, match="collision"):
        HouseholdSim(office, start=Pose2(2.0, 4.1, 0.0))


# ------------------------------------------------------------------ interfaces and levels


def test_conformance_suite_passes_on_sim_adapters(office):
    from anchor.testing.checks import run_conformance

    sim = HouseholdSim(office, seed=0, start=Pose2(4.1, 1.9, -math.pi / 2))
    report = run_conformance(sim.robot(), queries=("orange", "bowl"))
    assert report.passed, report.summary()
    assert report.check("perception.observe_types").passed


def test_levels_visibility_contract(office):
    from anchor.sim.levels import episode, target_pixels_from

    for seed in range(3):
        e1 = episode(office, 1, seed)
        vis, frac = target_pixels_from(e1.scenario, e1.start, e1.target_id)
        assert vis >= 40 and frac >= 0.5
        assert e1.start.distance_to(Pose2(*e1.scenario.item(e1.target_id).position[:2])) < 1.5
        e2 = episode(office, 2, seed)
        vis, _ = target_pixels_from(e2.scenario, e2.start, e2.target_id)
        assert vis == 0 and not e2.disturbances
        e3 = episode(office, 3, seed)
        assert e3.disturbances and all(d.object_id == e3.target_id for d in e3.disturbances)
    e = episode(office, 2, 0, "orange", container_category="bowl")
    assert e.instruction == "put the orange in the bowl"
    with pytest.raises(AnchorValueError, match="no item of category"):
        episode(office, 1, 0, "teapot")
    with pytest.raises(AnchorValueError, match="level"):
        episode(office, 4, 0)


def test_level1_target_in_view_and_reach_from_the_start_pose(office):
    """Level 1 (§IV-A): no base motion is needed to grasp; the arm model confirms the reach."""
    from anchor.robots.go2_arx.model import load_shell
    from anchor.sim.levels import episode, target_pixels_from

    shell = load_shell()
    sim = HouseholdSim(office, seed=0)
    for seed in range(4):
        e = episode(office, 1, seed)
        center = sim.world.object(e.target_id).center
        local = sim.model.arm_base_in_world(e.start).inverse().apply(center[None, :])
        assert shell.contains(local)[0]
        ik = sim.arm_model.ik(Pose3.from_translation(local[0]), position_only=True, rng=1)
        assert ik.success
        vis, frac = target_pixels_from(e.scenario, e.start, e.target_id)
        assert vis >= 40 and frac >= 0.5


def test_level3_draws_only_the_papers_two_disturbances(office):
    from anchor.sim import DisplaceObject, OccludeTarget
    from anchor.sim.levels import episode

    kinds: set[type] = set()
    for seed in range(12):
        e = episode(office, 3, seed)
        assert 1 <= len(e.disturbances) <= 2
        kinds |= {type(d) for d in e.disturbances}
    assert kinds == {DisplaceObject, OccludeTarget}
    never = episode(office, 3, 0, settings=SimSettings(displace_prob=0.0, occlude_prob=0.0))
    assert len(never.disturbances) == 1  # Level 3 is disturbed by definition


def test_time_advances_per_observation(office):
    sim = HouseholdSim(office, SimSettings(perception_latency_s=0.1), seed=0)
    p = sim.robot().perception
    t1 = p.observe(["orange"]).timestamp
    t2 = p.observe(["orange"]).timestamp
    assert t2 == pytest.approx(t1 + 0.1)


# ------------------------------------------------------------------ grasping physics


def _grasp_at(sim, obj_id, T_world_ee, opening=0.088):
    from anchor.sim.grasping import assess_grasp

    return assess_grasp(T_world_ee, sim.world.object(obj_id), opening, sim.settings)


def test_grasp_probability_depends_on_alignment(office):
    sim = HouseholdSim(office, seed=0)
    c = sim.world.object("orange_1").center
    from anchor.sim.grasping import PAD_CENTRE_BEHIND_TCP_M

    # horizontal approach, closing horizontal, the orange centred on the pads (behind the TCP)
    level = Pose3.from_rpy(0.0, 0.0, -math.pi / 2, c).rotation
    seated = c + PAD_CENTRE_BEHIND_TCP_M * level[:, 0]
    good = Pose3(level, seated)
    g = _grasp_at(sim, "orange_1", good)
    assert g.candidate and g.probability > 0.8
    off = Pose3(level, seated + np.array([0.0, 0.0, 0.04]))  # beyond sigma
    assert _grasp_at(sim, "orange_1", off).probability < 0.5 * g.probability
    # the TCP on the centre holds it at the pad tips: less likely than seated
    assert _grasp_at(sim, "orange_1", Pose3(level, c)).probability < g.probability
    tilted = Pose3.from_rpy(0.0, math.radians(60), -math.pi / 2, seated)
    assert _grasp_at(sim, "orange_1", tilted).probability < g.probability
    narrow = _grasp_at(sim, "orange_1", good, opening=0.07)
    assert narrow.probability == 0.0 and "wider" in narrow.reason
    far = Pose3.from_rpy(0.0, 0.0, 0.0, c + np.array([0.3, 0.0, 0.0]))
    assert not _grasp_at(sim, "orange_1", far).candidate


def test_close_on_object_holds_it_and_release_drops_into_container(office):
    settings = SimSettings(grasp_success_max=1.0, slip_rate_per_s=0.0)
    sim = HouseholdSim(office, settings, seed=0)
    arm = sim.robot().arm
    # put the TCP on the orange (teleport the joints through the IK, as a perfect grasp)
    c = sim.world.object("orange_1").center
    sim.true_base_pose = Pose2(4.1, 1.05, -math.pi / 2)
    T_arm = sim.model.arm_base_in_world(sim.true_base_pose).inverse() @ Pose3.from_rpy(
        0.0, 0.0, -math.pi / 2, c
    )
    ik = sim.arm_model.ik(T_arm)
    assert ik.success
    sim._q = ik.q.copy()
    sim._q_cmd = ik.q.copy()
    reading = arm.close_gripper()
    assert sim.held_object == "orange_1"
    assert reading.width_m > 0.05 and reading.current_a > 0.6
    # carry it over the bowl and let go
    bowl = sim.world.object("bowl_1").center
    sim.world.set_object_pose("orange_1", np.array([bowl[0], bowl[1], 0.7]))
    sim._T_ee_obj = sim.tcp_world().inverse() @ Pose3.from_translation((bowl[0], bowl[1], 0.75))
    arm.open_gripper()
    assert sim.held_object is None
    assert sim.state().container_of["orange_1"] == "bowl_1"


def test_empty_close_reads_low_current(office):
    sim = HouseholdSim(office, seed=0)
    reading = sim.robot().arm.close_gripper()
    assert reading.closed and reading.width_m < 0.005 and reading.current_a < 0.4
    assert sim.held_object is None


def test_knock_from_gripper_drops_held_object(office):
    from anchor.sim import KnockFromGripper

    settings = SimSettings(grasp_success_max=1.0, slip_rate_per_s=0.0)
    sim = HouseholdSim(
        office,
        settings,
        seed=0,
        disturbances=[KnockFromGripper("orange_1", Trigger(holding=True, delay_s=0.5))],
    )
    sim.held_object = "orange_1"
    sim._T_ee_obj = sim.tcp_world().inverse() @ Pose3.from_translation(
        sim.world.object("orange_1").center
    )
    sim.advance(1.0)
    assert sim.held_object is None
    assert any(r.event == "disturbance" and "knocked" in r.detail for r in sim.step_log)


def test_object_dropped_over_the_chassis_slides_off_it_and_counts_as_a_contact(office):
    from anchor.sim.core import contacts, off_the_body

    settings = SimSettings(grasp_success_max=1.0, slip_rate_per_s=0.0)
    sim = HouseholdSim(office, settings, seed=0)
    pose = sim.true_base_pose
    # held 0.25 m ahead of the base centre, over the head: inside the chassis box
    above_head = pose.to_pose3().apply(np.array([0.25, 0.02, 0.55]))
    sim.held_object = "orange_1"
    sim.world.set_object_pose("orange_1", above_head)
    sim._T_ee_obj = sim.tcp_world().inverse() @ Pose3.from_translation(above_head)
    sim.release_held(reason="slipped")
    rest = sim.world.object("orange_1").center
    radius = sim.world.object("orange_1").radius_xy
    assert off_the_body(pose, rest[:2], radius) is None  # at rest outside the body
    assert float(np.linalg.norm(rest[:2] - above_head[:2])) < 0.35
    assert [c["with"] for c in contacts(sim.step_log)] == ["orange_1"]
    # an object released beside the body falls where it is, with no contact
    beside = pose.to_pose3().apply(np.array([0.0, 0.6, 0.55]))
    assert off_the_body(pose, beside[:2], radius) is None


# ------------------------------------------------------------------ grasp proposer


def _sphere_cap(center, radius, n=600, seed=0):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n * 3, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v = v[v[:, 0] < 0.2][:n]  # the half seen from -x
    return center + radius * v


def test_antipodal_proposer_centres_a_sphere_and_uses_anygrasp_layout():
    from anchor.sim import AntipodalGraspProposer

    c = np.array([1.0, 2.0, 0.6])
    g = AntipodalGraspProposer().propose(_sphere_cap(c, 0.038))
    assert len(g) > 0
    R = g.rotations
    assert np.allclose(np.einsum("kij,kil->kjl", R, R), np.eye(3), atol=1e-9)
    assert np.allclose(np.linalg.det(R), 1.0)
    assert np.all((g.scores >= 0) & (g.scores <= 1)) and np.all(np.diff(g.scores) <= 1e-12)
    # approach from the seen side (+x component of the approach is positive: towards -x... +x)
    assert np.all(g.approach_axes[:, 0] > -0.1)
    best = g.translations[0]
    assert np.linalg.norm(best - c) < 0.015
    assert 0.07 <= g.widths[0] <= 0.088


def test_antipodal_proposer_holds_a_tall_bottle_across_its_side_walls():
    """A one-sided view of an upright 6.6 cm x 22 cm bottle: the hidden depth is its width, not
    its height, so horizontal closings across it fit the 88 mm stroke (regression: the centre
    correction and the depth blend once used the largest extent across the view, the height)."""
    from anchor.sim import AntipodalGraspProposer

    rng = np.random.default_rng(3)
    phi = rng.uniform(-math.pi / 2, math.pi / 2, 3000)  # the half facing the camera at +x
    z = rng.uniform(0.4, 0.62, 3000)
    c = np.array([1.0, 2.0])
    pts = np.column_stack([c[0] + 0.033 * np.cos(phi), c[1] + 0.033 * np.sin(phi), z])
    g = AntipodalGraspProposer().propose(pts)
    horizontal = np.abs(g.rotations[:, 2, 1]) < 0.05
    assert np.any(horizontal)
    k = int(np.flatnonzero(horizontal)[0])
    assert 0.066 <= g.widths[k] <= 0.088
    assert np.linalg.norm(g.translations[k, :2] - c) < 0.012


def test_proposer_bad_input():
    from anchor.sim import AntipodalGraspProposer

    p = AntipodalGraspProposer()
    assert len(p.propose(np.zeros((0, 3)))) == 0
    pts = _sphere_cap(np.zeros(3), 0.03)
    pts[0] = np.nan
    assert len(p.propose(pts)) > 0  # non-finite points are dropped
    assert len(p.propose(_sphere_cap(np.zeros(3), 0.2))) == 0  # wider than the stroke
    with pytest.raises(AnchorValueError):
        AntipodalGraspProposer(max_width_m=-1.0)


# ------------------------------------------------------------------ demo pieces


def test_parse_instruction():
    from anchor.errors import AnchorParseError
    from anchor.sim.command import parse_instruction

    assert parse_instruction("put the orange in the bowl") == ("orange", "bowl")
    assert parse_instruction("Please place a red apple into the basket.") == ("apple", "basket")
    with pytest.raises(AnchorParseError):
        parse_instruction("dance")
    with pytest.raises(AnchorParseError):
        parse_instruction("put the teapot in the bowl")
    # the demo reads instructions with the grammar, not a regex of its own
    assert parse_instruction("move the mug from the desk into the basket") == ("mug", "basket")
    assert parse_instruction("pick up the cup and put it in the box") == ("cup", "box")
    with pytest.raises(AnchorParseError, match="spatial relations"):
        parse_instruction("put the orange next to the bowl")
    with pytest.raises(AnchorParseError, match="one 'put the <object> in the <container>' task"):
        parse_instruction("put the orange in the bowl and the apple in the basket")


def test_plot_episode_writes_png(office, tmp_path):
    from anchor.reachability.shell import Ellipsoid
    from anchor.sim.levels import episode
    from anchor.sim.plot import ellipse_section, plot_episode

    e = episode(office, 2, 0)
    sim = e.make_sim()
    sim.robot().base.navigate_to(Pose2(e.start.x + 0.3, e.start.y, e.start.theta))
    out = plot_episode(sim, e, [], tmp_path / "ep.png")
    assert out.stat().st_size > 10_000
    sec = ellipse_section(Ellipsoid.sphere(np.zeros(3), 1.0), 0.6)
    assert np.allclose(np.linalg.norm(sec, axis=1), 0.8)
    assert ellipse_section(Ellipsoid.sphere(np.zeros(3), 1.0), 1.5) is None


def test_scripted_episode_runs_through_the_interfaces(office):
    from anchor.sim.levels import episode
    from anchor.sim.oracle import run_scripted_episode

    e = episode(office, 2, 4)
    a = run_scripted_episode(e.make_sim(), e)
    b = run_scripted_episode(e.make_sim(), e)
    assert a.observations > 0 and a.steps == b.steps and a.success == b.success


@pytest.mark.slow
def test_demo_command_end_to_end(tmp_path, capsys):
    from anchor.cli import main

    code = main(["demo", "--level", "1", "--seed", "0", "--out", str(tmp_path), "--quiet"])
    assert code in (0, 1)
    out = capsys.readouterr().out
    assert "summary" in out and "truth" in out
    assert re.search(r"contacts   : \d+", out)
    assert (tmp_path / "trace.jsonl").stat().st_size > 0
    assert (tmp_path / "episode.png").stat().st_size > 10_000
    assert (tmp_path / "sim_log.jsonl").exists()


def test_demo_rejects_unknown_instruction(capsys):
    from anchor.cli import main

    assert main(["demo", "make me a sandwich", "--out", "/nonexistent/never"]) == 2
    assert "put the <object> in the <container>" in capsys.readouterr().err


def test_sim_settings_load_from_yaml_and_reject_bad_values(tmp_path):
    from anchor.config import load_config, save_config

    path = tmp_path / "settings.yaml"
    save_config(SimSettings(slip_rate_per_s=0.05, confusion=(("orange", "apple", 0.5),)), path)
    loaded = load_config(SimSettings, path)
    assert loaded.slip_rate_per_s == 0.05
    assert loaded.confusions_for("orange") == {"apple": 0.5}
    with pytest.raises(AnchorValueError, match="probability"):
        SimSettings(grasp_success_max=1.5)
    with pytest.raises(AnchorValueError, match="confusion"):
        SimSettings(confusion=(("orange", "apple", 2.0),))


def test_confusion_model_reports_look_alikes(office):
    start = Pose2(6.8, 2.6, math.pi / 2)  # facing the apple on the dining table
    always = SimSettings(
        confusion=(("orange", "apple", 1.0),), detect_recall_max=1.0, detect_half_range_m=100.0
    )
    never = SimSettings(confusion=(), detect_recall_max=1.0, detect_half_range_m=100.0)
    obs = HouseholdSim(office, always, seed=0, start=start).robot().perception.observe(["orange"])
    assert any(d.label == "orange" for d in obs.detections)  # the apple, mistaken
    obs = HouseholdSim(office, never, seed=0, start=start).robot().perception.observe(["orange"])
    assert not any(d.label == "orange" for d in obs.detections)


def test_slip_rate_drops_object_in_transport(office):
    sim = HouseholdSim(office, SimSettings(slip_rate_per_s=5.0), seed=0)
    sim.held_object = "orange_1"
    sim._T_ee_obj = sim.tcp_world().inverse() @ Pose3.from_translation(
        sim.world.object("orange_1").center
    )
    sim.robot().base.navigate_to(Pose2(sim.true_base_pose.x + 0.5, sim.true_base_pose.y, 0.0))
    assert sim.held_object is None
    assert any(r.event == "slipped" for r in sim.step_log)


def test_a_box_on_the_floor_stops_the_body_like_furniture():
    from anchor.sim import contacts, load_scenario

    sim = HouseholdSim(load_scenario("lab"), seed=0)
    box = sim.world.objects["box_1"]  # 0.28 x 0.20 x 0.12 m on the floor at (6.9, 2.2)
    start = Pose2(float(box.position[0]) - 1.2, float(box.position[1]), 0.0)
    sim.true_base_pose = start
    assert sim.world.floor_object_contacts(start, BODY_SIZE_M, BODY_OFFSET_M) == []
    robot = sim.robot()
    robot.base.lidar = None  # the body lidar cannot see a 0.12 m box up close anyway
    res = robot.base.navigate_to(Pose2(float(box.position[0]) + 1.0, start.y, 0.0))
    assert res.status is MotionStatus.COLLISION
    front = sim.true_base_pose.x + 0.34
    assert box.position[0] - 0.14 - 0.05 < front < box.position[0] - 0.14 + 1e-6
    found = contacts(sim.step_log)
    assert len(found) == 1 and found[0]["with"] == "box_1"
    # the body backs away from it freely
    res = robot.base.navigate_to(Pose2(start.x, start.y, 0.0))
    assert res.status is MotionStatus.SUCCEEDED


def test_the_head_lidar_sees_a_floor_box_the_body_lidar_passes_over():
    from anchor.sim import load_scenario

    sim = HouseholdSim(load_scenario("lab"), seed=0)
    box = sim.world.objects["box_1"]  # 0.12 m tall
    sim.true_base_pose = Pose2(float(box.position[0]) - 0.9, float(box.position[1]), 0.0)
    robot = sim.robot()
    obs = robot.perception.observe(["box"])

    def on_box(points):
        d = np.abs(points[:, :2] - box.position[:2])
        return int(np.count_nonzero((d[:, 0] < 0.15) & (d[:, 1] < 0.11) & (points[:, 2] > 0.05)))

    assert on_box(obs.scan_world) == 0  # the Mid-360's lowest ring passes 0.29 m over it
    assert on_box(obs.ground_scan_world) >= 3
    assert abs(obs.ground_scan_origin_world[2] - sim.settings.head_lidar_xyz_m[2]) < 1e-9
    # the lidar stop sees it too: driving at it stops short, untouched
    res = robot.base.navigate_to(Pose2(float(box.position[0]) + 1.0, float(box.position[1]), 0.0))
    assert res.status is MotionStatus.ABORTED and "obstacle ahead" in res.message
    assert not [r for r in sim.step_log if r.event == "collision"]


def test_wrist_perception_reports_the_pose_estimate_its_points_use():
    """The observation's base pose is the noisy estimate the frame was back-projected with: the
    camera pose is the arm's forward kinematics from it, within the noise of the true pose."""
    from anchor.sim import SimSettings, load_scenario
    from anchor.sim.levels import episode

    setup = episode(load_scenario("home_office"), 2, 0)
    sim = setup.make_sim(SimSettings())
    robot = sim.robot()
    s = sim.settings
    for _ in range(3):
        obs = robot.perception.observe(["mug"])
        assert obs.base_pose is not None
        true = sim.true_base_pose
        assert (
            math.hypot(obs.base_pose.x - true.x, obs.base_pose.y - true.y)
            < 6 * s.localization_noise_m
        )
        q = robot.arm.joint_positions()
        T_cam = (
            sim.model.arm_base_in_world(obs.base_pose)
            @ sim.arm_model.frame_placements(q, ["camera"])["camera"]
        )
        assert np.allclose(T_cam.translation, obs.camera_pose.translation, atol=1e-9)
        assert np.allclose(T_cam.rotation, obs.camera_pose.rotation, atol=1e-9)
