"""Hardware transports: the Unitree Go2 sport mode and the ARX X5 through ``arx5-interface``.

These are deliberately thin: one SDK call per transport method, no control logic (that lives in
:mod:`anchor.robots.go2_arx.adapters`). They cannot run without the robots; the tests drive them
with fakes of the SDK objects. SDK calls used (FACTS.md §6):

* Go2 (``unitree_sdk2py``, PyPI ``unitree-sdk2``): ``ChannelFactoryInitialize(domain, nic)``,
  ``SportClient().SetTimeout / Init / Move(vx, vy, vyaw) / StopMove``, and a
  ``ChannelSubscriber("rt/sportmodestate", SportModeState_)`` whose samples carry
  ``position[3]``, ``velocity[3]``, ``yaw_speed`` and ``imu_state.rpy[3]``. ``Move`` is a
  no-reply call: the base adapter re-sends it every control period.
* ARX X5 (``arx5_interface``, PyPI ``arx5-interface``): ``Arx5JointController(model, can)``,
  ``get_joint_state()`` (``pos()``, ``vel()``, ``gripper_pos``, ``gripper_torque``),
  ``JointState(dof)`` with ``pos()[:] = q`` and ``gripper_pos``, ``set_joint_cmd``.

Both SDK modules are imported lazily; a missing one raises
:class:`~anchor.errors.AnchorDependencyError` naming what to install. Pass ``modules=`` to inject
stand-ins (tests, other middleware with the same API).
"""

from __future__ import annotations

import importlib
import math
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from anchor.errors import AnchorAdapterError, AnchorDependencyError, AnchorValueError, require
from anchor.geometry import FloatArray, wrap_angle
from anchor.robots.go2_arx.transports import (
    ArmTransport,
    BaseState,
    BaseTransport,
    GripperState,
    JointState,
)

__all__ = ["Arx5Transport", "UnitreeModules", "UnitreeSportTransport", "load_unitree_modules"]


@dataclass(frozen=True)
class UnitreeModules:
    """The three ``unitree_sdk2py`` modules the Go2 transport uses."""

    channel: Any
    """``unitree_sdk2py.core.channel`` (``ChannelFactoryInitialize``, ``ChannelSubscriber``)."""
    sport: Any
    """``unitree_sdk2py.go2.sport.sport_client`` (``SportClient``)."""
    idl: Any
    """``unitree_sdk2py.idl.unitree_go.msg.dds_`` (``SportModeState_``)."""


def load_unitree_modules() -> UnitreeModules:
    """Import the Unitree SDK 2 modules.

    Raises:
        AnchorDependencyError: The SDK is not installed (it is not on the ``hardware`` extra:
            it needs CycloneDDS 0.10.x, which has no wheel for every Python).
    """
    try:
        return UnitreeModules(
            importlib.import_module("unitree_sdk2py.core.channel"),
            importlib.import_module("unitree_sdk2py.go2.sport.sport_client"),
            importlib.import_module("unitree_sdk2py.idl.unitree_go.msg.dds_"),
        )
    except ImportError as exc:
        raise AnchorDependencyError(
            "the Go2 transport needs the Unitree SDK 2 (import unitree_sdk2py): "
            "pip install unitree-sdk2 (it requires cyclonedds==0.10.2; on Python 3.11 build it "
            "against the CycloneDDS C library with CYCLONEDDS_HOME set)"
        ) from exc


class UnitreeSportTransport(BaseTransport):
    """Go2 sport-mode velocity commands and the ``rt/sportmodestate`` odometry."""

    def __init__(
        self,
        network_interface: str = "eth0",
        *,
        domain_id: int = 0,
        timeout_s: float = 10.0,
        modules: UnitreeModules | None = None,
    ) -> None:
        """Connect over DDS on ``network_interface`` (the NIC facing 192.168.123.x).

        Raises:
            AnchorDependencyError: The SDK is missing.
            AnchorAdapterError: The SDK failed to initialise.
        """
        if not (math.isfinite(timeout_s) and timeout_s > 0.0):
            raise AnchorValueError(f"timeout_s must be > 0, got {timeout_s}")
        self.modules = modules or load_unitree_modules()
        self._lock = threading.Lock()
        self._latest: Any = None
        try:
            self.modules.channel.ChannelFactoryInitialize(domain_id, network_interface)
            self.client = self.modules.sport.SportClient()
            self.client.SetTimeout(float(timeout_s))
            self.client.Init()
            self._sub = self.modules.channel.ChannelSubscriber(
                "rt/sportmodestate", self.modules.idl.SportModeState_
            )
            self._sub.Init(self._on_state, 10)
        except Exception as exc:
            raise AnchorAdapterError(f"Unitree SDK initialisation failed: {exc}") from exc

    def _on_state(self, msg: Any) -> None:
        with self._lock:
            self._latest = msg

    def send_velocity(self, vx: float, vy: float, wz: float) -> None:
        """``SportClient.Move(vx, vy, vyaw)`` (body frame, m/s and rad/s)."""
        values = (float(vx), float(vy), float(wz))
        if not all(math.isfinite(v) for v in values):
            raise AnchorValueError(f"velocity command must be finite, got {values}")
        code = self.client.Move(*values)
        if code not in (None, 0):
            raise AnchorAdapterError(f"SportClient.Move returned error code {code}")

    def stop(self) -> None:
        """``SportClient.StopMove()``."""
        code = self.client.StopMove()
        if code not in (None, 0):
            raise AnchorAdapterError(f"SportClient.StopMove returned error code {code}")

    def state(self) -> BaseState:
        """The latest ``SportModeState_`` as a :class:`BaseState` (odometry frame).

        ``velocity`` is taken to be in the odometry frame and rotated into the body frame by the
        IMU yaw.

        Raises:
            AnchorAdapterError: No state sample has arrived yet.
        """
        with self._lock:
            msg = self._latest
        if msg is None:
            raise AnchorAdapterError("no rt/sportmodestate sample received yet (is the Go2 on?)")
        x, y = float(msg.position[0]), float(msg.position[1])
        yaw = float(wrap_angle(float(msg.imu_state.rpy[2])))
        c, s = math.cos(yaw), math.sin(yaw)
        vxw, vyw = float(msg.velocity[0]), float(msg.velocity[1])
        return BaseState(
            x, y, yaw, c * vxw + s * vyw, -s * vxw + c * vyw, float(msg.yaw_speed), 0.0, ""
        )


class Arx5Transport(ArmTransport):
    """The ARX X5 joint controller (``arx5_interface.Arx5JointController``)."""

    def __init__(
        self,
        model: str = "X5",
        interface: str = "can0",
        *,
        gripper_torque_per_amp: float = 1.0,
        module: Any | None = None,
    ) -> None:
        """Open the arm on the SocketCAN ``interface``.

        Args:
            model: Arm model known to the SDK (``"X5"``).
            interface: CAN interface name.
            gripper_torque_per_amp: The SDK reports the gripper motor's torque [N m], not its
                current; the reported current is ``|torque| / gripper_torque_per_amp`` [A]
                (default 1: calibrate the adapter's current threshold on the robot).
            module: Stand-in for ``arx5_interface`` (tests).

        Raises:
            AnchorDependencyError: ``arx5-interface`` is missing (``pip install
                'anchor-robotics[hardware]'``).
            AnchorAdapterError: The controller failed to start.
        """
        if not (math.isfinite(gripper_torque_per_amp) and gripper_torque_per_amp > 0.0):
            raise AnchorValueError(
                f"gripper_torque_per_amp must be > 0, got {gripper_torque_per_amp}"
            )
        self.sdk = module if module is not None else require("arx5_interface", "hardware")
        self.torque_per_amp = float(gripper_torque_per_amp)
        try:
            self.controller = self.sdk.Arx5JointController(model, interface)
            js = self.controller.get_joint_state()
        except Exception as exc:
            raise AnchorAdapterError(f"arx5 controller on {interface!r} failed: {exc}") from exc
        self._q_cmd = np.array(js.pos(), dtype=np.float64).copy()
        self._grip_cmd = float(js.gripper_pos)
        self.dof = int(self._q_cmd.shape[0])

    def _send(self) -> None:
        cmd = self.sdk.JointState(self.dof)
        cmd.pos()[:] = self._q_cmd
        cmd.gripper_pos = self._grip_cmd
        self.controller.set_joint_cmd(cmd)

    def joint_state(self) -> JointState:
        """``get_joint_state()`` positions and velocities."""
        js = self.controller.get_joint_state()
        return JointState(
            np.array(js.pos(), dtype=np.float64),
            np.array(js.vel(), dtype=np.float64),
            float(getattr(js, "timestamp", 0.0)),
        )

    def command_joints(self, q: FloatArray) -> None:
        """``set_joint_cmd`` with ``q`` [rad] and the last gripper command."""
        arr = np.asarray(q, dtype=np.float64).reshape(-1)
        if arr.shape != (self.dof,) or not np.all(np.isfinite(arr)):
            raise AnchorValueError(f"joint command must be {self.dof} finite angles, got {arr}")
        self._q_cmd = arr.copy()
        self._send()

    def command_gripper(self, width_m: float) -> None:
        """``set_joint_cmd`` with the last joint command and ``gripper_pos = width_m`` [m]."""
        w = float(width_m)
        if not math.isfinite(w) or w < 0.0:
            raise AnchorValueError(f"gripper width must be finite and >= 0, got {width_m!r}")
        self._grip_cmd = w
        self._send()

    def gripper_state(self) -> GripperState:
        """Gripper opening [m] and the current derived from the gripper torque."""
        js = self.controller.get_joint_state()
        return GripperState(
            float(js.gripper_pos),
            abs(float(js.gripper_torque)) / self.torque_per_amp,
            float(getattr(js, "timestamp", 0.0)),
        )

    def home(self) -> None:
        """The SDK's ``reset_to_home()`` (blocking); the joint command follows it."""
        self.controller.reset_to_home()
        self._q_cmd = np.array(self.controller.get_joint_state().pos(), dtype=np.float64)

    def damp(self) -> None:
        """The SDK's ``set_to_damping()`` (safe stop)."""
        self.controller.set_to_damping()
