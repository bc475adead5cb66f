"""ArmModel: batched FK = pinocchio, IK solutions satisfy FK and limits, collisions = coal distance."""

from __future__ import annotations

import math
import pickle
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anchor.errors import AnchorValueError
from anchor.geometry import Pose3
from anchor.reachability.kinematics import ArmModel, IKStatus, rotation_log_batch
from anchor.robots.go2_arx import model as go2

pin = pytest.importorskip("pinocchio")


@pytest.fixture(scope="module")
def arm() -> ArmModel:
    return go2.arm_model()


def _example_robot(rel: str) -> tuple[Path, Path]:
    try:
        share = Path(str(distribution("example-robot-data").locate_file("cmeel.prefix/share")))
    except PackageNotFoundError:
        pytest.skip("example-robot-data not installed (pip install 'anchor-robotics[bench]')")
    path = share / "example-robot-data" / "robots" / rel
    if not path.is_file():
        pytest.skip(f"{rel} not in this example-robot-data version")
    return path, share


def _check_ik_roundtrip(arm: ArmModel, n: int, seed: int) -> float:
    """IK on poses of random configurations; every success satisfies FK and the limits."""
    rng = np.random.default_rng(seed)
    targets = arm.random_configurations(n, rng)
    successes = 0
    for q_t in targets:
        target = arm.fk(q_t)
        res = arm.ik(target, rng=rng, restarts=8, check_collision=False)
        if not res.success:
            continue
        successes += 1
        reached = arm.fk(res.q)
        assert np.linalg.norm(reached.translation - target.translation) <= 1e-4
        assert res.position_error_m <= 1e-4
        rot = rotation_log_batch((target.rotation @ reached.rotation.T)[None])[0]
        assert np.linalg.norm(rot) <= 1e-3
        assert arm.within_limits(res.q)
    return successes / n


def test_fk_batch_matches_pinocchio(arm: ArmModel) -> None:
    Q = arm.random_configurations(50, 0)
    T = arm.fk_batch(Q)
    for q, t in zip(Q, T, strict=True):
        np.testing.assert_allclose(t, arm.fk(q).as_matrix(), atol=1e-12)


def test_ik_solutions_satisfy_fk_and_limits(arm: ArmModel) -> None:
    assert _check_ik_roundtrip(arm, 30, seed=1) >= 0.8


def test_ik_position_only(arm: ArmModel) -> None:
    target = arm.fk(np.array([0.3, 1.2, 1.0, 0.2, -0.3, 0.5]))
    res = arm.ik(Pose3.from_translation(target.translation), position_only=True, rng=3)
    assert res.success
    assert np.linalg.norm(arm.fk(res.q).translation - target.translation) <= 1e-4
    assert res.rotation_error_rad == 0.0


def test_ik_unreachable_is_a_result(arm: ArmModel) -> None:
    res = arm.ik(Pose3.from_translation((2.0, 0.0, 0.0)), position_only=True, restarts=3)
    assert res.status is IKStatus.NOT_CONVERGED and not res.success
    assert res.position_error_m > 1.0
    assert arm.within_limits(res.q)


def test_ik_is_deterministic_per_seed(arm: ArmModel) -> None:
    target = arm.fk(np.array([0.5, 1.5, 1.2, -0.4, 0.3, 0.2]))
    a = arm.ik(target, rng=7)
    b = arm.ik(target, rng=7)
    np.testing.assert_array_equal(a.q, b.q)


def test_ik_prefers_q0(arm: ArmModel) -> None:
    q_t = np.array([0.2, 1.4, 1.1, 0.1, 0.2, -0.3])
    res = arm.ik(arm.fk(q_t), q0=q_t + 0.05, rng=0)
    assert res.success
    np.testing.assert_allclose(res.q, q_t, atol=1e-3)


def test_collision_verdict_agrees_with_coal_distance(arm: ArmModel) -> None:
    Q = arm.random_configurations(300, 5)
    verdicts = []
    for q in Q:
        d = arm.clearance(q).distance_m
        if abs(d) < 1e-6:
            continue
        assert arm.in_collision(q) == (d < 0.0)
        assert arm.is_collision_free(q) == (d > 0.0)
        verdicts.append(d < 0.0)
    assert 0.1 < np.mean(verdicts) < 0.9  # both outcomes occur: the check is not vacuous
    np.testing.assert_array_equal(
        arm.collision_free_batch(Q[:50]), [arm.is_collision_free(q) for q in Q[:50]]
    )


def test_colliding_pairs_are_never_adjacent_links(arm: ArmModel) -> None:
    adjacent = {
        frozenset(("arm_base", "arm_link1")),
        frozenset(("arm_link1", "arm_link2")),
        frozenset(("arm_link2", "arm_link3")),
        frozenset(("arm_link3", "arm_link4")),
        frozenset(("arm_link4", "arm_link5")),
        frozenset(("arm_link5", "arm_link6")),
    }
    assert not adjacent & {frozenset(p) for p in arm.collision_pairs}


def test_ground_plane() -> None:
    raised = ArmModel.from_urdf(
        go2.URDF_PATH, "arm_base", "ee", body_collision=False, ground_z=0.1, n_pair_samples=0
    )
    # link1 reaches down to 0.0603 m in the arm-base frame, below a ground raised to 0.1 m.
    assert raised.in_collision(raised.home_q)
    assert raised.clearance(raised.home_q).link_b == "ground"
    free = ArmModel.from_urdf(go2.URDF_PATH, "arm_base", "ee", body_collision=False)
    assert not free.in_collision(free.home_q)


def test_body_collision_with_the_trunk(arm: ArmModel) -> None:
    # Upper arm swung back and down (q2 = 3.4): the forearm goes into the trunk.
    c = arm.clearance(np.array([0.0, 3.4, 0.5, 0.0, 0.0, 0.0]))
    assert c.in_collision and {c.link_a, c.link_b} == {"trunk", "arm_link3"}
    # Shoulder tilted forward with the forearm folded: the gripper hits the trunk top.
    c = arm.clearance(np.array([0.0, 0.9, 0.0, 0.0, 0.0, 0.0]))
    assert c.in_collision and "trunk" in {c.link_a, c.link_b}
    no_body = ArmModel.from_urdf(go2.URDF_PATH, "arm_base", "ee", body_collision=False)
    assert not no_body.in_collision(np.array([0.0, 0.9, 0.0, 0.0, 0.0, 0.0]))


def test_pickle_rebuilds(arm: ArmModel) -> None:
    copy = pickle.loads(pickle.dumps(arm))
    q = np.array([0.1, 0.5, 0.7, 0.0, 0.2, 0.3])
    assert copy.fk(q).isclose(arm.fk(q))
    assert copy.collision_pairs == arm.collision_pairs


def test_bad_inputs(arm: ArmModel, tmp_path: Path) -> None:
    with pytest.raises(AnchorValueError, match="not found"):
        ArmModel.from_urdf(tmp_path / "none.urdf", "a", "b")
    with pytest.raises(AnchorValueError, match="not in the URDF"):
        ArmModel.from_urdf(go2.URDF_PATH, "arm_base", "tcp")
    with pytest.raises(AnchorValueError, match="not an ancestor"):
        ArmModel.from_urdf(go2.URDF_PATH, "ee", "arm_base")
    with pytest.raises(AnchorValueError, match="finite joint values"):
        arm.fk([0.0, 0.0])
    with pytest.raises(AnchorValueError, match="finite joint values"):
        arm.in_collision([math.nan] * 6)
    with pytest.raises(AnchorValueError, match="frame"):
        arm.fk(arm.home_q, frame="nope")
    with pytest.raises(AnchorValueError, match="restarts"):
        arm.ik(Pose3.identity(), restarts=0)
    with pytest.raises(AnchorValueError, match="outside its limits"):
        ArmModel.from_urdf(
            go2.URDF_PATH, "arm_base", "ee", locked_joints={"finger_left_joint": 0.5}
        )
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/>", encoding="utf-8")
    with pytest.raises(AnchorValueError):
        ArmModel.from_urdf(bad, "a", "a")


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    st.floats(0.0, math.pi - 1e-6),
)
def test_rotation_log_inverts_exp(axis: list[float], angle: float) -> None:
    a = np.array(axis)
    if np.linalg.norm(a) < 1e-3:
        return
    a = a / np.linalg.norm(a)
    R = np.array(pin.exp3(a * angle))
    np.testing.assert_allclose(rotation_log_batch(R[None])[0], a * angle, atol=1e-6)


def test_rotation_log_at_pi() -> None:
    R = np.diag([1.0, -1.0, -1.0])
    w = rotation_log_batch(R[None])[0]
    assert np.linalg.norm(w) == pytest.approx(math.pi)
    np.testing.assert_allclose(np.array(pin.exp3(w)), R, atol=1e-9)


@pytest.mark.parametrize(
    ("rel", "base", "ee", "nq"),
    [
        ("panda_description/urdf/panda.urdf", "panda_link0", "panda_hand", 7),
        ("ur_description/urdf/ur5_robot.urdf", "base_link", "tool0", 6),
    ],
)
def test_other_urdfs(rel: str, base: str, ee: str, nq: int) -> None:
    path, share = _example_robot(rel)
    arm = ArmModel.from_urdf(path, base, ee, package_dirs=[share], n_pair_samples=50)
    assert arm.nq == nq
    full = pin.buildModelFromUrdf(str(path))
    data = full.createData()
    q = arm.random_configurations(1, 0)[0]
    q_full = pin.neutral(full)
    for name, value in zip(arm.joint_names, q, strict=True):
        q_full[full.joints[full.getJointId(name)].idx_q] = value
    pin.framesForwardKinematics(full, data, q_full)
    T_ref = data.oMf[full.getFrameId(base)].inverse() * data.oMf[full.getFrameId(ee)]
    np.testing.assert_allclose(arm.fk_batch(q[None])[0], T_ref.homogeneous, atol=1e-9)
    assert _check_ik_roundtrip(arm, 10, seed=2) >= 0.7
    Q = arm.random_configurations(30, 1)
    for q in Q:
        d = arm.clearance(q).distance_m
        if d > 1e-6:
            assert arm.is_collision_free(q)
        elif d < -1e-6:
            assert arm.in_collision(q)


def _ik_key(r):  # every field of an IKResult, bit for bit
    return (
        r.status,
        r.q.tobytes(),
        r.position_error_m,
        r.rotation_error_rad,
        r.iterations,
        r.restarts,
    )


@pytest.mark.parametrize("restarts", [1, 4, 6])
def test_ik_many_returns_exactly_what_ik_returns_per_pose(arm: ArmModel, restarts: int) -> None:
    rng = np.random.default_rng(7)
    poses = []
    for q in arm.random_configurations(24, rng):
        T = arm.fk(q)  # reachable, then some pushed out of reach
        poses.append(Pose3(T.rotation, T.translation * (1.0 + 0.4 * rng.random())))
    one_by_one = [arm.ik(T, restarts=restarts) for T in poses]
    together = arm.ik_many(poses, restarts=restarts)
    assert [_ik_key(r) for r in together] == [_ik_key(r) for r in one_by_one]
    statuses = {r.status for r in one_by_one}
    assert IKStatus.SUCCEEDED in statuses and len(statuses) > 1  # both outcomes exercised
    assert arm.ik_many([], restarts=restarts) == []
    with pytest.raises(AnchorValueError):
        arm.ik_many(poses, restarts=0)
