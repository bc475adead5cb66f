"""The predicate evaluator S_t = G(A_t) (paper Eq. 1).

:class:`PredicateEvaluator` evaluates the fixed vocabulary (``found``, ``near``, ``aligned``,
``holding``, ``handempty``, ``in``; rules in :mod:`anchor.predicates.rules`) for a list of
groundings, vectorised over objects and (item, container) pairs, plus any registered user
:class:`~anchor.predicates.rules.Rule`. The result is a
:class:`~anchor.predicates.state.SymbolicState` with :class:`~anchor.predicates.state.Evidence` for
every evaluated atom, true or false; the evidence objects are built on first access, so an
evaluation over many objects stays cheap when only a few atoms are inspected.

The evaluator's only state is the previous cycle's true atoms and gripper verdict, used for
hysteresis (keyed by PDDL names). :meth:`PredicateEvaluator.reset` clears it; a call that raises
leaves it unchanged.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from anchor.errors import AnchorAdapterError, AnchorError, AnchorTypeError, AnchorValueError
from anchor.predicates.grounding import Grounding, check_groundings
from anchor.predicates.rules import (
    Rule,
    RuleContext,
    ShellLike,
    Verdict,
    aligned_rule,
    holding_rule,
    in_rule,
    loaded_grasp,
    near_rule,
    phi_xy,
    roi_counts,
    shell_rule,
)
from anchor.predicates.state import ROBOT, Atom, Evidence, EvidenceView, SymbolicState
from anchor.predicates.thresholds import Thresholds
from anchor.world.anchors import Anchors

__all__ = ["BUILTIN_PREDICATES", "PredicateEvaluator"]

BUILTIN_PREDICATES = ("found", "near", "aligned", "holding", "handempty", "in")
"""The fixed vocabulary evaluated by the built-in rules."""

BoolArray = NDArray[np.bool_]
FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class _Memory:
    atoms: frozenset[Atom]
    loaded: bool


@dataclass(frozen=True, slots=True, eq=False)
class _Cycle:
    """Everything computed in one evaluation, indexed by grounding position (G) or pair."""

    th: Thresholds
    names: tuple[str, ...]
    anchor_ids: tuple[str | None, ...]
    present: BoolArray
    missing_note: tuple[str, ...]
    items: NDArray[np.int64]
    containers: NDArray[np.int64]
    index: dict[str, int]
    item_pos: dict[str, int]
    container_pos: dict[str, int]
    stable: BoolArray
    stability: FloatArray
    n_points: FloatArray
    distance: FloatArray
    near_thr: FloatArray
    near: BoolArray
    segmented: BoolArray
    in_shell: BoolArray
    probes: FloatArray
    centroid_ab: FloatArray
    aligned: BoolArray
    found: BoolArray
    held: BoolArray
    roi: FloatArray
    roi_thr: FloatArray
    loaded: bool
    current_a: float
    width_m: float
    closed: bool
    thr_current: float
    thr_width: float
    phi: FloatArray
    vertical: BoolArray
    in_thr: FloatArray
    in_holds: BoolArray
    bottom_z: FloatArray
    lo_z: FloatArray
    hi_z: FloatArray


class _LazyEvidence(EvidenceView):
    """Evidence for every evaluated atom, built on first access."""

    def __init__(
        self,
        cycle: _Cycle,
        user: dict[Atom, Evidence],
        cache: dict[tuple[str, tuple[str, ...]], Atom],
    ) -> None:
        self._c = cycle
        self._user = user
        self._cache = cache
        self._built: dict[Atom, Evidence] = {}

    def __getstate__(self) -> dict[str, Any]:
        # the evaluator's atom cache is shared and may be large: do not pickle it
        state = dict(self.__dict__)
        state["_cache"] = {}
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)

    def _atom(self, predicate: str, args: tuple[str, ...]) -> Atom:
        a = self._cache.get((predicate, args))
        return a if a is not None else Atom(predicate, args)

    def __len__(self) -> int:
        c = self._c
        return (
            3 * len(c.names) + len(c.items) + 1 + len(c.items) * len(c.containers) + len(self._user)
        )

    def __iter__(self) -> Iterator[Atom]:
        c, atom = self._c, self._atom
        for name in c.names:
            yield atom("found", (name,))
            yield atom("near", (ROBOT, name))
            yield atom("aligned", (ROBOT, name))
        for i in c.items:
            yield atom("holding", (ROBOT, c.names[i]))
        yield atom("handempty", (ROBOT,))
        for i in c.items:
            for j in c.containers:
                yield atom("in", (c.names[i], c.names[j]))
        yield from self._user

    def __getitem__(self, key: Atom) -> Evidence:
        if key in self._built:
            return self._built[key]
        if key in self._user:
            return self._user[key]
        ev = self._build(key)
        if ev is None:
            raise KeyError(key)
        self._built[key] = ev
        return ev

    def __contains__(self, key: object) -> bool:
        if not isinstance(key, Atom):
            return False
        try:
            self[key]
        except KeyError:
            return False
        return True

    def _build(self, a: Atom) -> Evidence | None:
        c = self._c
        p, args = a.predicate, a.args
        if p == "handempty":
            return self._handempty(a) if args == (ROBOT,) else None
        if p == "found" and len(args) == 1 and args[0] in c.index:
            return self._found(a, c.index[args[0]])
        if p in ("near", "aligned", "holding") and len(args) == 2 and args[0] == ROBOT:
            g = c.index.get(args[1])
            if g is None or (p == "holding" and args[1] not in c.item_pos):
                return None
            return {"near": self._near, "aligned": self._aligned, "holding": self._holding}[p](a, g)
        if p == "in" and len(args) == 2 and args[0] in c.item_pos and args[1] in c.container_pos:
            return self._in(a, c.item_pos[args[0]], c.container_pos[args[1]])
        return None

    def _absent(self, a: Atom, g: int) -> Evidence | None:
        c = self._c
        if c.present[g]:
            return None
        return Evidence(a, False, note=c.missing_note[g])

    def _ids(self, g: int, robot: bool = True) -> tuple[str, ...]:
        aid = self._c.anchor_ids[g]
        ids = (aid,) if aid is not None else ()
        return ((ROBOT,) if robot else ()) + ids

    def _found(self, a: Atom, g: int) -> Evidence:
        c = self._c
        absent = self._absent(a, g)
        if absent is not None:
            return absent
        need = c.th.stability_k / c.th.stability_m
        holds = bool(c.found[g])
        return Evidence(
            a,
            holds,
            {"stability": float(c.stability[g]), "n_points": float(c.n_points[g])},
            {"stability_k": float(c.th.stability_k), "stability_m": float(c.th.stability_m)},
            float(c.stability[g] - need),
            self._ids(g, robot=False),
            "stable anchor"
            if holds
            else "anchor not yet stable (seen in < k of the last m frames)",
        )

    def _near(self, a: Atom, g: int) -> Evidence:
        c = self._c
        absent = self._absent(a, g)
        if absent is not None:
            return absent
        holds = bool(c.near[g])
        note = "held object" if c.held[g] else ("within eps_near" if holds else "too far")
        return Evidence(
            a,
            holds,
            {"distance_m": float(c.distance[g])},
            {"eps_near_m": float(c.near_thr[g])},
            float(c.near_thr[g] - c.distance[g]),
            self._ids(g),
            note,
        )

    def _aligned(self, a: Atom, g: int) -> Evidence:
        c = self._c
        absent = self._absent(a, g)
        if absent is not None:
            return absent
        th = c.th
        near_margin = float(c.near_thr[g] - c.distance[g])
        seg_margin = float(c.n_points[g] - th.stability_min_points) if c.stable[g] else -1.0
        shell_margin = float(c.probes[g]) - 1.0 if not c.in_shell[g] else float(c.probes[g])
        if c.held[g]:
            note, margin = "held object is not a grasp target", -1.0
        elif not c.near[g]:
            note, margin = "not near", near_margin
        elif not c.segmented[g]:
            note, margin = "target not stably segmented", min(seg_margin, -1e-9)
        elif not c.in_shell[g]:
            note, margin = "target outside the reachability shell", shell_margin
        else:
            note, margin = "near, stably segmented and inside the shell", near_margin
        p = c.centroid_ab[g]
        return Evidence(
            a,
            bool(c.aligned[g]),
            {
                "distance_m": float(c.distance[g]),
                "n_points": float(c.n_points[g]),
                "stable": float(c.stable[g]),
                "shell_probes_inside": float(c.probes[g]),
                "target_armbase_x_m": float(p[0]),
                "target_armbase_y_m": float(p[1]),
                "target_armbase_z_m": float(p[2]),
            },
            {
                "eps_near_m": float(c.near_thr[g]),
                "stability_min_points": float(th.stability_min_points),
                "shell_margin_m": th.shell_margin_m,
            },
            margin,
            self._ids(g),
            note,
        )

    def _gripper_values(self) -> dict[str, float]:
        c = self._c
        return {"current_a": c.current_a, "width_m": c.width_m, "closed": float(c.closed)}

    def _gripper_thresholds(self) -> dict[str, float]:
        c = self._c
        return {"loaded_current_a": c.thr_current, "min_closed_width_m": c.thr_width}

    def _holding(self, a: Atom, g: int) -> Evidence:
        c = self._c
        absent = self._absent(a, g)
        if absent is not None:
            return absent
        holds = bool(c.held[g])
        roi_margin = float(c.roi[g] - c.roi_thr[g])
        if not c.loaded:
            note = "no loaded grasp (gripper open, current or width too low)"
            margin = c.current_a - c.thr_current if c.closed else -1.0
        elif roi_margin < 0:
            note, margin = "too few wrist-ROI points on the object", roi_margin
        elif not holds:
            note, margin = "another object has more ROI points", 0.0
        else:
            note, margin = "loaded grasp with the object in the gripper ROI", roi_margin
        return Evidence(
            a,
            holds,
            {**self._gripper_values(), "roi_points": float(c.roi[g])},
            {**self._gripper_thresholds(), "min_roi_points": float(c.roi_thr[g])},
            float(margin),
            self._ids(g),
            note,
        )

    def _handempty(self, a: Atom) -> Evidence:
        c = self._c
        holds = not c.loaded
        margin = (c.thr_current - c.current_a) if c.closed else 1.0
        return Evidence(
            a,
            holds,
            self._gripper_values(),
            self._gripper_thresholds(),
            float(margin if holds else -abs(margin)),
            (ROBOT,),
            "no loaded grasp" if holds else "gripper closed on something (current and width)",
        )

    def _in(self, a: Atom, i: int, j: int) -> Evidence:
        c = self._c
        gi, gj = int(c.items[i]), int(c.containers[j])
        for g in (gi, gj):
            if not c.present[g]:
                return Evidence(a, False, note=f"{c.names[g]}: {c.missing_note[g]}")
        holds = bool(c.in_holds[i, j])
        phi = float(c.phi[i, j])
        thr = float(c.in_thr[i, j])
        if c.held[gi]:
            note = "object is held"
        elif phi < thr:
            note = "planar overlap below eps_in"
        elif not c.vertical[i, j]:
            note = "object bottom outside the container's height band"
        else:
            note = "overlap and height band satisfied"
        ids = tuple(x for x in (c.anchor_ids[gi], c.anchor_ids[gj]) if x is not None)
        return Evidence(
            a,
            holds,
            {
                "phi_xy": phi,
                "object_bottom_z_m": float(c.bottom_z[i]),
                "container_lo_z_m": float(c.lo_z[j]),
                "container_hi_z_m": float(c.hi_z[j]),
                "vertical_ok": float(c.vertical[i, j]),
            },
            {"eps_in": thr, "in_vertical_tolerance_m": c.th.in_vertical_tolerance_m},
            phi - thr,
            ids,
            note,
        )


class PredicateEvaluator:
    """G(A_t): evaluates the fixed predicate vocabulary (and registered rules) on anchors.

    Args:
        thresholds: Calibrated thresholds.
        shell: Reachability shell in the arm-base frame (anything with ``contains``), e.g. a
            :class:`~anchor.reachability.shell.DualEllipsoidShell`. ``None``: ``aligned`` uses a
            ball of ``thresholds.max_reach_m`` about the arm base.
    """

    def __init__(
        self, thresholds: Thresholds | None = None, shell: ShellLike | None = None
    ) -> None:
        thresholds = Thresholds() if thresholds is None else thresholds
        if not isinstance(thresholds, Thresholds):
            raise AnchorTypeError(
                f"thresholds must be anchor.predicates.Thresholds, got {type(thresholds).__name__}"
            )
        if shell is not None and not callable(getattr(shell, "contains", None)):
            raise AnchorTypeError(
                f"shell must have a contains(points_armbase) method, got {type(shell).__name__}"
            )
        self.thresholds = thresholds
        self.shell = shell
        self._rules: dict[str, Rule] = {}
        self._memory = _Memory(frozenset(), False)
        self._atoms: dict[tuple[str, tuple[str, ...]], Atom] = {}

    # ------------------------------------------------------------------ extension and state
    @property
    def rules(self) -> tuple[Rule, ...]:
        """Registered user rules, in registration order."""
        return tuple(self._rules.values())

    def register(self, rule: Rule) -> None:
        """Add a user rule; its atoms appear in every later state.

        Raises:
            AnchorTypeError: ``rule`` is not a :class:`~anchor.predicates.rules.Rule`.
            AnchorValueError: Bad or duplicate predicate name, or bad parameter kinds.
        """
        if not isinstance(rule, Rule):
            raise AnchorTypeError(
                f"register expects an anchor.predicates.Rule, got {type(rule).__name__}"
            )
        name = getattr(rule, "predicate", None)
        params = getattr(rule, "parameters", None)
        if not isinstance(name, str):
            raise AnchorValueError(f"{type(rule).__name__}.predicate must be a string")
        Atom(name)  # validates the name
        if name in BUILTIN_PREDICATES or name in self._rules:
            raise AnchorValueError(
                f"predicate {name!r} is already defined (built-ins: {BUILTIN_PREDICATES}, "
                f"registered: {tuple(self._rules)})"
            )
        if not isinstance(params, tuple) or any(
            p not in ("robot", "item", "container", "thing") for p in params
        ):
            raise AnchorValueError(
                f"{type(rule).__name__}.parameters must be a tuple of 'robot', 'item', "
                f"'container' or 'thing', got {params!r}"
            )
        self._rules[name] = rule

    def unregister(self, predicate: str) -> None:
        """Remove a user rule (unknown names are an error)."""
        if predicate not in self._rules:
            raise AnchorValueError(f"no registered rule {predicate!r}; have {tuple(self._rules)}")
        del self._rules[predicate]

    def reset(self) -> None:
        """Forget the previous verdicts (hysteresis memory)."""
        self._memory = _Memory(frozenset(), False)

    def _atom(self, predicate: str, args: tuple[str, ...]) -> Atom:
        key = (predicate, args)
        a = self._atoms.get(key)
        if a is None:
            a = Atom(predicate, args)
            if len(self._atoms) > 100_000:
                self._atoms.clear()
            self._atoms[key] = a
        return a

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, anchors: Anchors, groundings: Sequence[Grounding]) -> SymbolicState:
        """S_t = G(A_t) for the given groundings.

        Args:
            anchors: The snapshot A_t.
            groundings: PDDL objects and the anchors they stand for.

        Returns:
            The symbolic state with evidence for every evaluated atom.

        Raises:
            AnchorTypeError: ``anchors`` is not an :class:`~anchor.world.anchors.Anchors`.
            AnchorValueError: Duplicate grounding names, or a used anchor with non-finite or no
                points (the message names it). The hysteresis memory is unchanged.
            AnchorAdapterError: A user rule raised or returned something other than a Verdict.
        """
        if not isinstance(anchors, Anchors):
            raise AnchorTypeError(
                f"evaluate expects anchor.world.Anchors, got {type(anchors).__name__}"
            )
        gs = check_groundings(groundings)
        th = self.thresholds
        mem = self._memory
        robot = anchors.robot
        G = len(gs)
        names = tuple(g.name for g in gs)
        index = {n: k for k, n in enumerate(names)}
        is_item = np.array([g.kind == "item" for g in gs], dtype=bool)
        items = np.flatnonzero(is_item).astype(np.int64)
        containers = np.flatnonzero(~is_item).astype(np.int64)

        # -- gather the anchors used, validating their geometry
        objs = [None if g.anchor_id is None else anchors.objects.get(g.anchor_id) for g in gs]
        present = np.array([o is not None for o in objs], dtype=bool)
        missing = tuple(
            "not grounded (no anchor id yet)"
            if g.anchor_id is None
            else f"anchor {g.anchor_id!r} not in A_t"
            for g in gs
        )
        used = [o for o in objs if o is not None]
        centroid = np.zeros((G, 3))
        lo = np.zeros((G, 3))
        hi = np.zeros((G, 3))
        n_points = np.zeros(G)
        stable = np.zeros(G, dtype=bool)
        stability = np.zeros(G)
        if used:
            centroid[present] = np.array([o.centroid for o in used], dtype=np.float64)
            lo[present] = np.array([o.aabb.lo for o in used], dtype=np.float64)
            hi[present] = np.array([o.aabb.hi for o in used], dtype=np.float64)
            n_points[present] = [o.points_world.shape[0] for o in used]
            stable[present] = [bool(o.stable) for o in used]
            stability[present] = [o.stability for o in used]
        self._check_geometry(gs, present, centroid, lo, hi, n_points)
        gr = robot.gripper
        if not (math.isfinite(gr.width_m) and math.isfinite(gr.current_a)):
            raise AnchorValueError(
                f"robot anchor: gripper width/current must be finite, got {gr.width_m}, "
                f"{gr.current_a}"
            )
        roi = robot.wrist_roi_points
        if roi.size and not np.all(np.isfinite(roi)):
            raise AnchorValueError("robot anchor: wrist_roi_points has non-finite values")

        # -- previous verdicts (hysteresis)
        prev_near = np.zeros(G, dtype=bool)
        prev_aligned = np.zeros(G, dtype=bool)
        prev_holding = np.zeros(G, dtype=bool)
        item_pos = {names[int(i)]: p for p, i in enumerate(items)}
        container_pos = {names[int(j)]: p for p, j in enumerate(containers)}
        prev_in = np.zeros((len(items), len(containers)), dtype=bool)
        for prev_atom in mem.atoms:
            args = prev_atom.args
            if prev_atom.predicate == "in":
                pi, pc = item_pos.get(args[0]), container_pos.get(args[1])
                if pi is not None and pc is not None:
                    prev_in[pi, pc] = True
                continue
            k2 = index.get(args[-1]) if args else None
            if k2 is None:
                continue
            if prev_atom.predicate == "near":
                prev_near[k2] = True
            elif prev_atom.predicate == "aligned":
                prev_aligned[k2] = True
            elif prev_atom.predicate == "holding":
                prev_holding[k2] = True

        # -- the rules
        loaded, thr_c, thr_w = loaded_grasp(gr.width_m, gr.current_a, gr.closed, mem.loaded, th)
        counts = roi_counts(roi, lo, hi, th.roi_match_margin_m, present & is_item)
        held, roi_thr = holding_rule(loaded, counts, present & is_item, prev_holding, th)
        near, dist, near_thr = near_rule(robot.base_pose.xy, centroid[:, :2], prev_near, th)
        near = (near | held) & present
        segmented = stable & (n_points >= th.stability_min_points)
        in_shell, probes, centroid_ab = shell_rule(
            robot.arm_base_pose, centroid, prev_aligned, self.shell, th
        )
        aligned = aligned_rule(near, segmented, in_shell, held) & present
        found = present & stable
        phi = phi_xy(lo[items, :2], hi[items, :2], lo[containers, :2], hi[containers, :2])
        in_holds, vertical, in_thr = in_rule(
            phi, lo[items, 2], lo[containers, 2], hi[containers, 2], prev_in, held[items], th
        )
        in_holds = in_holds & present[items][:, None] & present[containers][None, :]

        # -- true atoms
        atom = self._atom
        true: set[Atom] = set()
        for kf in np.flatnonzero(found).tolist():
            true.add(atom("found", (names[kf],)))
        for kn in np.flatnonzero(near).tolist():
            true.add(atom("near", (ROBOT, names[kn])))
        for ka in np.flatnonzero(aligned).tolist():
            true.add(atom("aligned", (ROBOT, names[ka])))
        for kh in np.flatnonzero(held).tolist():
            true.add(atom("holding", (ROBOT, names[kh])))
        if not loaded:
            true.add(atom("handempty", (ROBOT,)))
        for pi, pc in zip(*np.nonzero(in_holds), strict=True):
            true.add(atom("in", (names[int(items[pi])], names[int(containers[pc])])))
        builtin_true = frozenset(true)

        cycle = _Cycle(
            th=th,
            names=names,
            anchor_ids=tuple(g.anchor_id for g in gs),
            present=present,
            missing_note=missing,
            items=items,
            containers=containers,
            index=index,
            item_pos=item_pos,
            container_pos=container_pos,
            stable=stable,
            stability=stability,
            n_points=n_points,
            distance=dist,
            near_thr=near_thr,
            near=near,
            segmented=segmented,
            in_shell=in_shell,
            probes=probes,
            centroid_ab=centroid_ab,
            aligned=aligned,
            found=found,
            held=held,
            roi=counts.astype(np.float64),
            roi_thr=roi_thr.astype(np.float64),
            loaded=loaded,
            current_a=float(gr.current_a),
            width_m=float(gr.width_m),
            closed=bool(gr.closed),
            thr_current=thr_c,
            thr_width=thr_w,
            phi=phi,
            vertical=vertical,
            in_thr=in_thr,
            in_holds=in_holds,
            bottom_z=lo[items, 2],
            lo_z=lo[containers, 2],
            hi_z=hi[containers, 2],
        )

        # -- user rules
        user: dict[Atom, Evidence] = {}
        if self._rules:
            ctx = RuleContext(
                anchors, th, dict(zip(names, gs, strict=True)), builtin_true, mem.atoms
            )
            for rule in self._rules.values():
                for args in self._rule_args(rule, gs):
                    a = atom(rule.predicate, args)
                    verdict = self._run_rule(rule, ctx, args)
                    user[a] = Evidence(
                        a,
                        bool(verdict.holds),
                        dict(verdict.values),
                        dict(verdict.thresholds),
                        float(verdict.margin),
                        tuple(verdict.anchors),
                        verdict.note,
                    )
                    if verdict.holds:
                        true.add(a)
        atoms = frozenset(true)
        state = SymbolicState(anchors.t, atoms, _LazyEvidence(cycle, user, self._atoms))
        self._memory = _Memory(atoms, loaded)
        return state

    @staticmethod
    def _check_geometry(
        gs: tuple[Grounding, ...],
        present: BoolArray,
        centroid: FloatArray,
        lo: FloatArray,
        hi: FloatArray,
        n_points: FloatArray,
    ) -> None:
        finite = np.all(np.isfinite(centroid), axis=1) & np.all(
            np.isfinite(lo) & np.isfinite(hi), axis=1
        )
        bad = present & (~finite | (n_points < 1))
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            g = gs[k]
            what = "has no points" if n_points[k] < 1 else "has non-finite points (NaN or inf)"
            raise AnchorValueError(
                f"object anchor {g.anchor_id!r} (grounding {g.name!r}) {what}; drop non-finite "
                "points with anchor.geometry.drop_nonfinite and skip empty detections"
            )

    @staticmethod
    def _rule_args(rule: Rule, gs: tuple[Grounding, ...]) -> Iterator[tuple[str, ...]]:
        pools: list[list[str]] = []
        for kind in rule.parameters:
            if kind == "robot":
                pools.append([ROBOT])
            elif kind == "thing":
                pools.append([g.name for g in gs])
            else:
                pools.append([g.name for g in gs if g.kind == kind])
        for combo in itertools.product(*pools):
            if len(set(combo)) == len(combo):
                yield tuple(combo)

    @staticmethod
    def _run_rule(rule: Rule, ctx: RuleContext, args: tuple[str, ...]) -> Verdict:
        try:
            verdict = rule.evaluate(ctx, args)
        except AnchorError:
            raise
        except Exception as exc:
            raise AnchorAdapterError(
                f"user rule {rule.predicate!r} raised on {args}: {type(exc).__name__}: {exc}"
            ) from exc
        if not isinstance(verdict, Verdict):
            raise AnchorAdapterError(
                f"user rule {rule.predicate!r} must return anchor.predicates.Verdict, got "
                f"{type(verdict).__name__}"
            )
        return verdict
