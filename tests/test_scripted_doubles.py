import threading
import time

import numpy as np
import pytest

from anchor.errors import AnchorAdapterError, AnchorTimeoutError
from anchor.geometry import Pose2, Pose3
from anchor.primitives.guard import AdapterTimeouts, GuardedRobot, call_with_timeout, mark_inline
from anchor.testing import (
    EMPTY,
    MISS,
    Hang,
    OutcomeQueue,
    ScriptedLanguageModel,
    ScriptedScene,
    ScriptExhaustedError,
)
from anchor.types import MotionStatus


def scene():
    s = ScriptedScene()
    s.add_object("orange", "orange", (1.0, 0.0, 0.45), (0.07, 0.07, 0.07))
    s.add_object("bowl", "bowl", (0.0, 1.5, 0.45), (0.2, 0.2, 0.08), container=True)
    s.add_furniture((0.8, -0.3, 0.0), (1.4, 0.3, 0.4))
    s.add_wall((-3, -3), (3, -2.9))
    return s


def test_outcome_queue_semantics():
    q = OutcomeQueue([1, ValueError("boom"), 2], eventually=9)
    assert q.next() == 1
    with pytest.raises(ValueError):
        q.next()
    assert [q.next(), q.next(), q.next()] == [2, 9, 9]
    with pytest.raises(ScriptExhaustedError):
        OutcomeQueue([]).next()
    h = Hang(5.0)
    q = OutcomeQueue([h, 3])
    threading.Timer(0.05, h.release).start()
    t0 = time.monotonic()
    assert q.next() == 3 and time.monotonic() - t0 < 2.0


def test_scene_grasp_carry_and_place():
    s = scene()
    robot = s.robot()
    assert robot.base.navigate_to(Pose2(0.5, 0.0, 0.0)).ok
    obs = robot.perception.observe(["orange", "bowl"])
    assert [d.label for d in obs.detections] == ["orange"]  # bowl is out of the field of view
    assert obs.scan_world.shape[0] > 0
    # TCP onto the orange: arm base at (0.5, 0, 0.3) -> orange at (0.5, 0, 0.15) in arm-base frame
    assert robot.arm.move_to(Pose3.from_translation((0.5, 0.0, 0.15))).ok
    s.arm.close.extend([EMPTY])
    assert robot.arm.close_gripper().current_a < 0.1 and s.held is None
    reading = robot.arm.close_gripper()
    assert reading.current_a > 0.6 and s.held == "orange"
    assert robot.perception.observe(["orange"]).wrist_roi_points.shape[0] > 0
    robot.base.navigate_to(Pose2(0.0, 1.0, np.pi / 2))
    robot.arm.move_to(Pose3.from_translation((0.5, 0.0, 0.2)))
    np.testing.assert_allclose(s.objects["orange"].center[:2], [0.0, 1.5], atol=1e-9)
    robot.arm.open_gripper()
    assert s.held is None
    assert 0.41 <= s.objects["orange"].center[2] <= 0.5  # dropped into the bowl
    assert (
        robot.arm.move_to(Pose3.from_translation((3.0, 0.0, 0.0))).status
        is MotionStatus.UNREACHABLE
    )
    s.perception.frames.extend([MISS])
    assert robot.perception.observe(["bowl"]).detections == ()
    assert len(s.base.navigation_commands) == 2


def test_scheduled_disturbance():
    s = scene()
    s.schedule("navigate_to", 1, lambda sc: sc.move_object("orange", (2.0, 2.0, 0.05)))
    s.base.navigate_to(Pose2(0.5, 0.0, 0.0))
    np.testing.assert_allclose(s.objects["orange"].center, [2.0, 2.0, 0.05])


def test_guard_wraps_raise_and_hang():
    s = scene()
    h = Hang(30.0)
    s.base.navigate.extend([RuntimeError("CAN bus down"), h])
    s.perception.frames.extend([h])
    g = GuardedRobot(s.robot(), AdapterTimeouts(motion_grace_s=0.1, stop_grace_s=0.1, retries=0))
    with pytest.raises(AnchorAdapterError, match="CAN bus down"):
        g.navigate_to(Pose2(1, 0, 0), timeout_s=0.1)
    t0 = time.monotonic()
    with pytest.raises(AnchorTimeoutError):
        g.navigate_to(Pose2(1, 0, 0), timeout_s=0.1)
    assert time.monotonic() - t0 < 1.0 + g.timeouts.motion_grace_s
    h.release()
    with pytest.raises(AnchorTimeoutError):
        call_with_timeout(time.sleep, 5.0, limit_s=0.05)


def test_inline_adapters_run_in_the_calling_thread_and_keep_the_wrapping():
    s = scene()
    robot = s.robot()
    seen: list[str] = []
    pose = robot.base.pose

    def spy() -> Pose2:
        seen.append(threading.current_thread().name)
        return pose()

    robot.base.pose = spy  # type: ignore[method-assign]
    GuardedRobot(robot).pose()
    mark_inline(robot.base)
    g = GuardedRobot(robot, AdapterTimeouts(retries=0))
    g.pose()
    assert seen[0].startswith("anchor-guard") and seen[1] == threading.current_thread().name
    # still wrapped: a raising inline adapter gives AnchorAdapterError, a wrong type too
    s.base.navigate.extend([RuntimeError("CAN bus down")])
    with pytest.raises(AnchorAdapterError, match="CAN bus down"):
        g.navigate_to(Pose2(1, 0, 0), timeout_s=0.1)
    robot.base.pose = lambda: "not a pose"  # type: ignore[method-assign, assignment, return-value]
    with pytest.raises(AnchorAdapterError, match="expected Pose2"):
        g.pose()


def test_simulator_adapters_are_marked_inline():
    from anchor.primitives.guard import INLINE_ATTRIBUTE
    from anchor.sim import HouseholdSim, load_scenario

    r = HouseholdSim(load_scenario("lab"), seed=0).robot()
    assert all(
        getattr(a, INLINE_ATTRIBUTE) is True for a in (r.base, r.arm, r.perception, r.grasps)
    )


def test_language_model_double():
    lm = ScriptedLanguageModel(["a", "b"])
    assert lm.complete("p1") == "a" and lm.complete("p2") == "b"
    assert lm.prompts == ["p1", "p2"]
    with pytest.raises(ScriptExhaustedError):
        lm.complete("p3")
