"""Go2/ARX adapters over transports, and the hardware transports against fakes of the SDKs."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import ClassVar

import numpy as np
import pytest

from anchor.errors import AnchorAdapterError, AnchorDependencyError, AnchorValueError
from anchor.geometry import Pose2, Pose3
from anchor.robots.go2_arx.adapters import (
    ArxArmController,
    BaseControllerConfig,
    Go2BaseController,
)
from anchor.robots.go2_arx.hardware import Arx5Transport, UnitreeModules, UnitreeSportTransport
from anchor.robots.go2_arx.transports import (
    ArmTransport,
    BaseState,
    BaseTransport,
    CameraIntrinsics,
    Clock,
    GripperState,
    JointState,
)
from anchor.types import MotionStatus


class FakeClock(Clock):
    def __init__(self, on_sleep=None):
        self.t = 0.0
        self.on_sleep = on_sleep

    def now(self) -> float:
        return self.t

    def sleep(self, duration_s: float) -> None:
        self.t += duration_s
        if self.on_sleep:
            self.on_sleep(duration_s)


class KinematicBase(BaseTransport):
    """Integrates commanded velocities exactly; optional wall at x = wall_x."""

    def __init__(self, wall_x: float | None = None, fail_after: int | None = None):
        self.x = self.y = self.yaw = 0.0
        self.v = (0.0, 0.0, 0.0)
        self.wall_x = wall_x
        self.fault = ""
        self.calls = 0
        self.fail_after = fail_after

    def send_velocity(self, vx, vy, wz):
        self.calls += 1
        if self.fail_after is not None and self.calls > self.fail_after:
            raise RuntimeError("DDS write failed")
        self.v = (vx, vy, wz)

    def step(self, dt):
        vx, vy, wz = self.v
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        nx = self.x + (c * vx - s * vy) * dt
        if self.wall_x is not None and nx > self.wall_x:
            self.fault = "collision"
            self.v = (0.0, 0.0, 0.0)
            return
        self.x, self.y = nx, self.y + (s * vx + c * vy) * dt
        self.yaw += wz * dt

    def state(self):
        return BaseState(self.x, self.y, self.yaw, *self.v, 0.0, self.fault)


def test_base_follows_waypoints_to_goal():
    base = KinematicBase()
    clock = FakeClock(base.step)
    ctrl = Go2BaseController(base, clock)
    res = ctrl.navigate_to(Pose2(2.0, 1.0, math.pi / 2), via=[Pose2(1.0, 0.0)])
    assert res.status is MotionStatus.SUCCEEDED
    assert math.hypot(base.x - 2.0, base.y - 1.0) < BaseControllerConfig().position_tolerance_m
    assert abs(base.yaw - math.pi / 2) < BaseControllerConfig().yaw_tolerance_rad
    assert res.distance_m > 2.0  # went through the waypoint, not straight
    assert base.v == (0.0, 0.0, 0.0)


def test_base_turns_gently_while_the_gripper_holds_a_load():
    cfg = BaseControllerConfig()
    peaks = {}
    for name, payload in (("empty", lambda: False), ("loaded", lambda: True), ("unknown", None)):
        base = KinematicBase()
        seen = []

        def step(dt, base=base, seen=seen):
            seen.append(abs(base.v[2]))
            base.step(dt)

        res = Go2BaseController(base, FakeClock(step), payload=payload).navigate_to(
            Pose2(0.0, 0.0, math.pi)
        )
        assert res.status is MotionStatus.SUCCEEDED
        peaks[name] = max(seen)
    assert peaks["loaded"] == pytest.approx(cfg.carry_max_angular_rps)
    assert peaks["empty"] == pytest.approx(cfg.max_angular_rps)
    assert peaks["unknown"] == pytest.approx(cfg.max_angular_rps)

    def broken():
        raise RuntimeError("gripper bus down")

    base = KinematicBase()
    seen = []

    def step2(dt):
        seen.append(abs(base.v[2]))
        base.step(dt)

    Go2BaseController(base, FakeClock(step2), payload=broken).navigate_to(Pose2(0.0, 0.0, 2.0))
    assert max(seen) == pytest.approx(cfg.carry_max_angular_rps)  # a failed reading: loaded


def test_base_collision_and_timeout_and_sdk_error():
    base = KinematicBase(wall_x=0.5)
    clock = FakeClock(base.step)
    res = Go2BaseController(base, clock).navigate_to(Pose2(2.0, 0.0))
    assert res.status is MotionStatus.COLLISION
    base = KinematicBase()
    clock = FakeClock(base.step)
    res = Go2BaseController(base, clock).navigate_to(Pose2(50.0, 0.0), timeout_s=2.0)
    assert res.status is MotionStatus.TIMEOUT
    base = KinematicBase(fail_after=3)
    res = Go2BaseController(base, FakeClock(base.step)).navigate_to(Pose2(2.0, 0.0))
    assert res.status is MotionStatus.ERROR and "DDS write failed" in res.message


class StuckBase(KinematicBase):
    def step(self, dt):  # commands are accepted but nothing moves (e.g. on a slippery floor)
        pass


def test_base_stall_is_aborted():
    base = StuckBase()
    res = Go2BaseController(base, FakeClock(base.step)).navigate_to(Pose2(1.0, 0.0))
    assert res.status is MotionStatus.ABORTED and "stalled" in res.message


class FakeArm(ArmTransport):
    def __init__(self, model):
        self.q = np.array(model.home_q)
        self.cmd = self.q.copy()
        self.width = 0.088
        self.current = 0.1

    def step(self, dt):
        self.q = self.q + np.clip(self.cmd - self.q, -3 * dt, 3 * dt)

    def joint_state(self):
        return JointState(self.q, np.zeros(6))

    def command_joints(self, q):
        self.cmd = np.array(q)

    def command_gripper(self, width_m):
        self.width = width_m
        self.current = 1.2 if width_m < 0.01 else 0.1

    def gripper_state(self):
        return GripperState(self.width, self.current)


@pytest.fixture(scope="module")
def arm_model():
    from anchor.robots.go2_arx.model import arm_model

    return arm_model()


def test_arm_moves_by_ik_and_refuses_unreachable(arm_model):
    arm = FakeArm(arm_model)
    ctrl = ArxArmController(arm, arm_model, FakeClock(arm.step))
    target = Pose3.from_rpy(0.0, 0.3, 0.0, (0.4, 0.0, 0.3))
    res = ctrl.move_to(target)
    assert res.ok, res.message
    assert np.allclose(arm_model.fk(arm.q).translation, target.translation, atol=0.01)
    q = arm.q.copy()
    res = ctrl.move_to(Pose3.from_translation((2.0, 0.0, 0.0)))
    assert res.status is MotionStatus.UNREACHABLE and np.array_equal(arm.q, q)
    reading = ctrl.close_gripper()
    assert reading.closed and reading.current_a > 1.0
    with pytest.raises(AnchorValueError):
        ctrl.open_gripper(0.5)


def test_intrinsics_from_fov_and_rays():
    intr = CameraIntrinsics.from_fov(640, 384, math.radians(87), math.radians(58), 0.28, 3.0)
    rays = intr.ray_directions()
    assert rays.shape == (640 * 384, 3)
    half_h = math.degrees(math.atan(abs(rays[0, 0])))
    assert abs(half_h - 43.5) < 0.2
    with pytest.raises(AnchorValueError):
        CameraIntrinsics(0, 10, 1, 1, 0, 0, 0.1, 1.0)


# --------------------------------------------------------------------------- SDK fakes


class FakeSportState:
    def __init__(self, x, y, yaw, vx_world, vy_world, wz):
        self.position = [x, y, 0.3]
        self.velocity = [vx_world, vy_world, 0.0]
        self.yaw_speed = wz
        self.imu_state = SimpleNamespace(rpy=[0.0, 0.0, yaw])


class FakeSportClient:
    instances: ClassVar[list[FakeSportClient]] = []

    def __init__(self):
        self.moves = []
        self.stopped = 0
        self.timeout = None
        self.inited = False
        self.code = 0
        FakeSportClient.instances.append(self)

    def SetTimeout(self, t):
        self.timeout = t

    def Init(self):
        self.inited = True

    def Move(self, vx, vy, vyaw):
        self.moves.append((vx, vy, vyaw))
        return self.code

    def StopMove(self):
        self.stopped += 1
        return 0


class FakeSubscriber:
    last: FakeSubscriber | None = None

    def __init__(self, topic, kind):
        self.topic, self.kind = topic, kind
        self.cb = None
        FakeSubscriber.last = self

    def Init(self, cb, depth):
        self.cb = cb


def fake_unitree():
    calls = []
    channel = SimpleNamespace(
        ChannelFactoryInitialize=lambda d, nic: calls.append((d, nic)),
        ChannelSubscriber=FakeSubscriber,
    )
    return UnitreeModules(
        channel,
        SimpleNamespace(SportClient=FakeSportClient),
        SimpleNamespace(SportModeState_=object),
    ), calls


def test_unitree_transport_against_fakes():
    modules, calls = fake_unitree()
    t = UnitreeSportTransport("enp3s0", modules=modules)
    client = FakeSportClient.instances[-1]
    assert calls == [(0, "enp3s0")] and client.inited and client.timeout == 10.0
    assert FakeSubscriber.last.topic == "rt/sportmodestate"
    with pytest.raises(AnchorAdapterError, match="no rt/sportmodestate"):
        t.state()
    FakeSubscriber.last.cb(FakeSportState(1.0, 2.0, math.pi / 2, 0.0, 0.5, 0.1))
    s = t.state()
    assert (s.x, s.y) == (1.0, 2.0) and abs(s.yaw - math.pi / 2) < 1e-12
    assert abs(s.vx - 0.5) < 1e-12 and abs(s.vy) < 1e-12  # world +y is body forward at yaw 90
    t.send_velocity(0.3, 0.0, 0.2)
    assert client.moves[-1] == (0.3, 0.0, 0.2)
    t.stop()
    assert client.stopped == 1
    client.code = 3104
    with pytest.raises(AnchorAdapterError, match="3104"):
        t.send_velocity(0.1, 0.0, 0.0)
    with pytest.raises(AnchorValueError):
        t.send_velocity(float("nan"), 0.0, 0.0)


def test_missing_sdks_name_what_to_install(monkeypatch):
    import builtins

    real = builtins.__import__

    def fake_import(name, *args, **kwargs):
        if name.startswith(("unitree_sdk2py", "arx5_interface")):
            raise ImportError(name)
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake_import)
    with pytest.raises(AnchorDependencyError, match="pip install unitree-sdk2"):
        UnitreeSportTransport()
    with pytest.raises(AnchorDependencyError, match=r"anchor-robotics\[hardware\]"):
        Arx5Transport()


class FakeArxJointState:
    def __init__(self, dof=6):
        self._pos = np.zeros(dof)
        self._vel = np.zeros(dof)
        self.gripper_pos = 0.0
        self.gripper_torque = 0.0
        self.timestamp = 0.0

    def pos(self):
        return self._pos

    def vel(self):
        return self._vel


class FakeArxController:
    def __init__(self, model, interface):
        self.model, self.interface = model, interface
        self.state = FakeArxJointState()
        self.state.gripper_pos = 0.08
        self.cmds = []
        self.homed = False

    def get_joint_state(self):
        return self.state

    def set_joint_cmd(self, cmd):
        self.cmds.append((cmd.pos().copy(), cmd.gripper_pos))

    def reset_to_home(self):
        self.homed = True

    def set_to_damping(self):
        pass


def test_arx5_transport_against_fakes():
    sdk = SimpleNamespace(Arx5JointController=FakeArxController, JointState=FakeArxJointState)
    t = Arx5Transport("X5", "can1", gripper_torque_per_amp=0.5, module=sdk)
    ctrl = t.controller
    assert (ctrl.model, ctrl.interface) == ("X5", "can1")
    t.command_joints(np.full(6, 0.1))
    assert np.allclose(ctrl.cmds[-1][0], 0.1) and ctrl.cmds[-1][1] == 0.08
    t.command_gripper(0.02)
    assert np.allclose(ctrl.cmds[-1][0], 0.1) and ctrl.cmds[-1][1] == 0.02
    ctrl.state.gripper_torque = -0.6
    ctrl.state.gripper_pos = 0.031
    g = t.gripper_state()
    assert g.width_m == 0.031 and abs(g.current_a - 1.2) < 1e-12
    with pytest.raises(AnchorValueError):
        t.command_joints(np.zeros(5))
    t.home()
    assert ctrl.homed


def test_base_stop_ends_a_running_navigation_as_aborted():
    base = KinematicBase()
    sleeps = []

    def step(dt):
        base.step(dt)
        sleeps.append(dt)
        if len(sleeps) == 5:
            ctrl.stop()  # what the guard does from its thread when the call times out

    ctrl = Go2BaseController(base, FakeClock(step))
    result = ctrl.navigate_to(Pose2(5.0, 0.0, 0.0), timeout_s=60.0)
    assert result.status is MotionStatus.ABORTED
    assert len(sleeps) == 5 and base.v == (0.0, 0.0, 0.0) and 0.0 < base.x < 1.0
    # the stop does not outlive the call: the next navigation runs to its goal
    assert ctrl.navigate_to(Pose2(0.5, 0.0, 0.0), timeout_s=60.0).ok


def test_arm_stop_holds_the_measured_joints_and_ends_the_motion(arm_model):
    arm = FakeArm(arm_model)
    sleeps = []

    def step(dt):
        arm.step(dt)
        sleeps.append(dt)
        if len(sleeps) == 2:
            ctrl.stop()

    ctrl = ArxArmController(arm, arm_model, FakeClock(step))
    target = Pose3.from_rpy(0.0, 0.3, 0.0, (0.4, 0.0, 0.3))
    result = ctrl.move_to(target, timeout_s=30.0)
    assert result.status is MotionStatus.ABORTED
    np.testing.assert_allclose(arm.cmd, arm.q)  # holds where it is
    assert len(sleeps) == 2
    assert ctrl.move_to(target, timeout_s=30.0).ok


class FixedLidar:
    """A lidar whose sweep holds fixed points: ``robot`` ones in the base frame (they move with
    it), ``world`` ones in the world frame (an obstacle)."""

    def __init__(self, base: KinematicBase, robot=(), world=()):
        self.base = base
        self.robot = np.asarray(robot, dtype=float).reshape(-1, 3)
        self.world = np.asarray(world, dtype=float).reshape(-1, 3)

    def scan(self):
        from anchor.robots.go2_arx.transports import LidarScan

        c, s = math.cos(self.base.yaw), math.sin(self.base.yaw)
        d = self.world - np.array([self.base.x, self.base.y, 0.0])
        local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)
        return LidarScan(np.vstack([self.robot, local]), 0.0)


def _lidar_base(lidar_points):
    from anchor.types import FootprintBox

    base = KinematicBase()
    lidar = FixedLidar(base, **lidar_points)
    box = FootprintBox(-0.38, 0.34, -0.165, 0.165)
    return base, Go2BaseController(base, FakeClock(base.step), lidar=lidar, footprint=box)


def test_lidar_stop_ignores_the_robots_own_load_but_not_an_obstacle():
    # a carried object over the front of the body, at lidar height: the robot itself
    load = [[0.2 + 0.01 * k, 0.01 * (k - 3), 0.3] for k in range(7)]
    base, ctrl = _lidar_base({"robot": load})
    assert ctrl.navigate_to(Pose2(1.0, 0.5, 1.0)).status is MotionStatus.SUCCEEDED
    # the same load and a post 0.8 m ahead: the base stops short of the post, untouched
    post = [[0.8, 0.02 * k, 0.2] for k in range(-3, 4)]
    base, ctrl = _lidar_base({"robot": load, "world": post})
    res = ctrl.navigate_to(Pose2(2.0, 0.0))
    assert res.status is MotionStatus.ABORTED and "obstacle ahead" in res.message
    assert 0.8 - 0.34 - 0.3 < base.x < 0.8 - 0.34
