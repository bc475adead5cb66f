"""The Go2 + ARX X5 reference model: URDF, constants, mount, FK at the documented poses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from anchor.geometry import Pose3
from anchor.robots.go2_arx import model as go2
from anchor.robots.go2_arx.constants import ARM, CAMERA, GO2, MOUNT

pin = pytest.importorskip("pinocchio")


def test_shipped_urdf_is_generated_from_constants() -> None:
    assert go2.URDF_PATH.read_text(encoding="utf-8") == go2.urdf_text()


def test_fk_at_q0_matches_facts() -> None:
    arm = go2.arm_model()
    q0 = np.zeros(arm.nq)
    tcp = arm.fk(q0).translation
    np.testing.assert_allclose(tcp, [0.240, 0.001, 0.1565], atol=1e-3)
    shoulder = arm.fk(q0, "arm_link2").translation
    np.testing.assert_allclose(shoulder, [0.02, 0.0, 0.1005], atol=1e-3)
    elbow = arm.fk(q0, "arm_link3").translation
    np.testing.assert_allclose(elbow, [-0.244, 0.0, 0.1005], atol=1e-3)


def test_fk_upper_arm_up_forearm_level() -> None:
    arm = go2.arm_model()
    q = np.array([0.0, math.pi / 2, math.pi / 2, 0.0, 0.0, 0.0])
    assert arm.fk(q, "arm_link3").translation[2] == pytest.approx(0.365, abs=1e-3)
    np.testing.assert_allclose(arm.fk(q, "arm_link4").translation, [0.265, 0.0, 0.421], atol=1e-3)


def test_straight_arm_reach() -> None:
    arm = go2.arm_model()
    # Shoulder-to-TCP distance peaks near the straight-arm length 0.751 m (FACTS section 1).
    Q = arm.random_configurations(2000, 3)
    T = arm.fk_batch(Q)
    shoulder = np.stack(
        [0.02 * np.cos(Q[:, 0]), 0.02 * np.sin(Q[:, 0]), np.full(len(Q), 0.1005)], axis=1
    )
    d = np.linalg.norm(T[:, :3, 3] - shoulder, axis=1)
    assert 0.72 <= d.max() <= 0.76


def test_home_pose_is_collision_free() -> None:
    arm = go2.arm_model()
    np.testing.assert_array_equal(arm.home_q, ARM.home_q)
    assert not arm.in_collision(arm.home_q)
    assert arm.clearance(arm.home_q).distance_m > 0.0
    # The home-pose check must not be vacuous: the trunk, the legs and the ground are checked.
    checked = {name for pair in arm.collision_pairs for name in pair}
    assert {"trunk", "ground", "FL_calf", "head", "arm_link1", "arm_link3"} <= checked


def test_feet_touch_the_floor_at_the_standing_height() -> None:
    model, cmodel, _ = pin.buildModelsFromUrdf(str(go2.URDF_PATH))
    data, cdata = model.createData(), cmodel.createData()
    q = pin.neutral(model)
    pin.framesForwardKinematics(model, data, q)
    pin.updateGeometryPlacements(model, data, cmodel, cdata, q)
    lows = []
    for k, g in enumerate(cmodel.geometryObjects):
        if type(g.geometry).__name__ == "Sphere" and "calf" in g.name:
            lows.append(cdata.oMg[k].translation[2] - g.geometry.radius)
    assert len(lows) == 4
    np.testing.assert_allclose(lows, 0.0, atol=1e-4)
    trunk = data.oMf[model.getFrameId("trunk")].translation
    assert trunk[2] == pytest.approx(GO2.standing_height_m, abs=1e-6)
    assert 0.27 <= GO2.standing_height_m <= 0.30


def test_robot_model_contract() -> None:
    rm = go2.robot_model()
    assert rm.name == "go2_arx"
    assert rm.arm_base_frame == "arm_base" and rm.ee_frame == "ee"
    expected = MOUNT.arm_base_in_trunk_m[2] + GO2.standing_height_m
    assert rm.T_base_armbase.isclose(Pose3.from_translation((0.0, 0.0, expected)))
    # Shoulder about 0.45 m above the ground (FACTS section 2).
    assert expected + 0.1005 == pytest.approx(0.45, abs=0.01)
    assert rm.footprint_radius_m == pytest.approx(0.415)
    assert rm.gripper_max_width_m == pytest.approx(0.088)
    assert math.degrees(rm.camera.hfov_rad) == pytest.approx(79.8, abs=0.2)
    assert rm.urdf_path.is_file()


def test_camera_frame_looks_along_the_approach() -> None:
    arm = go2.arm_model()
    frames = arm.frame_placements(arm.home_q, ["camera", "ee"])
    optical_axis = frames["camera"].rotation[:, 2]
    approach = frames["ee"].rotation[:, 0]
    # Tilted down by the documented pitch from the approach direction.
    assert float(optical_axis @ approach) == pytest.approx(math.cos(MOUNT.camera_pitch_rad))
    assert CAMERA.depth_sigma_m(1.0) == pytest.approx(0.0042, abs=2e-4)


def test_gripper_stroke_in_urdf() -> None:
    model = pin.buildModelFromUrdf(str(go2.URDF_PATH))
    stroke = 0.0
    for name in go2.FINGER_JOINTS:
        j = model.joints[model.getJointId(name)]
        stroke += model.upperPositionLimit[j.idx_q] - model.lowerPositionLimit[j.idx_q]
    assert stroke == pytest.approx(ARM.gripper_stroke_m)


def test_joint_limits_are_the_sdk_limits() -> None:
    arm = go2.arm_model()
    np.testing.assert_allclose(arm.lower, ARM.lower_rad)
    np.testing.assert_allclose(arm.upper, ARM.upper_rad)
    model = pin.buildModelFromUrdf(str(go2.URDF_PATH))
    np.testing.assert_allclose(model.velocityLimit[:6], ARM.velocity_rad_s)
    np.testing.assert_allclose(model.effortLimit[:6], ARM.effort_nm)


def test_shipped_shell() -> None:
    from anchor.reachability.command import DEFAULT_MU_THRESHOLD

    shell = go2.load_shell()
    assert shell.robot == "go2_arx"
    assert (shell.arm_base_frame, shell.ee_frame) == (go2.ARM_BASE_FRAME, go2.EE_FRAME)
    assert shell.mu_threshold == DEFAULT_MU_THRESHOLD
    assert shell.inner is not None
    # Produced by the documented command with the fine preset.
    assert shell.sampling["resolution_m"] == 0.05
    assert shell.sampling["n_orientations"] >= 50
    assert shell.sampling["command"].startswith("anchor fit-shell --robot go2_arx --preset fine")
    for key in ("precision", "recall", "f1", "iou", "n_samples"):
        assert key in shell.fit
    # Everything the shell calls operable is within the arm's reach of the first joint.
    arm = go2.arm_model()
    assert shell.max_reach <= arm.max_reach_m + 0.1
    # In front at shoulder height (sampled mu about 0.5) is operable; beyond reach, inside the
    # trunk (just below the mount) and straight above the shoulder are not.
    inside = shell.contains([[0.375, -0.025, 0.085], [0.475, -0.025, -0.015]])
    outside = shell.contains([[1.0, 0.0, 0.0], [0.0, 0.0, -0.05], [-0.2, 0.0, -0.03]])
    assert inside.all() and not outside.any()
