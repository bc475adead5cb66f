"""Taps on a :class:`~anchor.interfaces.Robot`: see every observation, pose, gripper reading and grasp.

:func:`tap_robot` returns a robot whose adapters forward every call to the original ones and
report the results to :class:`Tap` listeners (the MCAP recorder, the rerun viewer). The agent
cannot tell the difference: the same calls reach the same adapters in the same order.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Sequence
from typing import Any

from anchor.geometry import Pose2
from anchor.interfaces import ArmController, BaseController, GraspProposer, Perception, Robot
from anchor.types import GraspCandidates, GripperReading, Observation

__all__ = ["Tap", "tap_robot"]


class Tap:
    """A listener for :func:`tap_robot`; override the hooks you need (each is a no-op here)."""

    def observation(self, obs: Observation, queries: Sequence[str]) -> None:
        """``perception.observe(queries)`` returned ``obs``."""

    def pose(self, pose: Pose2) -> None:
        """``base.pose()`` returned ``pose`` (world frame)."""

    def gripper(self, reading: GripperReading) -> None:
        """``arm.gripper()`` (or open/close) returned ``reading``."""

    def grasps(self, candidates: GraspCandidates) -> None:
        """``grasps.propose(...)`` returned ``candidates``."""

    def event(self, event: Any) -> None:
        """An :class:`~anchor.agent.AgentEvent` (pass :meth:`event` as the agent's ``on_event``)."""


def _proxy(iface: type[abc.ABC], target: Any, overrides: dict[str, Callable[..., Any]]) -> Any:
    """An ``iface`` whose abstract methods forward to ``target`` (or to ``overrides``).

    Other attributes are looked up on ``target``.
    """

    def forward(name: str) -> Callable[..., Any]:
        def call(self: Any, *args: Any, **kwargs: Any) -> Any:
            return getattr(target, name)(*args, **kwargs)

        return call

    names = set(getattr(iface, "__abstractmethods__", ()))
    body: dict[str, Any] = {n: forward(n) for n in names}
    for n, fn in overrides.items():
        body[n] = lambda self, *a, _fn=fn, **k: _fn(*a, **k)
    body["__getattr__"] = lambda self, item: getattr(target, item)
    cls = type(f"Tapped{iface.__name__}", (iface,), body)
    return cls()


def tap_robot(robot: Robot, taps: Sequence[Tap]) -> Robot:
    """``robot`` with its perception, base, arm and grasp proposer reporting to ``taps``."""
    listeners = tuple(taps)

    def observe(queries: Sequence[str]) -> Observation:
        obs = robot.perception.observe(queries)
        for t in listeners:
            t.observation(obs, tuple(queries))
        return obs

    def pose() -> Pose2:
        p = robot.base.pose()
        for t in listeners:
            t.pose(p)
        return p

    def reading(name: str) -> Callable[..., GripperReading]:
        def call(*args: Any, **kwargs: Any) -> GripperReading:
            r: GripperReading = getattr(robot.arm, name)(*args, **kwargs)
            for t in listeners:
                t.gripper(r)
            return r

        return call

    def propose(points_world: Any, colors: Any = None) -> GraspCandidates:
        c = robot.grasps.propose(points_world, colors)
        for t in listeners:
            t.grasps(c)
        return c

    return Robot(
        base=_proxy(BaseController, robot.base, {"pose": pose}),
        arm=_proxy(
            ArmController,
            robot.arm,
            {n: reading(n) for n in ("gripper", "open_gripper", "close_gripper")},
        ),
        perception=_proxy(Perception, robot.perception, {"observe": observe}),
        grasps=_proxy(GraspProposer, robot.grasps, {"propose": propose}),
        model=robot.model,
    )
