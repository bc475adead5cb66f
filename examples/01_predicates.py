"""Example 01: physical anchors A_t and the symbolic state S_t = G(A_t) (paper Eqs. 1-2).

A synthetic pick-and-place seen by a perfect detector: an orange on a table and a bowl. Every
frame the detections go through the :class:`~anchor.world.ObjectTracker` (stable ids, the
k-of-m stability rule), :func:`~anchor.world.build_anchors` makes the snapshot A_t, and the
:class:`~anchor.predicates.PredicateEvaluator` derives S_t with per-atom evidence (the measured
values, the thresholds, the margin). Nothing here needs a robot or a planner.

Run it with ``python examples/01_predicates.py``; it prints S_t after each phase and the evidence
behind a few atoms.
"""

from __future__ import annotations

import numpy as np

from anchor.geometry import FloatArray, Pose2
from anchor.predicates import ROBOT, Grounding, PredicateEvaluator, SymbolicState, Thresholds
from anchor.reachability.shell import DualEllipsoidShell, Ellipsoid
from anchor.types import Detection, GripperReading
from anchor.world import ObjectTracker, RobotAnchor, build_anchors

OPEN = GripperReading(width_m=0.08, current_a=0.05, closed=False)
"""An open, unloaded gripper."""
LOADED = GripperReading(width_m=0.05, current_a=1.1, closed=True)
"""A gripper closed on a 5 cm object, drawing 1.1 A."""
ORANGE_AT = np.array([2.5, 0.0, 0.45])
"""Where the orange rests on the table (world frame, m)."""
BOWL_AT = np.array([4.0, 0.0, 0.35])
"""The bowl's centre (world frame, m)."""


def blob(center: FloatArray, half_m: float | list[float], n: int, seed: int) -> FloatArray:
    """``n`` points uniformly inside a box of half-extent ``half_m`` about ``center``."""
    rng = np.random.default_rng(seed)
    half = np.broadcast_to(np.asarray(half_m, dtype=np.float64), (3,))
    return np.asarray(center, dtype=np.float64) + rng.uniform(-1.0, 1.0, (n, 3)) * half


class Scene:
    """Feeds synthetic frames through tracker -> A_t -> G(A_t)."""

    def __init__(self) -> None:
        self.thresholds = Thresholds()
        self.tracker = ObjectTracker(self.thresholds.tracker_config())
        # A spherical shell about the arm base: reachable between 0.2 m and 0.75 m.
        shell = DualEllipsoidShell(
            Ellipsoid.sphere([0.0, 0.0, 0.0], 0.75), Ellipsoid.sphere([0.0, 0.0, 0.0], 0.2)
        )
        self.evaluator = PredicateEvaluator(self.thresholds, shell=shell)
        self.groundings = [
            Grounding("orange", "item", "orange#0"),
            Grounding("bowl", "container", "bowl#0"),
        ]
        self.t = 0.0
        self.frame = 0

    def step(
        self,
        robot_x: float,
        orange_center: FloatArray,
        gripper: GripperReading = OPEN,
        holding: bool = False,
    ) -> SymbolicState:
        """One perception cycle with the robot at ``(robot_x, 0, 0)``."""
        self.t += 0.2
        self.frame += 1
        seed = 10 * self.frame
        detections = [
            Detection("orange", 0.9, blob(orange_center, 0.03, 80, seed)),
            Detection("bowl", 0.8, blob(BOWL_AT, [0.12, 0.12, 0.05], 200, seed + 1)),
        ]
        self.tracker.update(detections, self.t)
        base = Pose2(robot_x, 0.0, 0.0)
        roi = blob(orange_center, 0.02, 40, seed + 2) if holding else np.zeros((0, 3))
        robot = RobotAnchor(
            base_pose=base,
            arm_base_pose=base.to_pose3(0.4),
            gripper=gripper,
            camera_pose=base.to_pose3(1.0),
            wrist_roi_points=roi,
            timestamp=self.t,
        )
        return self.evaluator.evaluate(build_anchors(robot, self.tracker), self.groundings)


def show(phase: str, state: SymbolicState) -> None:
    """Print the true atoms of ``state``."""
    atoms = " ".join(str(a) for a in state.sorted_atoms())
    print(f"{phase:<28} S_t = {{{atoms}}}")


def main(fast: bool = False) -> dict[str, SymbolicState]:
    """Run the pick-and-place sequence; returns S_t after each phase.

    Args:
        fast: Accepted for the test suite; this example is already fast.
    """
    scene = Scene()
    states: dict[str, SymbolicState] = {}
    states["first frame"] = scene.step(0.0, ORANGE_AT)
    scene.step(0.0, ORANGE_AT)
    states["seen in 3 of 5 frames"] = scene.step(0.0, ORANGE_AT)
    states["0.5 m behind the orange"] = scene.step(2.0, ORANGE_AT)
    lifted = ORANGE_AT + np.array([0.0, 0.0, 0.2])
    states["grasped and lifted"] = scene.step(2.0, lifted, LOADED, holding=True)
    over = BOWL_AT + np.array([0.0, 0.0, 0.15])
    states["carried over the bowl"] = scene.step(3.5, over, LOADED, holding=True)
    states["released into the bowl"] = scene.step(3.5, BOWL_AT + np.array([0.0, 0.0, 0.02]))
    for phase, state in states.items():
        show(phase, state)

    first = states["first frame"].why("found", "orange")
    near = states["0.5 m behind the orange"].why("near", ROBOT, "orange")
    inside = states["released into the bowl"].why("in", "orange", "bowl")
    for evidence in (first, near, inside):
        if evidence is not None:
            print(
                f"{evidence.atom!s:<22} holds={evidence.holds!s:<5} values={dict(evidence.values)}"
                f" thresholds={dict(evidence.thresholds)} note={evidence.note!r}"
            )
    return states


if __name__ == "__main__":
    main()
