"""MuJoCo backend speed: physics real-time factor, one depth frame, one Level-2 agent episode.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_mujoco.py [--seeds 2] [--repeats 5]

1. **Physics real-time factor** of a Level-2 scene (``home_office``, the robot driving at 0.5 m/s
   and turning): ``mj_step`` alone, and :meth:`MujocoSim.advance` with the backend's control,
   contact and grasp bookkeeping (target >= 20x real time on one core).
2. **One depth frame** of the same scene from the same camera poses (a new pose per repeat, so
   nothing is reused between repeats), at the full 640 x 384 resolution and at the coarse grid the
   simulators cast (every 6th pixel): ``mj_multiRay`` on the MuJoCo model, the kinematic backend's
   analytic caster (:mod:`anchor.sim.raycast`) on its primitives, and trimesh on the same
   primitives as triangle meshes with Embree (``embreex``) and with its pure-numpy engine.
3. **A Level-2 AnchorAgent episode** on each backend, the same seeds, both scenarios: wall time
   (target <= 10 s on one core for MuJoCo) and ground-truth success.

Prints medians and ratios; the machine's load average is printed first (numbers taken under load
are not comparable with an idle machine's).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import math  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from anchor.geometry import Pose2  # noqa: E402
from anchor.sim import HouseholdSim, load_scenario  # noqa: E402
from anchor.sim.levels import episode  # noqa: E402
from anchor.sim.mujoco import MujocoSim  # noqa: E402


def _median_time(f: Callable[[int], Any], repeats: int) -> float:
    ts = []
    for k in range(repeats):
        t0 = time.perf_counter()
        f(k)
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def bench_physics(repeats: int) -> None:
    """Real-time factor of stepping a furnished Level-2 scene with the robot in motion."""
    import mujoco

    setup = episode(load_scenario("home_office"), 2, 0)
    sim = MujocoSim(setup.scenario, seed=0, start=setup.start)
    base = sim.robot().base
    transport = base.transport  # type: ignore[attr-defined]
    seconds = 5.0

    def advance(k: int) -> None:
        transport.send_velocity(0.5 * (-1) ** k, 0.0, 0.4)
        sim.advance(seconds)

    def raw(k: int) -> None:
        n = round(seconds / sim.physics.timestep_s)
        sim.data.ctrl[0:3] = (0.3 * (-1) ** k, 0.0, 0.4)
        for _ in range(n):
            mujoco.mj_step(sim.mjmodel, sim.data)

    t_adv = _median_time(advance, repeats)
    t_raw = _median_time(raw, repeats)
    print(f"\n== physics, home_office Level 2 ({sim.mjmodel.ngeom} geoms, {sim.mjmodel.nv} dofs)")
    print(f"   mj_step alone         : {seconds / t_raw:6.1f}x real time")
    print(f"   MujocoSim.advance     : {seconds / t_adv:6.1f}x real time (target >= 20x)")


def bench_depth(repeats: int) -> None:
    """One depth frame, four casters, the same rays from new camera poses every repeat."""
    import trimesh

    sc = load_scenario("home_office")
    poses = [Pose2(4.1 + 0.05 * k, 1.9 - 0.03 * k, -math.pi / 2 + 0.05 * k) for k in range(repeats)]
    kin = HouseholdSim(sc, seed=0, start=poses[0])
    mj = MujocoSim(sc, seed=0, start=poses[0])
    from bench_sim import primitives_as_mesh

    scene = primitives_as_mesh(kin)
    engines: dict[str, Any] = {
        "trimesh + embree": trimesh.ray.ray_pyembree.RayMeshIntersector(scene)
        if trimesh.ray.has_embree
        else None,
        "trimesh (numpy)": trimesh.ray.ray_triangle.RayMeshIntersector(scene),
    }
    intr = kin.intrinsics
    rays = intr.ray_directions()
    units = rays / np.linalg.norm(rays, axis=1, keepdims=True)
    stride = kin.settings.depth_coarse_stride
    rows = np.arange(stride // 2, intr.height, stride)
    cols = np.arange(stride // 2, intr.width, stride)
    coarse = (rows[:, None] * intr.width + cols[None, :]).ravel()

    def camera(k: int) -> tuple[np.ndarray, np.ndarray]:
        kin.true_base_pose = poses[k]
        T = kin.camera_world()
        return T.translation, T.rotation

    for label, pix in (("full 640x384", np.arange(units.shape[0])), ("coarse grid", coarse)):
        dirs_cam = units[pix]
        results: dict[str, float] = {}
        hits: dict[str, np.ndarray] = {}
        skipped: list[str] = []

        def analytic(
            k: int, dirs_cam: np.ndarray = dirs_cam, hits: dict[str, np.ndarray] = hits
        ) -> None:
            o, R = camera(k)
            hits["analytic"] = kin.world.shapes.cast(o, dirs_cam @ R.T, 5.0).distance_m

        def mujoco_rays(
            k: int, dirs_cam: np.ndarray = dirs_cam, hits: dict[str, np.ndarray] = hits
        ) -> None:
            o, R = camera(k)
            d, g = mj._cast(o, dirs_cam @ R.T, np.array([1, 1, 0, 1, 0, 0], np.uint8), 5.0)
            hits["mujoco"] = np.where(g >= 0, d, np.inf)

        results["mj_multiRay (MuJoCo)"] = _median_time(mujoco_rays, repeats)
        results["analytic (anchor.sim.raycast)"] = _median_time(analytic, repeats)
        for name, engine in engines.items():
            if engine is None:
                print(f"   {name}: not installed (pip install embreex)")
                continue
            if name == "trimesh (numpy)" and label.startswith("full"):
                # its candidate (ray, triangle) pairs of a full frame exceed 10 GB of memory
                skipped.append(f"   {name}: skipped at full resolution (memory)")
                continue
            n = repeats

            def peer(k: int, engine: Any = engine, dirs_cam: np.ndarray = dirs_cam) -> None:
                o, R = camera(k)
                dirs = dirs_cam @ R.T
                origins = np.broadcast_to(o, dirs.shape).copy()
                loc, idx, _ = engine.intersects_location(origins, dirs, multiple_hits=False)
                d = np.full(dirs.shape[0], np.inf)
                d[idx] = np.linalg.norm(loc - origins[idx], axis=1)

            results[name] = _median_time(peer, n)
        ours = results["mj_multiRay (MuJoCo)"]
        print(f"\n== one depth frame, {label}: {pix.size} rays")
        for name, t in results.items():
            print(f"   {name:<30}: median {1000 * t:8.2f} ms   ({t / ours:5.1f}x mj_multiRay)")
        for line in skipped:
            print(line)
        a, m = hits["analytic"], hits["mujoco"]
        both = np.isfinite(a) & np.isfinite(m)
        agree = float(np.mean(np.abs(a[both] - m[both]) < 0.01)) if both.any() else float("nan")
        print(f"   MuJoCo and analytic hits within 1 cm (last pose): {100 * agree:.1f} %")


def bench_episodes(seeds: int) -> None:
    """A Level-2 AnchorAgent episode on each backend, the same seeds, both scenarios."""
    from anchor.agent import AgentConfig, AnchorAgent
    from anchor.evaluation.methods import scene_graph_factory

    rows: dict[str, list[tuple[float, bool, float]]] = {"mujoco": [], "kinematic": []}
    for name in ("home_office", "lab"):
        for seed in range(seeds):
            setup = episode(load_scenario(name), 2, seed)
            for backend in rows:
                sim = setup.make_sim(backend=backend)
                agent = AnchorAgent(
                    sim.robot(),
                    config=AgentConfig(seed=setup.seed),
                    scene_graph_factory=scene_graph_factory(setup.scenario),
                )
                t0 = time.perf_counter()
                agent.run(setup.instruction)
                wall = time.perf_counter() - t0
                ok = sim.state().container_of.get(setup.target_id) == setup.container_id
                rows[backend].append((wall, ok, sim.time_s))
                print(
                    f"   {name} seed {seed} {backend:<9}: {wall:6.2f} s wall, "
                    f"{sim.time_s:6.1f} s simulated, {'success' if ok else 'failure'} (ground truth)"
                )
    print(f"\n== Level-2 AnchorAgent episodes ({2 * seeds} per backend)")
    med_k = statistics.median(w for w, _, _ in rows["kinematic"])
    for backend, r in rows.items():
        med = statistics.median(w for w, _, _ in r)
        sr = sum(ok for _, ok, _ in r)
        print(
            f"   {backend:<9}: median {med:6.2f} s wall ({med / med_k:4.2f}x kinematic), "
            f"{sr}/{len(r)} succeeded"
        )
    print("   target: <= 10 s wall per MuJoCo episode on one core")


def main() -> None:
    """Run the three benchmarks."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=2, help="episode seeds per scenario")
    parser.add_argument("--repeats", type=int, default=5, help="repeats of the timed parts")
    parser.add_argument("--skip-episodes", action="store_true", help="physics and depth only")
    args = parser.parse_args()
    print(f"load average: {os.getloadavg()[0]:.2f} (1 min); cores: {os.cpu_count()}")
    bench_physics(args.repeats)
    bench_depth(args.repeats)
    if not args.skip_episodes:
        bench_episodes(args.seeds)


if __name__ == "__main__":
    main()
