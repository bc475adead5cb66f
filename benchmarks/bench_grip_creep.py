"""MuJoCo backend: how far a held item creeps along the fingers while the base turns.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_grip_creep.py

An item is grasped side-on at its centre on a bench table (the pads' middle on the item's
centre), the arm stows it, and the base turns two full turns in place at several yaw rates.
The creep is the item's displacement in the TCP frame over the turns [mm]. Then, for the
orange at the controller's top yaw rate, the same with the contact and solver settings varied
(no-slip iterations, impratio, timestep with the pad time constant, condim 6 on the pads), and
with the base still while a steady 10 N pull acts along the fingers.

A real gripper holding the item at a tenth of its friction capacity does not creep; the
numbers bound what the simulated carries lose to the simulator (see docs/limitations.md).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import math  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from anchor.geometry import Pose3  # noqa: E402
from anchor.sim.mujoco import MujocoSim, PhysicsParams  # noqa: E402
from anchor.sim.scenario import scenario_from_mapping  # noqa: E402
from anchor.types import MotionStatus  # noqa: E402

TABLE_H = 0.42
PAD_CENTRE_BEHIND_TCP_M = 0.0227


def bench_scene(category: str) -> Any:
    """A 0.8 x 0.6 m table with ``category`` on it, the robot 0.58 m away facing it."""
    return scenario_from_mapping(
        {
            "name": "creep",
            "rooms": [{"id": "r", "box": [-2.0, -2.0, 3.0, 2.0]}],
            "furniture": [
                {"id": "table", "kind": "table", "center": [1.0, 0.0], "size": [0.8, 0.6, TABLE_H]}
            ],
            "objects": [{"id": "it", "category": category, "support": "table", "xy": [0.78, 0.0]}],
            "containers": [{"id": "bin", "category": "box", "xy": [-1.5, -1.5]}],
            "robot_start": [0.2, 0.0, 0.0],
        }
    )


def grasp_and_stow(category: str, physics: PhysicsParams, pad_condim: int = 4) -> MujocoSim | None:
    """Grasp the item level, pads centred on it, lift 10 cm and stow; ``None`` if it is not held."""
    sim = MujocoSim(bench_scene(category), seed=0, physics=physics)
    if pad_condim != 4:
        m = sim.mjmodel
        for g in range(m.ngeom):
            if m.body(int(m.geom_bodyid[g])).name.startswith("finger"):
                m.geom_condim[g] = pad_condim
                m.geom_friction[g, 2] = 0.005
    robot = sim.robot()
    R = np.eye(3)  # approach +x, closing +y
    goal = sim.world.object("it").center.copy()
    goal[2] = max(goal[2], TABLE_H + 0.04)
    goal[0] += PAD_CENTRE_BEHIND_TCP_M
    T_wa = sim.model.arm_base_in_world(sim.true_base_pose)
    robot.arm.open_gripper()
    for k in range(6):  # a straight 10 cm approach in 2 cm steps
        p = goal - (0.10 - 0.02 * k) * R[:, 0]
        if robot.arm.move_to(T_wa.inverse() @ Pose3(R, p), timeout_s=20.0).status is not (
            MotionStatus.SUCCEEDED
        ):
            return None
    robot.arm.close_gripper()
    robot.arm.move_to(T_wa.inverse() @ Pose3(R, goal + np.array([0.0, 0.0, 0.10])), timeout_s=20.0)
    robot.arm.home(timeout_s=20.0)
    sim.advance(0.5)
    return sim if sim.held_object == "it" else None


def in_tcp(sim: MujocoSim) -> np.ndarray:
    return sim.tcp_world().inverse().apply(sim.world.object("it").center)


def creep_over_turns(sim: MujocoSim, wz: float, turns: float = 2.0) -> float:
    """Creep [mm] over ``turns`` full turns at ``wz`` [rad/s] (nan if the item fell)."""
    base = sim.robot().base.transport  # type: ignore[attr-defined]
    r0 = in_tcp(sim)
    base.send_velocity(0.0, 0.0, wz)
    sim.advance(2.0 * math.pi * turns / wz)
    base.send_velocity(0.0, 0.0, 0.0)
    sim.advance(0.5)
    if sim.held_object != "it":
        return math.nan
    return float(np.linalg.norm(in_tcp(sim) - r0)) * 1000.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--categories", nargs="+", default=["orange", "apple", "bottle", "block"])
    parser.add_argument("--rates", nargs="+", type=float, default=[1.2, 0.8, 0.6, 0.4])
    args = parser.parse_args()
    base = PhysicsParams()
    print(f"load average: {os.getloadavg()[0]:.2f} (1 min)")
    print("\n## creep over two full turns in place, stowed arm [mm]")
    print("| item | " + " | ".join(f"{w} rad/s" for w in args.rates) + " |")
    print("|---|" + "---|" * len(args.rates))
    for cat in args.categories:
        cells = []
        for wz in args.rates:
            sim = grasp_and_stow(cat, base)
            cells.append("not held" if sim is None else f"{creep_over_turns(sim, wz):.1f}")
        print(f"| {cat} | " + " | ".join(cells) + " |")
    print("\n## orange, two turns at 1.2 rad/s, settings varied [mm]")
    variants: list[tuple[str, PhysicsParams, int]] = [
        ("defaults", base, 4),
        ("noslip_iterations 0", dataclasses.replace(base, noslip_iterations=0), 4),
        ("noslip_iterations 50", dataclasses.replace(base, noslip_iterations=50), 4),
        ("impratio 1", dataclasses.replace(base, impratio=1.0), 4),
        ("impratio 100", dataclasses.replace(base, impratio=100.0), 4),
        (
            "timestep 1 ms, pad time constant 2 ms",
            dataclasses.replace(base, timestep_s=0.001, pad_timeconst_s=0.002),
            4,
        ),
        ("pad condim 6 (rolling friction 5 mm)", base, 6),
    ]
    for name, physics, condim in variants:
        sim = grasp_and_stow("orange", physics, condim)
        cell = "not held" if sim is None else f"{creep_over_turns(sim, 1.2):.2f}"
        print(f"| {name} | {cell} |")
    sim = grasp_and_stow("orange", base)
    if sim is not None:
        r0 = in_tcp(sim)
        body = sim.world.object("it").body
        sim.data.xfrc_applied[body, :3] = sim.tcp_world().rotation[:, 0] * 10.0
        sim.advance(10.0)
        sim.data.xfrc_applied[body, :] = 0.0
        moved = float(np.linalg.norm(in_tcp(sim) - r0)) * 1000.0
        print(f"| base still, 10 N pull along the fingers for 10 s | {moved:.2f} |")


if __name__ == "__main__":
    main()
