"""A plain-Python reference of the built-in rules: one object, one pair at a time.

It implements exactly the semantics of :mod:`anchor.predicates.rules` (hysteresis included) with
per-object and per-pair loops and eager evidence. It is the oracle the tests compare
:class:`~anchor.predicates.PredicateEvaluator` against and the peer of
``benchmarks/bench_predicates.py``; use the evaluator in applications.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from anchor.predicates.grounding import Grounding, check_groundings
from anchor.predicates.rules import ShellLike
from anchor.predicates.state import ROBOT, Atom, Evidence
from anchor.predicates.thresholds import Thresholds
from anchor.world.anchors import Anchors, ObjectAnchor

__all__ = ["evaluate_reference"]

_PROBES = [(0.0, 0.0, 0.0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (-1, 0, 0), (0, -1, 0), (0, 0, -1)]


def _phi(o: ObjectAnchor, c: ObjectAnchor) -> float:
    olo, ohi = o.aabb.lo.tolist(), o.aabb.hi.tolist()
    clo, chi = c.aabb.lo.tolist(), c.aabb.hi.tolist()
    area = (ohi[0] - olo[0]) * (ohi[1] - olo[1])
    if area <= 0.0:
        inside = all(olo[k] >= clo[k] and ohi[k] <= chi[k] for k in (0, 1))
        return 1.0 if inside else 0.0
    w = max(0.0, min(ohi[0], chi[0]) - max(olo[0], clo[0]))
    h = max(0.0, min(ohi[1], chi[1]) - max(olo[1], clo[1]))
    return float(min(1.0, max(0.0, w * h / area)))


def evaluate_reference(
    anchors: Anchors,
    groundings: Sequence[Grounding],
    thresholds: Thresholds,
    shell: ShellLike | None,
    previous: frozenset[Atom] = frozenset(),
    previous_loaded: bool = False,
) -> tuple[frozenset[Atom], dict[Atom, Evidence], bool]:
    """The built-in rules, evaluated per object and per pair.

    Args:
        anchors: A_t.
        groundings: PDDL objects and their anchors.
        thresholds: Thresholds.
        shell: Reachability shell (arm-base frame) or ``None`` for the reach ball.
        previous: Atoms true in the previous cycle (hysteresis).
        previous_loaded: Whether the gripper reported a loaded grasp in the previous cycle.

    Returns:
        ``(true atoms, evidence by atom, loaded)``.
    """
    th = thresholds
    gs = check_groundings(groundings)
    robot = anchors.robot
    gr = robot.gripper
    thr_c = th.loaded_current_a - (th.current_band_a if previous_loaded else 0.0)
    thr_w = th.min_closed_width_m - (th.width_band_m if previous_loaded else 0.0)
    loaded = bool(gr.closed and gr.current_a >= thr_c and gr.width_m >= thr_w)
    T_ab_w = robot.arm_base_pose.inverse()
    roi_list = robot.wrist_roi_points.tolist()
    objs: dict[str, ObjectAnchor | None] = {
        g.name: None if g.anchor_id is None else anchors.objects.get(g.anchor_id) for g in gs
    }
    true: set[Atom] = set()
    evidence: dict[Atom, Evidence] = {}

    # holding: the present item with the most ROI points above its threshold
    best_name, best_count = None, -1
    counts: dict[str, int] = {}
    for g in gs:
        o = objs[g.name]
        if g.kind != "item" or o is None:
            continue
        lo = (o.aabb.lo - th.roi_match_margin_m).tolist()
        hi = (o.aabb.hi + th.roi_match_margin_m).tolist()
        n = 0
        for p in roi_list:
            if lo[0] <= p[0] <= hi[0] and lo[1] <= p[1] <= hi[1] and lo[2] <= p[2] <= hi[2]:
                n += 1
        counts[g.name] = n
        prev = Atom("holding", (ROBOT, g.name)) in previous
        need = th.min_roi_points - (th.roi_points_band if prev else 0)
        if n >= need and n > best_count:
            best_name, best_count = g.name, n
    held = best_name if loaded else None

    for g in gs:
        o = objs[g.name]
        a_found = Atom("found", (g.name,))
        a_near = Atom("near", (ROBOT, g.name))
        a_aligned = Atom("aligned", (ROBOT, g.name))
        if o is None:
            for a in (a_found, a_near, a_aligned):
                evidence[a] = Evidence(a, False, note="not found")
            if g.kind == "item":
                a = Atom("holding", (ROBOT, g.name))
                evidence[a] = Evidence(a, False, note="not found")
            continue
        found = bool(o.stable)
        evidence[a_found] = Evidence(a_found, found, {"stability": o.stability})
        c = o.centroid.tolist()
        d = math.hypot(c[0] - robot.base_pose.x, c[1] - robot.base_pose.y)
        thr = th.eps_near_m + (th.near_band_m if a_near in previous else 0.0)
        is_held = held == g.name
        near = d <= thr or is_held
        evidence[a_near] = Evidence(a_near, near, {"distance_m": d}, {"eps_near_m": thr})
        segmented = o.stable and o.points_world.shape[0] >= th.stability_min_points
        p = T_ab_w.apply(o.centroid).tolist()
        probes = [
            [
                p[0] + th.shell_margin_m * u[0],
                p[1] + th.shell_margin_m * u[1],
                p[2] + th.shell_margin_m * u[2],
            ]
            for u in _PROBES
        ]
        if shell is None:
            ok = [q[0] ** 2 + q[1] ** 2 + q[2] ** 2 <= th.max_reach_m**2 for q in probes]
        else:
            ok = [bool(v) for v in shell.contains(np.array(probes))]
        in_shell = ok[0] if a_aligned in previous else all(ok)
        aligned = near and segmented and in_shell and not is_held
        evidence[a_aligned] = Evidence(a_aligned, aligned, {"distance_m": d})
        if g.kind == "item":
            a_hold = Atom("holding", (ROBOT, g.name))
            evidence[a_hold] = Evidence(a_hold, is_held, {"roi_points": counts[g.name]})
            if is_held:
                true.add(a_hold)
        for a, v in ((a_found, found), (a_near, near), (a_aligned, aligned)):
            if v:
                true.add(a)

    a_empty = Atom("handempty", (ROBOT,))
    evidence[a_empty] = Evidence(a_empty, not loaded, {"current_a": gr.current_a})
    if not loaded:
        true.add(a_empty)

    for gi in gs:
        if gi.kind != "item":
            continue
        for gc in gs:
            if gc.kind != "container":
                continue
            a_in = Atom("in", (gi.name, gc.name))
            o, c_obj = objs[gi.name], objs[gc.name]
            if o is None or c_obj is None:
                evidence[a_in] = Evidence(a_in, False, note="not found")
                continue
            phi = _phi(o, c_obj)
            thr = th.eps_in - (th.in_band if a_in in previous else 0.0)
            vertical = True
            if th.in_vertical_check:
                tol = th.in_vertical_tolerance_m
                bottom = float(o.aabb.lo[2])
                vertical = float(c_obj.aabb.lo[2]) - tol <= bottom <= float(c_obj.aabb.hi[2]) + tol
            holds = phi >= thr and vertical and held != gi.name
            evidence[a_in] = Evidence(a_in, holds, {"phi_xy": phi}, {"eps_in": thr})
            if holds:
                true.add(a_in)
    return frozenset(true), evidence, loaded
