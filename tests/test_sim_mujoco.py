"""The MuJoCo backend: physics decides grasps, slips, placements and contacts."""

import math

import numpy as np
import pytest

from anchor.errors import AnchorValueError
from anchor.geometry import Pose2, Pose3
from anchor.predicates.thresholds import Thresholds
from anchor.sim.mujoco import MujocoSim, PhysicsParams
from anchor.sim.scenario import scenario_from_mapping
from anchor.types import MotionStatus

TABLE_H = 0.42


def bench(category="orange", xy=(0.78, 0.0), start=(0.2, 0.0, 0.0), extra=(), containers=None):
    data = {
        "name": "bench",
        "rooms": [{"id": "r", "box": [-2.0, -2.0, 3.0, 2.0]}],
        "furniture": [
            {"id": "table", "kind": "table", "center": [1.0, 0.0], "size": [0.8, 0.6, TABLE_H]}
        ],
        "objects": [{"id": "it", "category": category, "support": "table", "xy": list(xy)}, *extra],
        "containers": containers or [{"id": "bin", "category": "box", "xy": [-1.5, -1.5]}],
        "robot_start": list(start),
    }
    return scenario_from_mapping(data)


def frame(approach):
    x = np.asarray(approach, dtype=float)
    x /= np.linalg.norm(x)
    y = np.array([0.0, 1.0, 0.0])
    return np.stack([x, y, np.cross(x, y)], axis=1)


def reach(sim, R, goal, back=0.10, steps=5):
    """Approach ``goal`` along the approach axis in straight-line steps (Cartesian)."""
    robot = sim.robot()
    T_wa = sim.model.arm_base_in_world(sim.true_base_pose)
    start = goal - back * R[:, 0]
    for k in range(steps + 1):
        p = start + (k / steps) * (goal - start)
        res = robot.arm.move_to(T_wa.inverse() @ Pose3(R, p), timeout_s=20.0)
        assert res.status is MotionStatus.SUCCEEDED, res.message


def grasp_and_carry(category, mode, offset_y=0.0):
    """Grasp ``it`` side-on or from above, lift 10 cm, back away 1 m and turn at full speed."""
    if mode == "side":
        sim = MujocoSim(bench(category), seed=0)
        R = frame((1.0, 0.0, 0.0))
    else:  # as close to top-down as the X5 reaches at table height: 0.5 rad off vertical
        sim = MujocoSim(bench(category, xy=(0.66, 0.0), start=(0.24, 0.0, 0.0)), seed=0)
        R = frame((math.sin(0.5), 0.0, -math.cos(0.5)))
    obj = sim.world.object("it")
    goal = obj.center.copy()
    size_z = float(obj.spec.size[2])
    if mode == "side":  # the pads and link6 keep clear of the table top
        goal[2] = max(goal[2], TABLE_H + 0.04)
    else:  # the tilted pads' lower corners keep clear of the table top too
        goal[2] = max(min(goal[2], TABLE_H + size_z - 0.03), TABLE_H + 0.035)
    goal[1] += offset_y
    reach(sim, R, goal)
    robot = sim.robot()
    closed = robot.arm.close_gripper()
    T_wa = sim.model.arm_base_in_world(sim.true_base_pose)
    lift = robot.arm.move_to(
        T_wa.inverse() @ Pose3(R, goal + np.array([0.0, 0.0, 0.10])), timeout_s=20.0
    )
    held_after_lift = sim.held_object
    drive = carry(sim)
    return sim, closed, lift, held_after_lift, drive


def carry(sim):
    """Back away 1 m at the controller's top speed (0.6 m/s), turn half round at its top yaw
    rate (1.2 rad/s) and stop, commanding the base transport directly (no obstacle stop)."""
    base = sim.robot().base.transport
    start = sim.true_base_pose
    for vx, wz, seconds in ((-0.6, 0.0, 1.0 / 0.6), (0.0, 1.2, math.pi / 1.2), (0.0, 0.0, 1.0)):
        base.send_velocity(vx, 0.0, wz)
        sim.advance(seconds)
    moved = float(np.hypot(*(sim.true_base_pose.xy - start.xy)))
    ok = moved > 0.9 and not base.state().fault
    return type("Drive", (), {"status": MotionStatus.SUCCEEDED if ok else MotionStatus.ABORTED})


def test_tcp_and_camera_match_pinocchio_fk():
    sim = MujocoSim(bench(), seed=0, start=Pose2(0.1, 0.3, 0.7))
    import mujoco

    rng = np.random.default_rng(0)
    am = sim.arm_model
    worst = 0.0
    for _ in range(30):
        q = rng.uniform(am.lower, am.upper)
        sim.data.qpos[list(sim.scene.arm_qpos)] = q
        mujoco.mj_kinematics(sim.mjmodel, sim.data)
        T_wa = sim.model.arm_base_in_world(sim.true_base_pose)
        worst = max(
            worst,
            float(np.linalg.norm(sim.tcp_world().translation - (T_wa @ am.fk(q)).translation)),
            float(
                np.linalg.norm(
                    sim.camera_world().translation
                    - (T_wa @ am.frame_placements(q, ["camera"])["camera"]).translation
                )
            ),
        )
    assert worst < 1e-3


@pytest.mark.parametrize("category", ["orange", "apple", "mug", "cup", "bottle", "can", "block"])
def test_centred_side_grasp_lifts_and_carries(category):
    sim, closed, lift, held, drive = grasp_and_carry(category, "side")
    grasps = [r.detail for r in sim.step_log if r.event == "grasp"]
    assert grasps == ["it: between both finger pads -> held"]
    th = Thresholds()
    assert closed.current_a >= th.loaded_current_a and closed.width_m >= th.min_closed_width_m
    assert lift.status is MotionStatus.SUCCEEDED and held == "it"
    assert drive.status is MotionStatus.SUCCEEDED
    assert sim.held_object == "it", [(r.t, r.event, r.detail) for r in sim.step_log if r.event]
    # still between the pads, not hanging off the finger tips
    rel = sim.tcp_world().inverse().apply(sim.world.object("it").center)
    assert np.linalg.norm(rel) < 0.03


# the bottle is left out: a cylinder without a neck tips over under a top grasp at its cap
@pytest.mark.parametrize("category", ["orange", "apple", "mug", "cup", "can", "block"])
def test_centred_top_grasp_lifts_and_carries(category):
    sim, _closed, lift, held, drive = grasp_and_carry(category, "top")
    assert lift.status is MotionStatus.SUCCEEDED and held == "it"
    assert drive.status is MotionStatus.SUCCEEDED and sim.held_object == "it"


@pytest.mark.parametrize("category", ["orange", "block"])
def test_grasp_4cm_off_centre_across_the_fingers_fails(category):
    sim, closed, _lift, held, _drive = grasp_and_carry(category, "side", offset_y=0.04)
    assert sim.held_object is None and held is None
    assert not [r for r in sim.step_log if r.event == "grasp" and r.detail.endswith("held")]
    th = Thresholds()
    assert closed.current_a < th.loaded_current_a or closed.width_m < th.min_closed_width_m


def test_empty_gripper_reads_the_empty_band():
    sim = MujocoSim(bench(), seed=0)
    reading = sim.robot().arm.close_gripper()
    assert [r.detail for r in sim.step_log if r.event == "grasp"] == ["closed on nothing"]
    th = Thresholds()
    assert reading.width_m <= th.width_band_m
    assert reading.current_a <= th.current_band_a
    assert sim.held_object is None


def drop_over_bowl(dx):
    bowl = [{"id": "bowl_1", "category": "bowl", "support": "table", "xy": [0.9, 0.15]}]
    sim = MujocoSim(bench("orange", xy=(0.9, -0.2), containers=bowl), seed=0)
    top = sim.world.object("bowl_1").position[2] + 0.07
    sim.place_object("it", np.array([0.9 + dx, 0.15, top + 0.10]))
    sim.advance(2.0)
    return sim


def test_orange_released_over_the_bowl_centre_ends_inside():
    sim = drop_over_bowl(0.0)
    assert sim.state().container_of["it"] == "bowl_1"


def test_orange_released_over_the_rim_ends_outside():
    sim = drop_over_bowl(0.09 + 0.02)
    assert sim.state().container_of["it"] is None


def test_mug_set_on_the_table_stays_upright():
    sim = MujocoSim(bench("mug"), seed=0)
    sim.place_object("it", np.array([0.8, 0.1, TABLE_H + 0.005]))
    sim.advance(2.0)
    mug = sim.world.object("it")
    assert mug.upright > 0.99
    assert abs(mug.position[2] - TABLE_H) < 0.01


def test_driving_into_the_table_edge_is_a_collision_stopped_at_contact():
    sim = MujocoSim(bench(), seed=0, start=Pose2(-0.3, 0.0, 0.0))
    base = sim.robot().base.transport  # the raw transport: no lidar stop in the way
    base.send_velocity(0.5, 0.0, 0.0)
    sim.advance(3.0)
    assert base.state().fault == "collision"
    first = next(r for r in sim.step_log if r.event == "collision")
    assert first.detail == "base head hit table"
    from anchor.sim import contacts

    assert [c["with"] for c in contacts(sim.step_log)] == ["table"]
    # stopped within 2 cm of the first contact, the head (x + 0.34) at the table's edge (0.6)
    assert abs(sim.true_base_pose.x - first.x) < 0.02
    assert abs(sim.true_base_pose.x + 0.34 - 0.6) < 0.03


def test_navigation_stops_short_of_the_table_without_touching_it():
    sim = MujocoSim(bench(), seed=0, start=Pose2(-0.3, 0.0, 0.0))
    res = sim.robot().base.navigate_to(Pose2(0.6, 0.0, 0.0), timeout_s=20.0)
    assert res.status is MotionStatus.ABORTED and "obstacle ahead" in res.message
    assert not [r for r in sim.step_log if r.event == "collision"]


def test_same_seed_gives_identical_trajectories():
    def run():
        sim, *_ = grasp_and_carry("can", "side")
        return np.array(sim.data.qpos), [(r.t, r.event, r.detail) for r in sim.step_log]

    (q1, log1), (q2, log2) = run(), run()
    assert np.array_equal(q1, q2) and log1 == log2


def test_conformance_suite_passes_on_the_mujoco_robot():
    from anchor.testing import run_conformance

    sim = MujocoSim(bench(), seed=0)
    report = run_conformance(sim.robot(), queries=("orange", "box"), timeout_s=60.0)
    assert report.passed, report.summary()


def test_level2_agent_episode_succeeds_by_ground_truth():
    from anchor.agent import AgentConfig, AnchorAgent
    from anchor.evaluation.methods import scene_graph_factory
    from anchor.sim import load_scenario
    from anchor.sim.levels import episode

    setup = episode(load_scenario("home_office"), 2, 0, "orange", container_category="bowl")
    sim = setup.make_sim(backend="mujoco")
    agent = AnchorAgent(
        sim.robot(),
        config=AgentConfig(seed=setup.seed),
        scene_graph_factory=scene_graph_factory(setup.scenario),
    )
    result = agent.run(setup.instruction)
    state = sim.state()
    assert state.container_of[setup.target_id] == setup.container_id
    assert state.held is None
    assert result.success
    assert not [r for r in sim.step_log if r.event in ("collision", "arm_collision")]
    # the ground-truth stages read MuJoCo's events as they read the kinematic backend's
    from anchor.evaluation.methods import ground_truth
    from anchor.evaluation.stages import episode_truth

    truth = episode_truth(ground_truth(sim, setup))
    assert truth is not None and all(truth.succeeded.values())


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda d: d["furniture"].append({**d["furniture"][0], "id": "t2"}), "interpenetrate"),
        (lambda d: d["objects"][0].update(support=None, xy=[0.9, 0.0]), "inside table"),
    ],
)
def test_unbuildable_scenarios_name_the_element(edit, needle):
    data = {
        "name": "bad",
        "rooms": [{"id": "r", "box": [-2.0, -2.0, 3.0, 2.0]}],
        "furniture": [
            {"id": "table", "kind": "table", "center": [1.0, 0.0], "size": [0.8, 0.6, TABLE_H]}
        ],
        "objects": [{"id": "it", "category": "orange", "support": "table", "xy": [0.9, 0.0]}],
        "containers": [{"id": "bin", "category": "box", "xy": [-1.5, -1.5]}],
        "robot_start": [0.0, 0.0, 0.0],
    }
    edit(data)
    with pytest.raises(AnchorValueError, match=needle):
        MujocoSim(scenario_from_mapping(data), seed=0)


def test_start_pose_in_the_furniture_is_refused():
    with pytest.raises(AnchorValueError, match="start pose"):
        MujocoSim(bench(), seed=0, start=Pose2(0.9, 0.0, 0.0))


def test_unstable_physics_is_a_clear_error():
    from anchor.sim.mujoco import AnchorSimulationError

    sim = MujocoSim(bench(), seed=0)
    sim.data.qvel[-6:] = np.nan
    with pytest.raises(AnchorSimulationError, match="unstable"):
        sim.advance(0.5)
    with pytest.raises(AnchorSimulationError):
        sim.advance(0.1)


def test_physics_params_are_validated():
    with pytest.raises(AnchorValueError, match="grip_force_n"):
        PhysicsParams(grip_force_n=-1.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_procedural_scenarios_build_and_settle(seed):
    from anchor.sim.scenario import generate_scenario

    scenario = generate_scenario(seed)
    sim = MujocoSim(scenario, seed=seed)
    sim.advance(0.5)
    state = sim.state()
    for obj in scenario.objects:
        assert np.linalg.norm(state.object_positions[obj.id] - obj.position) < 0.03


def test_flat_sided_items_twist_in_the_grip_as_a_line_contact_does_round_ones_as_a_patch():
    sim = MujocoSim(
        bench(
            "bottle",
            extra=[{"id": "o", "category": "orange", "support": "table", "xy": [1.2, 0.2]}],
        ),
        seed=0,
    )
    m = sim.mjmodel
    p = PhysicsParams()
    torsion = {
        m.geom(g).name.split("@")[0]: float(m.geom_friction[g, 1])
        for g in range(m.ngeom)
        if "@" in m.geom(g).name
    }
    assert torsion["it"] == pytest.approx(p.torsion_flat_m)
    assert torsion["o"] == pytest.approx(p.torsion_round_m)
    pads = [
        float(m.geom_friction[g, 1])
        for g in range(m.ngeom)
        if sim.scene.hand_geoms[g] and "finger" in m.body(int(m.geom_bodyid[g])).name
    ]
    assert pads and max(pads) == pytest.approx(p.torsion_round_m)
