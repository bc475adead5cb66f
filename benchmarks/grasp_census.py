"""MuJoCo backend: where ANCHOR's grasps close on the item, and what became of each held item.

    OPENBLAS_NUM_THREADS=1 python benchmarks/grasp_census.py --base-seed 0 --trials 20 --out census.jsonl
    python benchmarks/grasp_census.py --summary census.jsonl [more.jsonl ...]

Runs ANCHOR episodes of the paper's protocol (base seed 0 is the dev set; never the test set)
with two read-only hooks: when the grasp primitive executes a grasp, the true centre of the
nearest item in the planned TCP frame and the TCP the arm will reach from the true base; when
the simulator logs a hold, the item's centre in the TCP frame, the closed width, and how far the
item moved during the approach; then when it slipped or was released. One JSON line per
episode. The summary prints, per file, ground-truth success, contacts, holds and slips, the
item's offset ahead of the pads' middle (planned and at the close), the lateral error (the
item's centre off the closing midpoint, across the fingers) and how far the approach pushed it.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
from multiprocessing import Pool  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

PAD_MIDDLE_MM = 22.7
"""The pads' middle behind the TCP along the approach [mm] (``PAD_CENTRE_BEHIND_TCP_M``)."""


def _mm(v: Any) -> list[float]:
    return [round(float(x) * 1000.0, 1) for x in v]


def run_episode(job: tuple[int, int, int]) -> dict[str, Any]:
    """One ANCHOR episode on MuJoCo with the census hooks (see the module docstring)."""
    import anchor.primitives.grasp as grasp_module
    from anchor.config import load_config
    from anchor.evaluation import methods
    from anchor.evaluation.protocol import Method, protocol_settings, trial_specs
    from anchor.sim.mujoco.sim import MujocoSim
    from anchor.sim.settings import SimSettings

    level, index, base = job
    spec = next(
        s for s in trial_specs([Method.ANCHOR], [level], index + 1, base) if s.index == index
    )
    holds: list[dict[str, Any]] = []
    planned: list[dict[str, Any]] = []
    sims: list[MujocoSim] = []
    log, init, execute = MujocoSim._log, MujocoSim.__init__, grasp_module.execute_grasp

    def hooked_init(self: MujocoSim, *a: Any, **kw: Any) -> None:
        init(self, *a, **kw)
        sims.append(self)

    def hooked_execute(world: Any, name: str, T_grasp: Any, T_pre: Any, *a: Any, **kw: Any) -> Any:
        sim = sims[-1]
        T_planned = world.arm_base() @ T_grasp
        T_reached = sim.model.arm_base_in_world(sim.true_base_pose) @ T_grasp
        item = min(
            sim.world.objects.values(),
            key=lambda o: float(np.linalg.norm(o.center - T_planned.translation)),
        )
        centre = item.center.copy()
        planned.append(
            {
                "plan": _mm(T_planned.inverse().apply(centre)),
                "reach": _mm(T_reached.inverse().apply(centre)),
                "centre": centre,
            }
        )
        return execute(world, name, T_grasp, T_pre, *a, **kw)

    def hooked_log(self: MujocoSim, event: str = "", detail: str = "") -> None:
        if event == "grasp" and detail.endswith("held"):
            oid = detail.split(":")[0]
            c = self.world.object(oid).center
            row: dict[str, Any] = {
                "t": self.time_s,
                "obj": oid,
                "close": _mm(self.tcp_world().inverse().apply(c)),
                "width_mm": round(self.gripper_width_m * 1000.0, 1),
            }
            if planned:
                row.update(planned[-1])
                row["pushed_mm"] = round(float(np.linalg.norm(c - row.pop("centre"))) * 1000, 1)
            holds.append(row)
        elif event in ("slipped", "released") and holds and event not in holds[-1]:
            holds[-1][event] = round(self.time_s - holds[-1]["t"], 1)
        log(self, event, detail)

    MujocoSim.__init__ = hooked_init  # type: ignore[method-assign]
    MujocoSim._log = hooked_log  # type: ignore[method-assign]
    grasp_module.execute_grasp = hooked_execute
    settings = load_config(SimSettings, dict(protocol_settings()))
    _result, truth = methods.run_method(Method.ANCHOR, spec, settings, "mujoco")
    return {
        "level": level,
        "index": index,
        "base": base,
        "category": spec.category,
        "success": bool(truth["in_container"]),
        "contacts": len(truth["contacts"]),
        "holds": holds,
    }


def summary(path: str) -> str:
    with open(path, encoding="utf-8") as f:
        rows = [json.loads(line) for line in f]
    holds = [h for r in rows for h in r["holds"]]
    timed = [h for h in holds if "plan" in h]
    ahead_plan = [h["plan"][0] + PAD_MIDDLE_MM for h in timed]
    ahead_close = [h["close"][0] + PAD_MIDDLE_MM for h in holds]
    lateral = np.abs([h["reach"][1] for h in timed if "reach" in h])
    pushed = [h["pushed_mm"] for h in timed]
    if lateral.size == 0:
        lateral = np.full(1, np.nan)
    return (
        f"{path}: {len(rows)} episodes, {sum(r['success'] for r in rows)} successes, "
        f"{sum(r['contacts'] for r in rows)} contacts; {len(holds)} holds, "
        f"{sum('slipped' in h for h in holds)} slipped. Item centre ahead of the pads' middle "
        f"[mm], median: planned {np.median(ahead_plan):.1f}, at the close "
        f"{np.median(ahead_close):.1f}. Lateral error [mm]: median {np.median(lateral):.1f}, "
        f"90th percentile {np.percentile(lateral, 90):.1f}, over 7.5 mm (an orange's clearance "
        f"in the open stroke) {int((lateral > 7.5).sum())} of {lateral.size}. Pushed by the "
        f"approach [mm]: median {np.median(pushed):.1f}, over 10 mm "
        f"{sum(p > 10 for p in pushed)}."
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base-seed", type=int, default=0, help="0: the dev seed set")
    parser.add_argument("--trials", type=int, default=20, help="episodes per level")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="grasp_census.jsonl")
    parser.add_argument("--summary", nargs="+", help="summarise these files instead")
    args = parser.parse_args()
    if args.summary:
        for path in args.summary:
            print(summary(path))
        return
    jobs = [(level, i, args.base_seed) for level in (1, 2, 3) for i in range(args.trials)]
    with Pool(args.workers) as pool, open(args.out, "w", encoding="utf-8") as f:
        for row in pool.imap_unordered(run_episode, jobs):
            f.write(json.dumps(row) + "\n")
            f.flush()
    print(summary(args.out))


if __name__ == "__main__":
    main()
