"""Example 04: operability-aware base alignment (paper Sec. III-B.2, Eqs. 7-10).

A mug stands near the edge of a low table (0.45 m); a stool stands beside the table. We build the batched cost
J(x) = w_a J_align + w_s J_shell + w_c J_chassis (+ the target-reachability term) over chassis
poses x = (x, y, theta) with the Go2 + ARX X5 shell shipped in :mod:`anchor.robots.go2_arx`, then:

* run :class:`~anchor.alignment.BasePoseRefiner` (two-stage coarse-to-fine particle swarm) from a
  naive navigation endpoint and print the refined pose, its feasibility and cost terms;
* run one :class:`~anchor.alignment.ParticleSwarm` by hand on the same objective, recording every
  batched evaluation, so the swarm's path can be drawn;
* plot the cost landscape (J minimised over the heading at each (x, y)), the obstacle cloud, the
  swarm's best-so-far path and the refined pose to ``04_base_alignment.png`` (matplotlib Agg).

Run it with ``python examples/04_base_alignment.py [output.png]``.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from anchor.alignment import BasePoseRefiner, Objective, ParticleSwarm, RefinementResult
from anchor.geometry import FloatArray, Pose2
from anchor.robots.go2_arx.model import load_shell, robot_model


def box_surface(rng: np.random.Generator, lo: list[float], hi: list[float], n: int) -> FloatArray:
    """``n`` points on the faces of the box ``[lo, hi]`` [m] (what a depth camera sees)."""
    low, high = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    points = low + rng.random((n, 3)) * (high - low)
    axis = rng.integers(0, 3, n)
    side = rng.integers(0, 2, n)
    points[np.arange(n), axis] = np.where(side == 1, high[axis], low[axis])
    return points


def scene(seed: int = 0) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The obstacle cloud, the target position and the target's own points (world frame, m)."""
    rng = np.random.default_rng(seed)
    table = box_surface(rng, [1.2, -0.6, 0.0], [1.8, 0.6, 0.45], 3000)
    stool = box_surface(rng, [0.8, 0.3, 0.0], [1.1, 0.6, 0.5], 800)
    floor = np.column_stack(
        [rng.uniform(0.0, 2.5, 600), rng.uniform(-1.2, 1.2, 600), np.zeros(600)]
    )
    target = np.array([1.24, 0.1, 0.5])
    mug = target + rng.normal(0.0, 0.02, (150, 3))
    return np.vstack([table, stool, floor, mug]), target, mug


class Recorder:
    """Wraps a batched cost and keeps every swarm it was evaluated on."""

    def __init__(self, objective: Objective) -> None:
        self.objective = objective
        self.swarms: list[FloatArray] = []
        self.costs: list[FloatArray] = []

    def __call__(self, X: FloatArray) -> FloatArray:
        """Evaluate J on ``X (P, 3)`` and record it."""
        cost = np.asarray(self.objective(X), dtype=np.float64)
        self.swarms.append(np.array(X, dtype=np.float64))
        self.costs.append(cost)
        return cost

    def best_path(self) -> FloatArray:
        """The global best after each evaluation ``(iterations + 1, 3)``."""
        path: list[FloatArray] = []
        best_x, best_cost = np.zeros(3), math.inf
        for X, cost in zip(self.swarms, self.costs, strict=True):
            k = int(np.argmin(cost))
            if cost[k] < best_cost:
                best_x, best_cost = X[k], float(cost[k])
            path.append(best_x)
        return np.array(path)


def landscape(objective: Objective, xs: FloatArray, ys: FloatArray, n_theta: int) -> FloatArray:
    """``min_theta J(x, y, theta)`` on the grid ``xs x ys`` -> ``(len(ys), len(xs))``."""
    thetas = np.linspace(-math.pi, math.pi, n_theta, endpoint=False)
    gx, gy, gt = np.meshgrid(xs, ys, thetas, indexing="ij")
    X = np.column_stack([gx.ravel(), gy.ravel(), gt.ravel()])
    J = np.asarray(objective(X), dtype=np.float64).reshape(len(xs), len(ys), n_theta)
    return np.asarray(J.min(axis=2).T)


def main(fast: bool = False, output: str | Path = "04_base_alignment.png") -> RefinementResult:
    """Refine a base pose, trace a swarm and write the plot; returns the refinement result.

    Args:
        fast: Coarser landscape grid and a smaller hand-run swarm (the test suite's setting).
        output: Where the PNG goes.
    """
    model = robot_model()
    shell = load_shell()
    cloud, target, mug = scene()
    approach = np.array([1.0, 0.0, -0.5])  # reach over the table edge, tilted down
    refiner = BasePoseRefiner(shell, model.T_base_armbase, model.footprint_radius_m)
    naive = Pose2(target[0] - 0.45, target[1], 0.0)
    result = refiner.refine(target, approach, cloud, naive, target_points_world=mug, seed=0)
    print(f"refined pose {result.pose} status {result.status.value} cost {result.cost:.4f}")
    print("terms", {name: round(value, 4) for name, value in result.terms.items()})
    print(f"{result.evaluations} evaluations in {result.time_s * 1e3:.1f} ms")
    if result.reasons:
        print("infeasible because:", "; ".join(result.reasons))

    objective = refiner.build_objective(target, approach, cloud, target_points_world=mug)
    naive_x = naive.as_array()[None, :]
    print(
        f"naive endpoint {naive}: J = {float(objective(naive_x)[0]):.4f}, target in shell: "
        f"{bool(objective.target_in_shell(naive_x)[0])}, "
        f"footprint hits: {int(objective.footprint_hits(naive_x)[0])}"
    )
    recorder = Recorder(objective)
    swarm = ParticleSwarm(particles=16 if fast else 32, iterations=15 if fast else 40)
    reach = shell.max_reach + abs(model.T_base_armbase.translation[0]) + 0.1
    lower = [target[0] - reach, target[1] - reach, -math.pi]
    upper = [target[0] + reach, target[1] + reach, math.pi]
    run = swarm.minimize(recorder, lower, upper, periodic_dims=(2,), seed=1)
    print(f"hand-run swarm: cost {run.cost:.4f} after {run.iterations} iterations")

    n = 24 if fast else 60
    xs = np.linspace(lower[0], upper[0], n)
    ys = np.linspace(lower[1], upper[1], n)
    J = landscape(objective, xs, ys, 6 if fast else 16)

    fig, ax = plt.subplots(figsize=(7, 6))
    mesh = ax.pcolormesh(xs, ys, np.log10(J + 1e-3), shading="auto", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label="log10 min over theta of J(x, y, theta)")
    tall = cloud[cloud[:, 2] > 0.03]
    ax.scatter(tall[:, 0], tall[:, 1], s=1, c="white", alpha=0.3, label="obstacle points")
    path = recorder.best_path()
    ax.plot(path[:, 0], path[:, 1], "-o", c="orange", ms=3, label="swarm best so far")
    first = recorder.swarms[0]
    ax.scatter(first[:, 0], first[:, 1], s=8, c="red", marker="x", label="initial swarm")
    for pose, colour, name in ((naive, "grey", "naive endpoint"), (result.pose, "red", "refined")):
        ax.arrow(
            pose.x,
            pose.y,
            0.2 * math.cos(pose.theta),
            0.2 * math.sin(pose.theta),
            width=0.015,
            color=colour,
            label=name,
        )
    ax.scatter([target[0]], [target[1]], marker="*", s=150, c="magenta", label="target")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    ax.legend(loc="lower left", fontsize=7)
    ax.set_title("Base-pose cost landscape (Eqs. 7-10) and the swarm's path")
    fig.tight_layout()
    fig.savefig(output, dpi=80 if fast else 120)
    plt.close(fig)
    print(f"wrote {output}")
    return result


if __name__ == "__main__":
    main(output=sys.argv[1] if len(sys.argv) > 1 else "04_base_alignment.png")
