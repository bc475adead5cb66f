"""Top-down picture of a simulated episode (a matplotlib ``Figure``, no pyplot; no display needed).

Draws the floor plan (rooms, walls, furniture), every item and container (the target and the
container highlighted, at their final poses, with the target's start marked), the base path from
the simulator's log, the refined base poses and drop/grasp points from the agent's trace, the
reachability shell's footprint (its section at the target's height) at the pose the grasp was
executed from, where recoveries happened (L1/L2) and the simulator's events (disturbances,
slips, collisions).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from anchor.geometry import FloatArray, Pose2
from anchor.reachability.shell import DualEllipsoidShell, Ellipsoid
from anchor.sim.core import HouseholdSim
from anchor.sim.levels import EpisodeSetup

__all__ = ["ellipse_section", "plot_episode"]


def ellipse_section(ellipsoid: Ellipsoid, z: float, n: int = 72) -> FloatArray | None:
    """The boundary ``(n, 2)`` of the ellipsoid's section by the plane ``z`` (its own frame).

    Returns ``None`` when the plane misses the ellipsoid.
    """
    E = ellipsoid.matrix
    c = ellipsoid.center
    dz = float(z - c[2])
    Exy = E[:2, :2]
    exz = E[:2, 2]
    inv = np.linalg.inv(Exy)
    offset = -inv @ exz * dz
    rhs = 1.0 - E[2, 2] * dz * dz + dz * dz * float(exz @ inv @ exz)
    if rhs <= 0.0:
        return None
    vals, vecs = np.linalg.eigh(Exy / rhs)
    t = np.linspace(0.0, 2.0 * math.pi, n)
    circle = np.stack([np.cos(t) / math.sqrt(vals[0]), np.sin(t) / math.sqrt(vals[1])], axis=1)
    return np.asarray(circle @ vecs.T + c[:2] + offset, dtype=np.float64)


def _rect(ax: Any, center: FloatArray, size: FloatArray, yaw: float, **kw: Any) -> None:
    from matplotlib.patches import Polygon

    hx, hy = 0.5 * size[0], 0.5 * size[1]
    corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    c, s = math.cos(yaw), math.sin(yaw)
    pts = corners @ np.array([[c, s], [-s, c]]) + center
    ax.add_patch(Polygon(pts, closed=True, **kw))


def _pose_arrow(ax: Any, pose: Any, color: str, label: str | None = None) -> None:
    x, y, th = (float(v) for v in pose[:3])
    ax.arrow(x, y, 0.25 * math.cos(th), 0.25 * math.sin(th), head_width=0.08, color=color, zorder=6)
    ax.plot([x], [y], "o", color=color, ms=5, zorder=6, label=label)


def _geometry(record: Any) -> Mapping[str, Any]:
    geo = getattr(record, "geometry", None)
    return geo if isinstance(geo, Mapping) else {}


def plot_episode(
    sim: HouseholdSim,
    setup: EpisodeSetup,
    trace: Sequence[Any] = (),
    path: str | Path = "episode.png",
    *,
    title: str = "",
    shell: DualEllipsoidShell | None = None,
) -> Path:
    """Render the episode to a PNG at ``path``; returns the path.

    Args:
        sim: The simulator after the episode (final poses, ``step_log``).
        setup: The episode setup (target, container, start).
        trace: The agent's :class:`~anchor.trace.TraceRecord` sequence (may be empty).
        path: Output file.
        title: Figure title.
        shell: The reachability shell (default: the robot model's shipped shell, if any).
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    sc = sim.scenario
    b = sc.bounds
    ext = b.hi - b.lo
    # a plain Figure (Agg canvas on savefig): no pyplot state, the backend of a notebook untouched
    fig = Figure(figsize=(10.0, max(4.0, 10.0 * ext[1] / max(ext[0], 1e-9)) + 0.8))
    ax = fig.add_subplot()
    for room in sc.rooms:
        _rect(ax, room.box.center, room.box.hi - room.box.lo, 0.0, fc="#f7f7f2", ec="none")
        ax.text(room.box.lo[0] + 0.1, room.box.hi[1] - 0.25, room.id, fontsize=9, color="#777")
    for w in sc.walls:
        ax.plot([w.start[0], w.end[0]], [w.start[1], w.end[1]], color="#333", lw=3)
    for f in sc.furniture:
        _rect(ax, f.center, f.size, f.yaw, fc="#d9c7a7", ec="#8a7350", lw=1)
        ax.text(
            float(f.center[0]),
            float(f.center[1]),
            f.id,
            fontsize=7,
            ha="center",
            va="center",
            color="#5a4a30",
        )
    state = sim.state()
    for oid, obj in sim.world.objects.items():
        pos = state.object_positions[oid]
        is_target = oid == setup.target_id
        is_cont = oid == setup.container_id
        color = "#e8730c" if is_target else ("#2a7ab8" if is_cont else "#999")
        if obj.spec.spec.shape in ("box", "open_box"):
            _rect(ax, pos[:2], obj.spec.size, obj.yaw, fc="none", ec=color, lw=2 if is_cont else 1)
        else:
            ax.add_patch(
                Circle(
                    (float(pos[0]), float(pos[1])),
                    0.5 * float(obj.spec.size[0]),
                    fc=color if is_target else "none",
                    ec=color,
                    lw=2 if is_cont else 1,
                    zorder=5,
                )
            )
        if is_target or is_cont:
            ax.annotate(
                oid,
                (float(pos[0]), float(pos[1])),
                xytext=(6, 6),
                textcoords="offset points",
                fontsize=8,
                color=color,
            )
    start_obj = sc.item(setup.target_id).position
    ax.plot([start_obj[0]], [start_obj[1]], "x", color="#e8730c", ms=8, label="target at start")
    log = sim.step_log
    xs = [r.x for r in log]
    ys = [r.y for r in log]
    ax.plot(xs, ys, "-", color="#2f9e44", lw=1.5, label="base path")
    _pose_arrow(ax, setup.start.as_array(), "#2f9e44", "start")
    events = [r for r in log if r.event in ("disturbance", "slip", "knocked", "collision")]
    for r in events:
        ax.plot([r.x], [r.y], "*", color="#c92a2a", ms=11, zorder=7)
        ax.annotate(
            r.event,
            (r.x, r.y),
            xytext=(5, -10),
            textcoords="offset points",
            fontsize=7,
            color="#c92a2a",
        )
    if shell is None and sim.model.shell_path is not None and Path(sim.model.shell_path).exists():
        try:
            shell = DualEllipsoidShell.from_json(sim.model.shell_path)
        except Exception:  # a broken shell file must not break the picture
            shell = None
    refined_labelled = False
    grasp_drawn = False
    for rec in trace:
        geo = _geometry(rec)
        refined = geo.get("refined_pose")
        if isinstance(refined, Sequence) and len(refined) >= 3:
            _pose_arrow(ax, refined, "#7048e8", None if refined_labelled else "refined base pose")
            refined_labelled = True
        action = str(getattr(rec, "action", ""))
        base = geo.get("base_pose")
        if "grasp" in action and isinstance(base, Sequence) and len(base) >= 3:
            gp = geo.get("grasp_position")
            target = geo.get("target_xyz")
            z = (
                float(gp[2])
                if isinstance(gp, Sequence)
                else (float(target[2]) if isinstance(target, Sequence) else float(start_obj[2]))
            )
            if shell is not None and not grasp_drawn:
                T_wa = sim.model.arm_base_in_world(Pose2(*[float(v) for v in base[:3]]))
                z_arm = float((T_wa.inverse().apply(np.array([base[0], base[1], z])))[2])
                for ell, style in ((shell.outer, "-"), (shell.inner, "--")):
                    if ell is None:
                        continue
                    sec = ellipse_section(ell, z_arm)
                    if sec is None:
                        continue
                    world = T_wa.apply(np.column_stack([sec, np.full(len(sec), z_arm)]))
                    ax.plot(
                        world[:, 0],
                        world[:, 1],
                        style,
                        color="#7048e8",
                        lw=1,
                        label="shell at grasp height" if style == "-" else None,
                    )
                grasp_drawn = True
            if isinstance(gp, Sequence):
                ax.plot(
                    [gp[0]],
                    [gp[1]],
                    "P",
                    color="#e8730c",
                    ms=9,
                    zorder=8,
                    label="grasp point" if grasp_drawn else None,
                )
        drop = geo.get("drop_position")
        if isinstance(drop, Sequence):
            ax.plot([drop[0]], [drop[1]], "v", color="#2a7ab8", ms=8, zorder=8, label="drop point")
        decision = getattr(rec, "decision", None)
        if decision is not None and isinstance(base, Sequence) and len(base) >= 2:
            layer = getattr(getattr(decision, "layer", None), "value", str(decision))
            ax.plot([base[0]], [base[1]], "D", color="#f08c00", ms=8, zorder=8)
            ax.annotate(
                str(layer),
                (float(base[0]), float(base[1])),
                xytext=(6, 4),
                textcoords="offset points",
                fontsize=8,
                color="#f08c00",
            )
    ax.set_xlim(b.lo[0] - 0.3, b.hi[0] + 0.3)
    ax.set_ylim(b.lo[1] - 0.3, b.hi[1] + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(
        title or f"{sc.name}: {setup.instruction} (level {setup.level}, seed {setup.seed})"
    )
    handles, labels = ax.get_legend_handles_labels()
    uniq = dict(zip(labels, handles, strict=False))
    ax.legend(uniq.values(), uniq.keys(), loc="upper right", fontsize=7, framealpha=0.8)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    return out
