"""Household simulator speed: one Level-2 episode on one core, with a profile of where time goes.

    python benchmarks/bench_sim.py [--seeds 4] [--driver scripted|agent|both] [--profile]

Reports, per driver, the median (and min/max) wall time of a Level-2 episode over seeds in both
built-in scenarios (target: <= 2 s), measured in a warm process (after one warm-up episode), the
simulated time, and, with ``--profile``, a cProfile breakdown per episode of the simulator's parts
(depth ray casting, lidar, detection, stepping, collisions, grasp proposals) and the agent's
(world-model updates, predicates, planning, IK checks, base-pose refinement). The simulator's
adapters are marked inline (:func:`anchor.primitives.guard.mark_inline`), so every call runs in
the main thread and the profile sees all of it.

Start-up is reported separately, in a fresh interpreter: ``import anchor.agent, anchor.sim`` and
the first episode (URDF parsing, model caches). It is paid once per process, not per episode
(``anchor demo`` pays it once; the evaluation runner once per worker), so it is not part of the
per-episode figure.

Peers measured in the same run: the scripted oracle driver (ground-truth goals, the same robot
I/O) for the episode, and trimesh's ray-triangle engine on the same scene as meshes for one depth
frame of the same rays.

Drivers: ``scripted`` is :func:`anchor.sim.oracle.run_scripted_episode`; ``agent`` is
:class:`anchor.agent.AnchorAgent` with the default Fast Downward planner.
"""

from __future__ import annotations

import time

_T_START = time.perf_counter()

import os  # noqa: E402

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import math  # noqa: E402
import pstats  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
from collections.abc import Callable  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from anchor.interfaces import Robot  # noqa: E402
from anchor.sim import HouseholdSim, load_scenario  # noqa: E402
from anchor.sim.levels import EpisodeSetup, episode  # noqa: E402

SIM_PARTS: dict[str, tuple[str, str]] = {
    "perception adapter observe() total": ("go2_arx/adapters.py", "observe"),
    "  depth render (ray cast)": ("sim/sensors.py", "render_depth"),
    "  lidar sweep (ray cast)": ("sim/core.py", "lidar_scan"),
    "  detection + segmentation": ("sim/sensors.py", "simulate_detections"),
    "sim stepping total (base, arm, held object)": ("sim/core.py", "advance"),
    "  base vs scene collision (fcl)": ("sim/world.py", "base_in_collision"),
    "  arm vs scene collision (coal)": ("sim/core.py", "_arm_contact"),
    "arm adapter IK (ArxArmController.move_to)": ("go2_arx/adapters.py", "move_to"),
    "grasp proposer": ("sim/grasping.py", "propose"),
}
"""Simulator functions timed by the profile: label -> (file suffix, function name)."""

AGENT_PARTS: dict[str, tuple[str, str]] = {
    "world model perceive() total (incl. observe)": ("primitives/context.py", "perceive"),
    "  occupancy grid updates": ("world/occupancy.py", "update"),
    "  3-D voxel map": ("primitives/context.py", "_update_voxels"),
    "  scene-graph beliefs": ("primitives/context.py", "_update_beliefs"),
    "  object tracker": ("world/tracking.py", "update"),
    "predicates G(A_t)": ("predicates/evaluator.py", "evaluate"),
    "task planning (Fast Downward + validation)": ("planning/planner.py", "plan"),
    "IK feasibility checks (agent, memoised/batched)": ("anchor/agent.py", "solution"),
    "base-pose refinement (PSO)": ("alignment/refine.py", "refine"),
    "grid shortest paths": ("world/occupancy.py", "shortest_path"),
}
"""Agent functions timed by the profile (indented lines are part of the line above)."""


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
) -> float:
    """Time ``fn`` on every setup in a warm process; returns the median wall time [s]."""
    fn(setups[0])  # warm-up: URDF, caches
    ADAPTER_TIME.clear()
    walls, cpus, sims, ok = [], [], [], 0
    for s in setups:
        t0, c0 = time.perf_counter(), time.process_time()
        success, sim_t = fn(s)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        sims.append(sim_t)
        ok += int(success)
    adapter_time = dict(ADAPTER_TIME)
    n = len(setups)
    median = statistics.median(walls)
    print(f"\n== driver: {name} ({n} Level-2 episodes, both scenarios, warm process)")
    print(
        f"   wall per episode: median {median:.2f} s (min {min(walls):.2f}, max {max(walls):.2f});"
        " target <= 2 s"
    )
    print("   per episode     : " + " ".join(f"{w:.2f}" for w in walls))
    print(
        f"   CPU per episode : median {statistics.median(cpus):.2f} s (this process; the better "
        "guide on a shared machine)"
    )
    print(f"   simulated time  : median {statistics.median(sims):.1f} s; task success {ok}/{n}")
    print(f"   real-time factor: {statistics.median(sims) / median:.0f}x")
    inside = sum(adapter_time.values())
    print(
        f"   inside the robot adapters (the simulator's cost): {inside / n:.2f} s per episode "
        f"({100.0 * inside / sum(walls):.0f} %):"
    )
    for key, value in sorted(adapter_time.items(), key=lambda kv: -kv[1])[:6]:
        print(f"     {key:<44} {value / n:6.3f} s per episode")
    if profile:  # a second, profiled pass (cProfile slows the run down)
        prof = cProfile.Profile()
        t_prof = time.perf_counter()
        prof.enable()
        for s in setups:
            fn(s)
        prof.disable()
        t_prof = time.perf_counter() - t_prof
        stats = pstats.Stats(prof)
        print(
            f"   profile: {t_prof / n:.2f} s per profiled episode (cProfile overhead included); "
            "cumulative seconds per episode and share:"
        )
        for title, parts in (("simulator", SIM_PARTS), ("agent", AGENT_PARTS)):
            print(f"   -- {title}")
            for label, (suffix, func) in parts.items():
                t = _cumulative(stats, suffix, func)
                if t > 0.0:
                    print(f"     {label:<46} {t / n:6.3f} s  {100.0 * t / t_prof:5.1f} %")
        print("   -- top functions by own time (per episode)")
        rows = sorted(stats.stats.items(), key=lambda kv: -kv[1][2])[:12]  # type: ignore[attr-defined]
        for (filename, line, fname), (_cc, _nc, tt, _ct, _callers) in rows:
            where = "/".join(filename.split("/")[-2:])
            print(f"     {tt / n:6.3f} s  {where}:{line}({fname})")
    return median


def cold_start(driver: str) -> None:
    """Import time and the first episode in a fresh interpreter (paid once per process)."""
    cmd = [sys.executable, os.path.abspath(__file__), "--cold-child", driver]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, env=os.environ)
    imp, first, again = (float(x) for x in out.stdout.split()[-3:])
    print(
        f"\n== cold start ({driver}, home_office seed 0, fresh interpreter): imports "
        f"{imp:.2f} s; first episode {first:.2f} s, the same episode again {again:.2f} s "
        f"(first-episode overhead {first - again:+.2f} s)"
    )


def _cold_child(driver: str) -> None:
    import anchor.agent
    import anchor.sim.command  # noqa: F401

    imported = time.perf_counter() - _T_START
    run = run_agent if driver == "agent" else run_scripted
    setup = episode(load_scenario("home_office"), 2, 0)
    t0 = time.perf_counter()
    run(setup)
    t1 = time.perf_counter()
    run(setup)
    print(imported, t1 - t0, time.perf_counter() - t1)


def primitives_as_mesh(sim: HouseholdSim) -> Any:
    """The kinematic scene's ray-cast primitives as one trimesh mesh (the triangle peers' input)."""
    import trimesh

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
    return trimesh.util.concatenate(meshes)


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

    # every repeat casts from another origin (1 cm apart), so no repeat re-uses the last one's
    # work in any caster
    def analytic(k: int) -> np.ndarray:
        return sim.world.shapes.cast(
            origin + np.array([0.01 * k, 0.0, 0.0]), dirs_w, 5.0
        ).distance_m

    scene = primitives_as_mesh(sim)
    engines = {
        "trimesh RayMeshIntersector (peer)": trimesh.ray.ray_triangle.RayMeshIntersector(scene)
    }
    if trimesh.ray.has_embree:
        engines["trimesh + Embree (peer)"] = trimesh.ray.ray_pyembree.RayMeshIntersector(scene)

    def peer(engine: Any, k: int) -> np.ndarray:
        origins = np.broadcast_to(origin + np.array([0.01 * k, 0.0, 0.0]), dirs_w.shape).copy()
        loc, idx_ray, _ = engine.intersects_location(origins, dirs_w, multiple_hits=False)
        d = np.full(dirs_w.shape[0], np.inf)
        d[idx_ray] = np.linalg.norm(loc - origins[idx_ray], axis=1)
        return d

    def med(f: Callable[[int], np.ndarray]) -> tuple[float, np.ndarray]:
        ts, out = [], None
        for k in range(repeats):
            t0 = time.perf_counter()
            out = f(k)
            ts.append(time.perf_counter() - t0)
        assert out is not None
        return statistics.median(ts), out

    t_a, d_a = med(analytic)
    print(
        f"\n== ray casting, {dirs_w.shape[0]} rays, {len(sim.world.shapes)} primitives "
        f"({scene.faces.shape[0]} triangles for the peers)"
    )
    print(f"   analytic primitives (anchor.sim.raycast): median {1000 * t_a:.1f} ms")
    for name, engine in engines.items():
        t_p, d_p = med(lambda k, engine=engine: peer(engine, k))
        both = np.isfinite(d_a) & np.isfinite(d_p) & (d_a < 5.0) & (d_p < 5.0)
        agree = float(np.mean(np.abs(d_a[both] - d_p[both]) < 0.01)) if np.any(both) else math.nan
        print(f"   {name:<39}: median {1000 * t_p:.1f} ms")
        print(
            f"   ratio peer / ours: {t_p / t_a:.1f}x; hits agreeing within 1 cm: {100 * agree:.1f} %"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=4, help="seeds per scenario")
    parser.add_argument("--driver", choices=("scripted", "agent", "both"), default="both")
    parser.add_argument("--profile", action="store_true", help="cProfile breakdown")
    parser.add_argument("--no-cold-start", action="store_true", help="skip the start-up run")
    parser.add_argument("--cold-child", choices=("scripted", "agent"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.cold_child:
        _cold_child(args.cold_child)
        return
    setups = [
        episode(load_scenario(name), 2, seed)
        for name in ("home_office", "lab")
        for seed in range(args.seeds)
    ]
    bench_raycast_vs_trimesh()
    drivers = ("scripted", "agent") if args.driver == "both" else (args.driver,)
    medians: dict[str, float] = {}
    for d in drivers:
        if not args.no_cold_start:
            cold_start(d)
        if d == "scripted":
            medians[d] = bench_driver(
                "scripted (anchor.sim.oracle)", run_scripted, setups, args.profile
            )
        else:
            medians[d] = bench_driver(
                "AnchorAgent (Fast Downward)", run_agent, setups, args.profile
            )
    if len(medians) == 2:
        print(
            f"\n== AnchorAgent / scripted oracle median episode wall: "
            f"{medians['agent'] / medians['scripted']:.1f}x"
        )


if __name__ == "__main__":
    main()
