"""``obj_find``: open-vocabulary search by frontier exploration with regional belief (§III-D.1).

The primitive repeats perceive -> update -> navigate until the target's anchor is stable:

0. **Recall** (with an IK check): a target remembered within ``recall_look_m`` of the arm base
   is first looked at with the wrist camera, so an item just released into a low container is
   re-anchored where it was left.
1. **Look around** at the current viewpoint (evenly spaced headings over 360 degrees: at least
   ``look_headings``, and enough that neighbouring views overlap by ``look_overlap`` of the
   camera's horizontal FOV, so no wedge around the viewpoint goes unseen); when a
   detection of the phrase appears, observe ``confirm_frames`` more frames in place so the track
   can meet the stability rule (seen in k of the last m frames). A stable anchor ends the search:
   its centroid is x̂_o, the expected arrival anchor handed to ``align`` and the predicates.
2. Otherwise **score the candidates**: the occupancy grid's frontiers (free cells next to unknown
   space) and the free floor cells the camera has not yet covered. Utility = the scene graph's
   target-existence belief of the candidate's region / (travel cost + 0.5 m), the travel cost
   being the grid's shortest-path length from the robot, so regions already looked at without
   seeing the target (lower belief) fall behind unexplored ones. Candidates near a visited
   viewpoint or unreachable are skipped.
3. **Navigate** to the best candidate along the grid path and repeat.

No candidate left means every frontier has been explored. Before the target is confirmed
missing, every region whose target-existence belief is still at least ``second_look_belief`` gets
a **second look** (:meth:`ObjFind.second_look`): a viewpoint ``approach_view_m`` from the region's
centre, facing it, ``confirm_frames`` frames there, then a look-around. A single pass can miss a
target: coverage and the belief's negative evidence are counted over the camera's FOV wedge, so
a region seen only while something stood in front of the target, or in a frame where the
detector missed it, counts as looked at. Nothing left after the second looks confirms the target
missing (``TARGET_MISSING``, which terminates the episode). An unstable track of the target seen
earlier is approached first (a viewpoint facing it).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from anchor.geometry import FloatArray, Pose2, Pose3
from anchor.primitives.context import (
    Deadline,
    Primitive,
    PrimitiveConfig,
    PrimitiveResult,
    WorldModel,
    motion_failure,
)
from anchor.primitives.look import point_camera_at
from anchor.recovery.failures import Failure, FailureKind
from anchor.types import FootprintBox
from anchor.world.anchors import ObjectAnchor
from anchor.world.lattice import LatticeConfig, LatticePath, plan_rectangle_path
from anchor.world.occupancy import OccupancyGrid

__all__ = [
    "ObjFind",
    "clear_goal",
    "drive_along_grid_path",
    "drive_legs",
    "grid_path",
    "occupied_within",
    "path_via",
    "rectangle_path",
]

_REGULARISER_M = 0.5
_LATTICE_WINDOW_M = 2.0
"""The rectangle's lattice first covers the box around start and goal grown by this [m]."""


def simplify_path(points_xy: FloatArray, tolerance_m: float = 0.02) -> FloatArray:
    """The vertices of ``points_xy`` ``(K, 2)`` a polyline needs to stay within ``tolerance_m``.

    Douglas-Peucker: the ends are kept, and recursively the point farthest from the chord of
    each part where it is farther than ``tolerance_m`` [m]. A grid path's staircase of 5 cm
    steps becomes its few straight runs and their corners.
    """
    pts = np.asarray(points_xy, dtype=np.float64)
    if pts.shape[0] <= 2:
        return pts
    keep = np.zeros(pts.shape[0], dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, pts.shape[0] - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        chord = pts[b] - pts[a]
        length = float(np.hypot(chord[0], chord[1]))
        rel = pts[a + 1 : b] - pts[a]
        if length < 1e-12:
            dist = np.hypot(rel[:, 0], rel[:, 1])
        else:
            dist = np.abs(chord[0] * rel[:, 1] - chord[1] * rel[:, 0]) / length
        k = int(np.argmax(dist))
        if float(dist[k]) > tolerance_m:
            m = a + 1 + k
            keep[m] = True
            stack.extend(((a, m), (m, b)))
    return pts[keep]


def path_via(waypoints_xy: FloatArray, spacing_m: float = 0.5) -> tuple[Pose2, ...]:
    """Intermediate waypoints of a grid path, headed along it (the path's end is the goal).

    The path's corners (:func:`simplify_path`, 2 cm) are kept, so the straight lines between
    waypoints stay on the planned path and its clearance; runs longer than ``spacing_m`` [m] get
    evenly spaced points in between. A corner is headed along the run that leaves it.
    """
    pts = simplify_path(np.asarray(waypoints_xy, dtype=np.float64))
    if pts.shape[0] <= 2:  # a straight run: the goal itself is the only waypoint
        return ()
    out: list[Pose2] = []
    for k in range(pts.shape[0] - 1):
        d = pts[k + 1] - pts[k]
        length = float(np.hypot(d[0], d[1]))
        heading = math.atan2(float(d[1]), float(d[0]))
        if k > 0:
            out.append(Pose2(float(pts[k, 0]), float(pts[k, 1]), heading))
        n = max(1, math.ceil(length / spacing_m - 1e-9))
        for j in range(1, n):
            p = pts[k] + (j / n) * d
            out.append(Pose2(float(p[0]), float(p[1]), heading))
    return tuple(out)


def straight_leg(world: WorldModel, pose: Pose2, box: FootprintBox) -> Pose2 | None:
    """The nearest pose along ``pose``'s heading where the base can turn, reached without turning.

    A chassis standing where its bounding disc (``footprint_radius_m``) is not free (beside a
    table, between two pieces of furniture: poses a footprint box allows) must not turn there.
    This looks ``final_approach_m`` behind ``pose`` along its heading (and ahead, up to
    ``final_reverse_max_m``) for a position whose disc is known free and from which the straight
    walk to ``pose`` at constant heading (5 cm steps) keeps every occupied cell out of the discs
    covering ``box`` (:meth:`~anchor.types.FootprintBox.discs_at`). ``None`` when there is none.
    """
    grid = world.grid
    if grid is None:
        return None
    cfg = world.config
    radius = world.model.footprint_radius_m
    u = np.array([math.cos(pose.theta), math.sin(pose.theta)])
    for length in cfg.final_approach_m:
        for sign in (-1.0, 1.0):  # behind the pose (walked forwards into it), then ahead
            if sign > 0.0 and length > cfg.final_reverse_max_m:
                continue
            xy = pose.xy + sign * length * u
            if not bool(grid.footprint_free(xy[None], radius)[0]):
                continue
            s = np.linspace(0.0, length, max(math.ceil(length / 0.05), 1) + 1)
            leg = np.column_stack(
                [pose.x + sign * s * u[0], pose.y + sign * s * u[1], np.full(s.size, pose.theta)]
            )
            centres, r = box.discs_at(leg)
            if not occupied_within(grid, centres.reshape(-1, 2), r):
                return Pose2(float(xy[0]), float(xy[1]), pose.theta)
    return None


SLOT_MARGIN_M = 0.03
"""Margin [m] added on every side of the body's rectangle when walking out of a slot (base
tracking error; the base-pose refiner's ``footprint_box_margin_m``)."""


def drop_look_targets(
    pose: Pose2, box: FootprintBox, dropped_world: FloatArray, beyond_m: float = 0.15
) -> list[FloatArray]:
    """Floor points (world xyz [m]) to look at for an item that fell at ``dropped_world``.

    First the point ``beyond_m`` past the body side nearest the drop (an item over the body
    slides off that side; one already beside it falls straight down there), then the points
    ``beyond_m`` beside the body at the drop's x, left and right, in the base frame ``pose``.
    """
    x, y = (float(v) for v in pose.inverse().apply(np.asarray(dropped_world, float)[None, :2])[0])
    x = min(max(x, box.x_min), box.x_max)
    gaps = {
        "front": box.x_max - x,
        "rear": x - box.x_min,
        "left": box.y_max - y,
        "right": y - box.y_min,
    }
    side = min(gaps, key=lambda k: gaps[k])
    points = {
        "front": (box.x_max + beyond_m, min(max(y, box.y_min), box.y_max)),
        "rear": (box.x_min - beyond_m, min(max(y, box.y_min), box.y_max)),
        "left": (x, box.y_max + beyond_m),
        "right": (x, box.y_min - beyond_m),
    }
    order = [side, *(k for k in ("left", "right") if k != side)]
    floor = pose.apply(np.array([(*points[k], 0.0) for k in order]))
    return list(floor)


def in_slot(world: WorldModel, pose: Pose2) -> bool:
    """Whether the body cannot turn at ``pose``: an occupied cell lies within its bounding disc.

    The disc (``footprint_radius_m``) bounds what the rectangle sweeps turning in place; the
    rectangle itself fits beside furniture the disc overlaps (a pose a footprint box allowed,
    or one the base drove into). Needs a grid and a footprint box (else ``False``).
    """
    grid = world.grid
    if grid is None or world.model.footprint_box is None:
        return False
    return occupied_within(grid, pose.xy, world.model.footprint_radius_m)


def leave_slot(
    world: WorldModel,
    deadline: Deadline,
    action: str,
    *,
    timeout_s: float,
    info: dict[str, object],
) -> PrimitiveResult | None:
    """Before a motion that turns: walk straight out of a slot (:func:`in_slot`) along the heading.

    The walk (:func:`straight_leg`, with the rectangle grown by ``SLOT_MARGIN_M``, or the box
    the slot was entered with) ends where the bounding disc is known free, in legs of at most
    ``final_reverse_max_m`` at constant heading; the pose reached is recorded as
    ``info["exit_pose"]``. Nothing moves when the base is not in a slot or no such
    walk exists (the caller decides whether to turn there).

    Returns:
        ``None`` unless the walk itself failed (its failed result, carrying ``info``).
    """
    start = world.robot.pose()
    slot, world.slot = world.slot, None
    box = world.model.footprint_box
    if box is None or world.grid is None:
        return None
    entered = slot is not None and start.distance_to(slot[0]) < 0.15
    if not (entered or in_slot(world, start)):
        return None
    out = straight_leg(world, start, slot[1] if entered and slot else box.grown(SLOT_MARGIN_M))
    if out is None:
        return None
    info["exit_pose"] = out.as_array().tolist()
    # in legs no longer than final_reverse_max_m: a path follower faces its direction of
    # travel on longer legs, which walking backwards out of a slot would turn it to do
    d = out.xy - start.xy
    legs = max(1, math.ceil(float(np.linalg.norm(d)) / world.config.final_reverse_max_m - 1e-9))
    for k in range(1, legs + 1):
        xy = start.xy + d * (k / legs)
        deadline.check()
        result = world.robot.navigate_to(
            Pose2(float(xy[0]), float(xy[1]), out.theta), timeout_s=timeout_s
        )
        if not result.ok:
            return PrimitiveResult.failed(
                motion_failure(result, action, arm=False, t=world.t_last), **info
            )
    return None


def drive_along_grid_path(
    world: WorldModel,
    start: Pose2,
    goal: Pose2,
    deadline: Deadline,
    action: str,
    *,
    timeout_s: float,
    info: dict[str, object],
    plan_beyond_m: float | None = None,
    goal_tolerance: bool = True,
) -> PrimitiveResult | None:
    """Drive the base from ``start`` to ``goal`` along the occupancy grid's shortest path.

    A goal closer than the footprint radius + ``path_clearance_m`` to occupied cells is first
    moved to the nearest point that is not (:func:`clear_goal`, within 0.6 m), as a navigation
    stack's goal tolerance does (``goal_tolerance=False`` keeps the goal: a refined base pose
    was chosen with its own footprint check, and moving it can take the target out of reach). Paths keep ``path_clearance_m`` beyond the footprint radius from
    occupied cells where they can (the bare radius otherwise) and may cross unknown cells; where
    a path's footprint leaves known-free space more than ``replan_ahead_m`` ahead, the base
    drives only to ``replan_ahead_m / 2`` short of that point, observes (the range scan sweeps
    what was unknown), and plans again, up to ``max_path_segments`` times. The first path is
    recorded as ``info["path_xy"]`` and the number of legs as ``info["path_segments"]``. Where
    no disc path exists (a gap narrower than the bounding disc), the body's rectangle is planned
    for at each heading (:func:`rectangle_path`) and driven turn-in-place-then-straight
    (:func:`drive_legs`; ``info["path_planner"] = "lattice"``), in the same legs into unknown
    space (its centre strip, half the body's width plus ``path_clearance_m``, is what must be
    known free). The base drives straight to ``goal`` when there is no grid, no path, or ``goal`` is no farther than
    ``plan_beyond_m`` [m] from ``start`` (``None``: always plan).

    Returns:
        ``None`` on arrival, else the failed result of the base motion (carrying ``info``).
    """
    cfg = world.config
    grid = world.grid
    if grid is not None and goal_tolerance:
        goal = clear_goal(
            grid, start, goal, world.model.footprint_radius_m + cfg.path_clearance_m, info
        )
    far = plan_beyond_m is None or start.distance_to(goal) > plan_beyond_m
    radius = world.model.footprint_radius_m
    here = start
    if far:
        failed = leave_slot(world, deadline, action, timeout_s=timeout_s, info=info)
        if failed is not None:
            return failed
        here = world.robot.pose()
    for segment in range(cfg.max_path_segments):
        via: tuple[Pose2, ...] = ()
        leg_goal = goal
        if grid is not None and far:
            waypoints = grid_path(world, here.xy, goal.xy, allow_unknown=True)
            if waypoints is None:
                rect = rectangle_path(world, here, goal, allow_unknown=True)
                if rect is not None:
                    info["path_planner"] = "lattice"
                    if segment == 0:
                        info["path_xy"] = rect.waypoints_xy.tolist()
                    info["path_segments"] = segment + 1
                    # as for the disc's path: stop short of unknown space far ahead, observe
                    half_width = 0.5 * rect_width(world) + cfg.path_clearance_m
                    cut = _replan_cut(grid, rect.waypoints_xy, half_width, cfg.replan_ahead_m)
                    last = cut is None or segment + 1 >= cfg.max_path_segments
                    legs = (*rect.legs(), goal) if last else rect.up_to(cut or 0).legs()
                    failed = drive_legs(
                        world, legs, deadline, action, timeout_s=timeout_s, info=info
                    )
                    if failed is not None or last:
                        return failed
                    world.perceive()
                    here = world.robot.pose()
                    continue
            if waypoints is not None:
                if segment == 0:
                    info["path_xy"] = waypoints.tolist()
                cut = _replan_cut(grid, waypoints, radius, cfg.replan_ahead_m)
                if cut is not None and segment + 1 < cfg.max_path_segments:
                    d = waypoints[cut] - waypoints[cut - 1]
                    leg_goal = Pose2(
                        float(waypoints[cut, 0]),
                        float(waypoints[cut, 1]),
                        math.atan2(float(d[1]), float(d[0])),
                    )
                    waypoints = waypoints[: cut + 1]
                via = path_via(waypoints)
        deadline.check()
        result = world.robot.navigate_to(leg_goal, via=via, timeout_s=timeout_s)
        if not result.ok:
            info["path_segments"] = segment + 1
            return PrimitiveResult.failed(
                motion_failure(result, action, arm=False, t=world.t_last), **info
            )
        if leg_goal is goal:
            info["path_segments"] = segment + 1
            return None
        world.perceive()
        here = world.robot.pose()
    info["path_segments"] = cfg.max_path_segments
    return None


def grid_path(
    world: WorldModel, from_xy: FloatArray, goal_xy: FloatArray, *, allow_unknown: bool = False
) -> FloatArray | None:
    """Waypoints ``(K, 2)`` [m] of the grid path from ``from_xy`` to ``goal_xy``, or ``None``.

    The path keeps ``path_clearance_m`` beyond the footprint radius from occupied cells when it
    can, the bare radius otherwise. A base standing close to furniture (where it grasped, say) is
    inside the obstacles' inflation: the path then starts from the nearest traversable cell
    (:meth:`ObjFind.start_xy`) and ``from_xy`` is prepended as the first waypoint.
    """
    grid = world.grid
    if grid is None:
        return None
    radius = world.model.footprint_radius_m
    origin = ObjFind.start_xy(world, from_xy)
    path = grid.shortest_path(
        origin, goal_xy, radius + world.config.path_clearance_m, allow_unknown=allow_unknown
    )
    if not path.ok:
        path = grid.shortest_path(origin, goal_xy, radius, allow_unknown=allow_unknown)
    if not path.ok:
        return None
    waypoints = path.waypoints_xy
    if float(np.linalg.norm(origin - from_xy)) > 1e-9:
        waypoints = np.vstack([np.asarray(from_xy, dtype=np.float64)[None], waypoints])
    return np.asarray(waypoints, dtype=np.float64)


def rectangle_path(
    world: WorldModel, start: Pose2, goal: Pose2, *, allow_unknown: bool = False
) -> LatticePath | None:
    """The body rectangle's path from ``start`` to ``goal`` on the grid, or ``None``.

    The fallback where no disc path exists (:func:`grid_path`): moves along the heading and
    in-place turns of the rectangle (``footprint_box``) grown by ``path_clearance_m``
    (:class:`~anchor.world.lattice.RectangleLattice`), arriving at the heading bin nearest
    ``goal.theta``. ``None`` without a grid, a footprint box or a path.
    """
    grid, box = world.grid, world.model.footprint_box
    if grid is None or box is None:
        return None
    path = plan_rectangle_path(
        grid,
        box,
        start,
        goal.xy,
        goal_theta=goal.theta,
        allow_unknown=allow_unknown,
        config=LatticeConfig(clearance_m=world.config.path_clearance_m),
        window_margin_m=_LATTICE_WINDOW_M,
    )
    return path if path.ok else None


def rect_width(world: WorldModel) -> float:
    """Width [m] of the body's rectangle (``footprint_box``; the disc's diameter without one)."""
    box = world.model.footprint_box
    return float(2.0 * world.model.footprint_radius_m if box is None else box.y_max - box.y_min)


def drive_legs(
    world: WorldModel,
    legs: tuple[Pose2, ...],
    deadline: Deadline,
    action: str,
    *,
    timeout_s: float,
    info: dict[str, object],
) -> PrimitiveResult | None:
    """Drive ``legs`` one ``navigate_to`` each: a turn in place, or a straight line at its heading.

    One goal per leg makes any path follower turn in place before it translates and translate
    at the leg's heading (a follower given them as ``via`` waypoints turns while it translates
    and cuts corners). Returns ``None`` on arrival, else the failed result (carrying ``info``).
    """
    for leg in legs:
        deadline.check()
        result = world.robot.navigate_to(leg, timeout_s=timeout_s)
        if not result.ok:
            return PrimitiveResult.failed(
                motion_failure(result, action, arm=False, t=world.t_last), **info
            )
    return None


def _replan_cut(
    grid: OccupancyGrid, waypoints_xy: FloatArray, radius_m: float, ahead_m: float
) -> int | None:
    """Index of the waypoint to stop at and re-plan from, or ``None`` to drive the whole path.

    The path is cut ``ahead_m / 2`` before the first waypoint whose footprint is not known free,
    when that waypoint lies more than ``ahead_m`` along the path (nearer unknown cells are ones
    the sensors cannot see from here: drive on).
    """
    if waypoints_xy.shape[0] < 3:
        return None
    known = grid.footprint_free(waypoints_xy, radius_m)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(waypoints_xy, axis=0), axis=1))])
    unknown = np.flatnonzero(~known[1:]) + 1
    if unknown.size == 0 or s[unknown[0]] <= ahead_m:
        return None
    stop = s[unknown[0]] - 0.5 * ahead_m
    cut = int(np.searchsorted(s, stop, side="right") - 1)
    return cut if cut >= 1 else None


def occupied_within(grid: OccupancyGrid, centers_xy: FloatArray, radius_m: float) -> bool:
    """Whether any occupied cell centre of ``grid`` lies within ``radius_m`` of a centre.

    ``centers_xy`` is one ``(2,)`` point or ``(M, 2)`` points [m].
    """
    occupied = np.argwhere(grid.occupied_mask())
    centres = np.asarray(centers_xy, dtype=np.float64).reshape(-1, 2)
    if occupied.shape[0] == 0 or centres.shape[0] == 0:
        return False
    cells = grid.cell_to_world(occupied)
    lo = centres.min(axis=0) - radius_m
    hi = centres.max(axis=0) + radius_m
    near = cells[np.all((cells >= lo) & (cells <= hi), axis=1)]
    if near.shape[0] == 0:
        return False
    d = np.sqrt(((near[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2))
    return bool(np.any(d <= radius_m))


def clear_goal(
    grid: OccupancyGrid,
    start: Pose2,
    goal: Pose2,
    radius_m: float,
    info: dict[str, object],
    tolerance_m: float = 0.6,
) -> Pose2:
    """``goal``, or the nearest point within ``tolerance_m`` [m] of it a path can end at.

    A path can end in a cell no occupied cell is within ``radius_m`` of (unknown cells allowed:
    :meth:`~anchor.world.OccupancyGrid.traversable`); among the nearest such cell centres the
    one closest to ``start`` is taken. The heading is kept. When there is none the goal is
    returned unchanged (the motion then reports what happens).
    """
    if bool(grid.traversable_at(goal.xy[None], radius_m, allow_unknown=True)[0]):
        return goal
    ok = grid.traversable(radius_m, allow_unknown=True)
    cell = grid.world_to_cell(goal.xy[None])[0]
    r, c = int(cell[0]), int(cell[1])
    rows, cols = ok.shape
    k = math.ceil(tolerance_m / grid.resolution_m)
    r0, r1 = max(0, r - k), min(rows, r + k + 1)
    c0, c1 = max(0, c - k), min(cols, c + k + 1)
    if r0 >= r1 or c0 >= c1:
        return goal
    cells = np.argwhere(ok[r0:r1, c0:c1]) + np.array([r0, c0])
    if cells.shape[0] == 0:
        return goal
    centres = grid.cell_to_world(cells)
    d_goal = np.linalg.norm(centres - goal.xy[None], axis=1)
    inside = d_goal <= tolerance_m
    if not np.any(inside):
        return goal
    centres, d_goal = centres[inside], d_goal[inside]
    d_start = np.linalg.norm(centres - start.xy[None], axis=1)
    best = int(np.lexsort((d_start, np.round(d_goal, 6)))[0])
    xy = centres[best]
    info["goal_adjusted_m"] = round(float(d_goal[best]), 3)
    return Pose2(float(xy[0]), float(xy[1]), goal.theta)


class ObjFind(Primitive):
    """Frontier + belief exploration until the target's anchor is stable.

    Args:
        config: Primitive settings.
        ik_check: ``f(T_armbase_ee) -> bool``. With it, a target remembered within
            ``recall_look_m`` of the arm base is first looked at with the wrist camera
            (:func:`~anchor.primitives.look.point_camera_at`): an item just released into a low
            container, or lying below the stowed camera's view, is re-anchored where it was
            left instead of searched for by exploration. ``None``: no such look.
    """

    name = "obj_find"
    arity = 1
    monitors_holding = True

    def __init__(
        self, config: PrimitiveConfig | None = None, ik_check: Callable[[Pose3], bool] | None = None
    ) -> None:
        super().__init__(config)
        self.ik_check = ik_check

    def _recall(self, world: WorldModel, name: str, deadline: Deadline) -> ObjectAnchor | None:
        """Point the camera at a remembered anchor nearby and confirm it (then stow the arm)."""
        remembered = world.anchor_of(name)
        if self.ik_check is None or remembered is None:
            return None
        reach = float(np.linalg.norm(remembered.centroid - world.arm_base().translation))
        if reach > self.config.recall_look_m:
            return None
        if point_camera_at(world, remembered.centroid, self.ik_check) != "succeeded":
            world.robot.home(timeout_s=self.config.arm_timeout_s)
            return None
        # a partly occluded target (behind the held item, say) is detected in only some frames:
        # give the track twice the usual confirmation frames to meet the k-of-m rule
        anchor = None
        for _ in range(2 * self.config.confirm_frames):
            deadline.check()
            world.perceive()
            anchor = self._stable_target(world, name)
            if anchor is not None:
                break
        world.robot.home(timeout_s=self.config.arm_timeout_s)
        return anchor

    def _look_at_drop(
        self, world: WorldModel, name: str, deadline: Deadline
    ) -> ObjectAnchor | None:
        """Look at the floor where ``name`` fell from the hand, before the base moves.

        An item slipping from a stowed hand falls onto the body and off its nearest side, to
        rest on the floor against it: below the camera's view from the stowed arm and, lying
        that close, in the way of the first turn. The camera is pointed at the floor just
        beyond that side, then beside the body left and right (:func:`drop_look_targets`);
        what it sees there enters the occupancy grid, and the item is confirmed if seen.
        """
        dropped, world.dropped = world.dropped, None
        if self.ik_check is None or dropped is None or dropped[0] != name:
            return None
        box = world.model.footprint_box
        if box is None:
            return None
        anchor = None
        for target in drop_look_targets(world.robot.pose(), box, dropped[1]):
            deadline.check()
            if point_camera_at(world, target, self.ik_check) != "succeeded":
                continue
            anchor = self._look(world, name, deadline, self.config.confirm_frames)
            if anchor is not None:
                break
        world.robot.home(timeout_s=self.config.arm_timeout_s)
        return anchor

    def _stable_target(self, world: WorldModel, name: str) -> ObjectAnchor | None:
        return world.anchor_of(name, stable_only=True)

    def _confirm(self, world: WorldModel, name: str, deadline: Deadline) -> ObjectAnchor | None:
        for _ in range(self.config.confirm_frames):
            deadline.check()
            world.perceive()
            anchor = self._stable_target(world, name)
            if anchor is not None:
                return anchor
        return None

    def _look(
        self, world: WorldModel, name: str, deadline: Deadline, frames: int = 1
    ) -> ObjectAnchor | None:
        """Perceive here (up to ``frames`` frames until the target shows up); stabilise it."""
        for k in range(frames):
            if k:
                deadline.check()
            world.perceive()
            anchor = self._stable_target(world, name)
            if anchor is not None:
                return anchor
            seen = world.anchor_of(name)
            if seen is not None and world.seen_now(seen):
                return self._confirm(world, name, deadline)
        return None

    def _look_around(
        self, world: WorldModel, name: str, deadline: Deadline, action: str, dwell: int = 1
    ) -> ObjectAnchor | Failure | None:
        """Look at ``look_headings`` headings; a failed turn backs off and ends the look-around.

        The first heading is observed for up to ``dwell`` frames (a second look).
        """
        anchor = self._look(world, name, deadline, dwell)
        if anchor is not None:
            return anchor
        n = self.headings(world.model.camera.hfov_rad)
        exit_info: dict[str, object] = {}
        failed = leave_slot(
            world, deadline, action, timeout_s=self.config.nav_timeout_s, info=exit_info
        )
        if failed is not None:
            assert failed.failure is not None
            return failed.failure
        start = world.robot.pose()
        if in_slot(world, start):
            return None  # the body cannot turn here: no look-around
        for k in range(1, n):
            deadline.check()
            goal = Pose2(start.x, start.y, start.theta + 2.0 * math.pi * k / n)
            result = world.robot.navigate_to(goal, timeout_s=self.config.nav_timeout_s)
            if not result.ok:
                self._back_off(world)
                return motion_failure(result, action, arm=False, t=world.t_last)
            anchor = self._look(world, name, deadline)
            if anchor is not None:
                return anchor
        return None

    def headings(self, hfov_rad: float) -> int:
        """Headings of one look-around for a camera of horizontal FOV ``hfov_rad`` [rad].

        At least ``look_headings``, and at least ``ceil(2 pi / ((1 - look_overlap) hfov))`` so
        neighbouring views overlap (an 80-degree camera at 4 headings leaves 10-degree blind
        wedges in which a target 1-2 m away is never seen).
        """
        step = (1.0 - self.config.look_overlap) * float(hfov_rad)
        needed = math.ceil(2.0 * math.pi / step - 1e-9) if step > 0.0 else 1
        return max(self.config.look_headings, needed)

    def _back_off(self, world: WorldModel) -> None:
        """After contact: reverse ``backoff_m`` along the heading (result ignored)."""
        pose = world.robot.pose()
        goal = Pose2(
            pose.x - self.config.backoff_m * math.cos(pose.theta),
            pose.y - self.config.backoff_m * math.sin(pose.theta),
            pose.theta,
        )
        world.robot.navigate_to(goal, timeout_s=min(10.0, self.config.nav_timeout_s))

    def approach_point(self, world: WorldModel, target_xy: FloatArray) -> FloatArray | None:
        """A known-free viewpoint ``approach_view_m`` (or a little farther) from the target."""
        grid = world.grid
        pose = world.robot.pose()
        away = pose.xy - target_xy
        bearing = math.atan2(float(away[1]), float(away[0]))
        radius = world.model.footprint_radius_m
        base = self.config.approach_view_m
        for dist in (base, base + 0.2, base + 0.4):
            for offset in (0.0, 0.35, -0.35, 0.7, -0.7):
                a = bearing + offset
                xy = target_xy + dist * np.array([math.cos(a), math.sin(a)])
                if grid is None or bool(grid.footprint_free(xy[None], radius)[0]):
                    return np.asarray(xy, dtype=np.float64)
        return None

    @staticmethod
    def start_xy(world: WorldModel, robot_xy: FloatArray, search_m: float = 1.0) -> FloatArray:
        """Where paths start: the robot's position, or the nearest traversable cell.

        A robot that stopped close to furniture discovered on arrival stands inside the
        obstacles' inflation by its footprint radius, so no neighbour of its cell is traversable
        and every goal looks unreachable; paths then start from the nearest traversable cell
        within ``search_m`` [m] (the first, short leg backs out of the inflation).
        """
        grid = world.grid
        if grid is None:
            return robot_xy
        trav = grid.traversable(world.model.footprint_radius_m)
        cell = grid.world_to_cell(robot_xy[None])[0]
        r, c = int(cell[0]), int(cell[1])
        rows, cols = trav.shape
        window = [
            (i, j)
            for i in range(max(0, r - 1), min(rows, r + 2))
            for j in range(max(0, c - 1), min(cols, c + 2))
            if (i, j) != (r, c)
        ]
        if any(trav[i, j] for i, j in window) or not (0 <= r < rows and 0 <= c < cols):
            return robot_xy
        free = np.argwhere(trav)
        if free.shape[0] == 0:
            return robot_xy
        centres = grid.cell_to_world(free)
        d = np.linalg.norm(centres - robot_xy, axis=1)
        k = int(np.argmin(d))
        return np.asarray(centres[k], dtype=np.float64) if d[k] <= search_m else robot_xy

    def second_look(
        self, world: WorldModel, phrase: str, looked: set[str]
    ) -> tuple[str, FloatArray, FloatArray] | None:
        """The next second look before the target is confirmed missing: ``(region, goal, face)``.

        Among the scene graph's regions not yet in ``looked`` whose belief for ``phrase`` is
        still at least ``second_look_belief``, the one of best utility (belief / (travel +
        0.5 m)) with a reachable viewpoint :meth:`approach_point` from its centre; ``face`` is
        the centre. ``None`` when there is none (the target is then confirmed missing).
        """
        grid = world.grid
        graph = world.scene_graph
        if grid is None or not graph.regions:
            return None
        pose = world.robot.pose()
        start = self.start_xy(world, pose.xy)
        dist = grid.distance_field(start, world.model.footprint_radius_m) + float(
            np.linalg.norm(start - pose.xy)
        )
        best: tuple[float, str, FloatArray, FloatArray] | None = None
        for name in sorted(graph.regions):
            if name in looked:
                continue
            belief = graph.belief(name, phrase)
            if belief < self.config.second_look_belief or belief <= 0.0:
                continue
            box = graph.regions[name].box
            centre = 0.5 * (np.asarray(box.lo, dtype=np.float64) + np.asarray(box.hi))
            goal = self.approach_point(world, centre)
            if goal is None:
                continue
            cell = grid.world_to_cell(goal)
            r, c = int(cell[0, 0]), int(cell[0, 1])
            if not (0 <= r < grid.shape[0] and 0 <= c < grid.shape[1]):
                continue
            travel = float(dist[r, c])
            if not math.isfinite(travel):
                continue
            utility = belief / (travel + _REGULARISER_M)
            if best is None or utility > best[0]:
                best = (utility, name, goal, centre)
        return None if best is None else (best[1], best[2], best[3])

    def candidates(
        self, world: WorldModel, phrase: str, visited: list[FloatArray]
    ) -> list[tuple[float, FloatArray, float, str]]:
        """Scored exploration goals ``(utility, goal_xy, travel_m, source)``, best first."""
        grid = world.grid
        if grid is None:
            return []
        pose = world.robot.pose()
        radius = world.model.footprint_radius_m
        start = self.start_xy(world, pose.xy)
        dist = grid.distance_field(start, radius) + float(np.linalg.norm(start - pose.xy))
        goals: list[tuple[FloatArray, str]] = []
        for frontier in grid.frontiers(self.config.frontier_min_size):
            cells = frontier.cells
            d = dist[cells[:, 0], cells[:, 1]]
            ok = np.isfinite(d)
            if not np.any(ok):
                continue
            centres = grid.cell_to_world(cells[ok])
            k = int(np.argmin(np.linalg.norm(centres - frontier.centroid_xy, axis=1)))
            goals.append((centres[k], "frontier"))
        c = world.coverage_cell_m
        free = np.flatnonzero(grid.free_mask().reshape(-1))
        if free.size:
            cols = grid.shape[1]
            centres = grid.cell_to_world(np.stack([free // cols, free % cols], axis=1))
            keys = np.floor(centres / c).astype(np.int64)
            _, first = np.unique(keys, axis=0, return_index=True)
            for idx in first:
                key = (int(keys[idx, 0]), int(keys[idx, 1]))
                if key in world.covered:
                    continue
                centre = (np.array(key, dtype=np.float64) + 0.5) * c
                goals.append((centre, "uncovered"))
        out = []
        for goal, source in goals:
            if any(
                float(np.linalg.norm(goal - v)) <= self.config.visited_radius_m for v in visited
            ):
                continue
            cell = grid.world_to_cell(goal)
            r, col = int(cell[0, 0]), int(cell[0, 1])
            if not (0 <= r < grid.shape[0] and 0 <= col < grid.shape[1]):
                continue
            travel = float(dist[r, col])
            if not math.isfinite(travel):
                continue
            belief = float(world.scene_graph.belief_at(goal, phrase)[0])
            if belief <= 0.0:
                continue
            out.append((belief / (travel + _REGULARISER_M), goal, travel, source))
        out.sort(key=lambda u: (-u[0], u[2], float(u[1][0]), float(u[1][1])))
        return out

    def _go(
        self,
        world: WorldModel,
        goal_xy: FloatArray,
        deadline: Deadline,
        action: str,
        face: FloatArray | None = None,
    ) -> tuple[Failure | None, list[list[float]]]:
        grid = world.grid
        failed = leave_slot(world, deadline, action, timeout_s=self.config.nav_timeout_s, info={})
        if failed is not None:
            assert failed.failure is not None
            return failed.failure, []
        pose = world.robot.pose()
        via: tuple[Pose2, ...] = ()
        path_xy = [[pose.x, pose.y], [float(goal_xy[0]), float(goal_xy[1])]]
        heading = math.atan2(float(goal_xy[1] - pose.y), float(goal_xy[0] - pose.x))
        if grid is not None:
            waypoints = grid_path(world, pose.xy, goal_xy)
            if waypoints is not None:
                via = path_via(waypoints)
                path_xy = waypoints.tolist()
                d = waypoints[-1] - waypoints[-2]
                if float(np.linalg.norm(d)) > 1e-9:
                    heading = math.atan2(float(d[1]), float(d[0]))
        if face is not None:
            heading = math.atan2(float(face[1] - goal_xy[1]), float(face[0] - goal_xy[0]))
        goal = Pose2(float(goal_xy[0]), float(goal_xy[1]), heading)
        result = world.robot.navigate_to(goal, via=via, timeout_s=self.config.nav_timeout_s)
        if not result.ok:
            return motion_failure(result, action, arm=False, t=world.t_last), path_xy
        return None, path_xy

    def execute(
        self, world: WorldModel, args: tuple[str, ...], deadline: Deadline, action: str
    ) -> PrimitiveResult:
        """Search until the target's anchor is stable; x̂_o goes to ``world.expected``."""
        (name,) = args
        phrase = world.phrase(name)
        hint = world.spec.object(name).region
        if hint:  # "get the mug from the kitchen": search the kitchen's regions first
            world.scene_graph.apply_hint(phrase, hint)
        world.covered.clear()
        world.robot.home(timeout_s=self.config.arm_timeout_s)
        visited: list[FloatArray] = [world.robot.pose().xy]
        approached: list[FloatArray] = []
        viewpoints = 0
        motion_failures = 0
        paths: list[list[list[float]]] = []
        looked: set[str] = set()
        dwell = 1
        recalled = self._look_at_drop(world, name, deadline) or self._recall(world, name, deadline)
        while True:
            deadline.check()
            found = recalled or self._look_around(world, name, deadline, action, dwell)
            recalled = None
            dwell = 1
            if isinstance(found, Failure):
                motion_failures += 1
                if motion_failures >= 3:
                    return PrimitiveResult.failed(found, paths=paths)
                found = None
            if isinstance(found, ObjectAnchor):
                xyz = np.asarray(found.centroid, dtype=np.float64)
                world.expected[name] = xyz
                world.grounded[name] = found.id
                return PrimitiveResult.success(
                    f"{phrase!r} anchored as {found.id} after {viewpoints} viewpoint(s)",
                    target_xyz=xyz.tolist(),
                    anchor_id=found.id,
                    viewpoints=viewpoints,
                    paths=paths,
                )
            seen = world.anchor_of(name)
            face: FloatArray | None = None
            goal: FloatArray | None = None
            if seen is not None and not any(
                float(np.linalg.norm(seen.centroid[:2] - a)) <= 0.3 for a in approached
            ):
                face = np.asarray(seen.centroid[:2], dtype=np.float64)
                approached.append(face)
                goal = self.approach_point(world, face)
                if goal is None:
                    face = None
            if goal is None:
                ranked = self.candidates(world, phrase, visited)
                if ranked:
                    goal = ranked[0][1]
                else:
                    again = self.second_look(world, phrase, looked)
                    if again is None:
                        return PrimitiveResult.failed(
                            Failure(
                                FailureKind.TARGET_MISSING,
                                action,
                                {
                                    "viewpoints": viewpoints,
                                    "covered_cells": len(world.covered),
                                    "second_looks": len(looked),
                                },
                                f"every frontier explored; {phrase!r} was never stably detected",
                                world.t_last,
                            ),
                            paths=paths,
                        )
                    region, goal, face = again
                    looked.add(region)
                    dwell = self.config.confirm_frames
            viewpoints += 1
            if viewpoints > self.config.max_viewpoints:
                return PrimitiveResult.failed(
                    Failure(
                        FailureKind.TARGET_MISSING,
                        action,
                        {"viewpoints": viewpoints - 1, "budget": self.config.max_viewpoints},
                        f"exploration budget of {self.config.max_viewpoints} viewpoints used; "
                        f"{phrase!r} not found",
                        world.t_last,
                    ),
                    paths=paths,
                )
            visited.append(np.asarray(goal, dtype=np.float64))
            failure, path_xy = self._go(world, goal, deadline, action, face)
            paths.append(path_xy)
            if failure is not None:
                self._back_off(world)
                motion_failures += 1
                if motion_failures >= 3:
                    return PrimitiveResult.failed(failure, paths=paths)
