"""Household simulator speed: one Level-2 episode on one core, with a profile of where time goes.

    python benchmarks/bench_sim.py [--seeds 6] [--driver scripted|agent|both] [--profile]

Reports, per driver, the median (and min/max) wall time of a Level-2 episode over seeds in both
built-in scenarios (target: <= 2 s), the simulated time, and a cProfile breakdown of the
simulator's parts (depth ray casting, lidar, detection, arm-vs-scene collision, base collision,
IK, grasp proposals) against the rest (the agent's planning and world model). The ray caster is
compared with a named peer in the same run: trimesh's ray-triangle engine on the same scene as
meshes (one depth frame of the same rays).

Drivers: ``scripted`` is :func:`anchor.sim.oracle.run_scripted_episode` (ground-truth goals, all
robot I/O through the adapters); ``agent`` is :class:`anchor.agent.AnchorAgent` with the default
Fast Downward planner.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import pstats  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402

from anchor.interfaces import Robot  # noqa: E402
from anchor.sim import HouseholdSim, load_scenario  # noqa: E402
from anchor.sim.levels import EpisodeSetup, episode  # noqa: E402

PARTS: dict[str, tuple[str, str]] = {
    "depth render (ray cast)": ("sensors.py", "render_depth"),
    "lidar sweep (ray cast)": ("core.py", "lidar_scan"),
    "detection + segmentation": ("sensors.py", "simulate_detections"),
    "observe() total (adapter)": ("adapters.py", "observe"),
    "arm vs scene collision (coal)": ("core.py", "_arm_hits_scene"),
    "base vs scene collision (fcl)": ("world.py", "base_in_collision"),
    "IK (pinocchio ArmModel.ik)": ("kinematics.py", "ik"),
    "grasp proposer": ("grasping.py", "propose"),
    "sim stepping total": ("core.py", "advance"),
}


def _cumulative(stats: pstats.Stats, file_suffix: str, func: str) -> float:
    total = 0.0
    for (filename, _line, name), (_cc, _nc, _tt, ct, _callers) in stats.stats.items():  # type: ignore[attr-defined]
        if name == func and filename.endswith(file_suffix):
            total += ct
    return total


ADAPTER_TIME: dict[str, float] = {}
"""Wall time spent inside each robot adapter method (all threads) [s]."""


def _timed_robot(sim: HouseholdSim) -> Robot:
    """The simulator's robot with every adapter method timed into ADAPTER_TIME."""
    robot = sim.robot()
    methods = {
        robot.base: ("navigate_to", "pose", "stop"),
        robot.arm: ("move_to", "home", "open_gripper", "close_gripper", "gripper"),
        robot.perception: ("observe",),
        robot.grasps: ("propose",),
    }
    for obj, names in methods.items():
        for name in names:
            fn = getattr(obj, name)

            def wrapped(
                *a: object,
                _fn: Callable[..., object] = fn,
                _key: str = f"{type(obj).__name__}.{name}",
                **k: object,
            ) -> object:
                t0 = time.perf_counter()
                try:
                    return _fn(*a, **k)
                finally:
                    ADAPTER_TIME[_key] = ADAPTER_TIME.get(_key, 0.0) + time.perf_counter() - t0

            setattr(obj, name, wrapped)
    return robot


def run_scripted(setup: EpisodeSetup) -> tuple[bool, float]:
    from anchor.sim.oracle import run_scripted_episode

    sim = setup.make_sim()
    _timed_robot(sim)
    out = run_scripted_episode(sim, setup)
    return out.success, sim.time_s


def run_agent(setup: EpisodeSetup) -> tuple[bool, float]:
    from anchor.agent import AgentConfig, AnchorAgent
    from anchor.sim.command import scene_graph_factory

    sim = setup.make_sim()
    agent = AnchorAgent(
        _timed_robot(sim),
        config=AgentConfig(seed=setup.seed),
        scene_graph_factory=scene_graph_factory(setup.scenario),
    )
    result = agent.run(setup.instruction)
    return result.success, sim.time_s


def bench_driver(
    name: str,
    fn: Callable[[EpisodeSetup], tuple[bool, float]],
    setups: list[EpisodeSetup],
    profile: bool,
) -> None:
    fn(setups[0])  # warm-up: imports, URDF, caches
    ADAPTER_TIME.clear()
    walls, sims, ok = [], [], 0
    for s in setups:
        t0 = time.perf_counter()
        success, sim_t = fn(s)
        walls.append(time.perf_counter() - t0)
        sims.append(sim_t)
        ok += int(success)
    adapter_time = dict(ADAPTER_TIME)
    prof = None
    if profile:  # a second, profiled pass (cProfile slows the run down)
        prof = cProfile.Profile()
        t_prof = time.perf_counter()
        prof.enable()
        for s in setups:
            fn(s)
        prof.disable()
        t_prof = time.perf_counter() - t_prof
    print(f"\n== driver: {name} ({len(setups)} Level-2 episodes, both scenarios)")
    print(
        f"   wall per episode: median {statistics.median(walls):.2f} s "
        f"(min {min(walls):.2f}, max {max(walls):.2f}); target <= 2 s"
    )
    print(
        f"   simulated time  : median {statistics.median(sims):.1f} s; task success {ok}/{len(setups)}"
    )
    print(f"   real-time factor: {statistics.median(sims) / statistics.median(walls):.0f}x")
    inside = sum(adapter_time.values())
    print(
        f"   inside the robot adapters (the simulator's cost): {inside:.2f} s of {sum(walls):.2f} s"
        f" ({100.0 * inside / sum(walls):.0f} %), per episode {inside / len(setups):.2f} s:"
    )
    for key, value in sorted(adapter_time.items(), key=lambda kv: -kv[1])[:6]:
        print(f"     {key:<40} {value / len(setups):6.3f} s per episode")
    if prof is not None:
        stats = pstats.Stats(prof)
        total = t_prof
        print(f"   profile ({total:.1f} s profiled, main thread only; cumulative time and share;")
        print("   parts overlap: observe() includes the depth render, detection and lidar lines;")
        print("   the agent calls adapters from guard threads, which cProfile does not see):")
        for label, (suffix, func) in PARTS.items():
            t = _cumulative(stats, suffix, func)
            print(f"     {label:<40} {t:7.2f} s  {100.0 * t / total:5.1f} %")


def bench_raycast_vs_trimesh(repeats: int = 3) -> None:
    """One depth frame of the same rays: the analytic caster against trimesh's ray engine."""
    import trimesh

    from anchor.geometry import Pose2
    from anchor.sim import HouseholdSim

    sc = load_scenario("home_office")
    sim = HouseholdSim(sc, seed=0, start=Pose2(4.1, 1.9, -np.pi / 2))
    T = sim.camera_world()
    intr, stride = sim.intrinsics, sim.settings.depth_coarse_stride
    rows = np.arange(stride // 2, intr.height, stride)
    cols = np.arange(stride // 2, intr.width, stride)
    rays = sim._rays_cam[(rows[:, None] * intr.width + cols[None, :]).ravel()]
    dirs = rays / np.linalg.norm(rays, axis=1, keepdims=True)
    dirs_w = dirs @ T.rotation.T
    origin = T.translation

    def analytic() -> np.ndarray:
        return sim.world.shapes.cast(origin, dirs_w, 5.0).distance_m

    meshes = []
    ps = sim.world.shapes._pack()
    _own, cen, yaw, half = ps["box"]
    for c, y, h in zip(cen, yaw, half, strict=True):
        m = trimesh.creation.box(extents=2 * h)
        Tm = np.eye(4)
        Tm[:3, :3] = trimesh.transformations.rotation_matrix(y, [0, 0, 1])[:3, :3]
        Tm[:3, 3] = c
        m.apply_transform(Tm)
        meshes.append(m)
    _own, cen, rad, hh, _cap = ps["cyl"]
    for c, r, h in zip(cen, rad, hh, strict=True):
        m = trimesh.creation.cylinder(radius=r, height=2 * h, sections=24)
        m.apply_translation(c)
        meshes.append(m)
    _own, cen, rad = ps["sph"]
    for c, r in zip(cen, rad, strict=True):
        m = trimesh.creation.icosphere(subdivisions=2, radius=r)
        m.apply_translation(c)
        meshes.append(m)
    scene = trimesh.util.concatenate(meshes)
    engine = trimesh.ray.ray_triangle.RayMeshIntersector(scene)
    origins = np.broadcast_to(origin, dirs_w.shape).copy()

    def peer() -> np.ndarray:
        loc, idx_ray, _ = engine.intersects_location(origins, dirs_w, multiple_hits=False)
        d = np.full(dirs_w.shape[0], np.inf)
        d[idx_ray] = np.linalg.norm(loc - origins[idx_ray], axis=1)
        return d

    def med(f: Callable[[], np.ndarray]) -> tuple[float, np.ndarray]:
        ts, out = [], None
        for _ in range(repeats):
            t0 = time.perf_counter()
            out = f()
            ts.append(time.perf_counter() - t0)
        assert out is not None
        return statistics.median(ts), out

    t_a, d_a = med(analytic)
    t_p, d_p = med(peer)
    both = np.isfinite(d_a) & np.isfinite(d_p) & (d_a < 5.0) & (d_p < 5.0)
    agree = float(np.mean(np.abs(d_a[both] - d_p[both]) < 0.01)) if np.any(both) else float("nan")
    print(
        f"\n== ray casting, {dirs_w.shape[0]} rays, {len(sim.world.shapes)} primitives "
        f"({scene.faces.shape[0]} triangles for the peer)"
    )
    print(f"   analytic primitives (anchor.sim.raycast): median {1000 * t_a:.1f} ms")
    print(f"   trimesh RayMeshIntersector (peer)      : median {1000 * t_p:.1f} ms")
    print(f"   ratio peer / ours: {t_p / t_a:.1f}x; hits agreeing within 1 cm: {100 * agree:.1f} %")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=6, help="seeds per scenario")
    parser.add_argument("--driver", choices=("scripted", "agent", "both"), default="both")
    parser.add_argument("--profile", action="store_true", help="cProfile breakdown")
    args = parser.parse_args()
    setups = [
        episode(load_scenario(name), 2, seed)
        for name in ("home_office", "lab")
        for seed in range(args.seeds)
    ]
    bench_raycast_vs_trimesh()
    if args.driver in ("scripted", "both"):
        bench_driver("scripted (anchor.sim.oracle)", run_scripted, setups, args.profile)
    if args.driver in ("agent", "both"):
        bench_driver("AnchorAgent (Fast Downward)", run_agent, setups, args.profile)


if __name__ == "__main__":
    main()
