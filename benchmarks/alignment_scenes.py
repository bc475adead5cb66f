"""Seeded scenes for ``bench_alignment.py``: the synthetic room and families on the Go2/ARX.

Every scene is a set of axis-aligned boxes in a scene frame (the ground truth), a cloud sampled
on their surfaces plus the floor (5 mm noise), a target (the centre of a 6 x 6 x 10 cm object on
its support), an approach direction and a start pose 0.9 m out from the target; the whole scene
is then turned by a random yaw about the origin. Same seed and size, same scene, bit for bit.

Families on the shipped robot (``ROBOT_FAMILIES``), heights from household furniture
(coffee/side tables 0.40-0.55 m, dining tables and desks 0.72-0.76 m; chair seats 0.45 m,
backrests to 0.90 m):

* ``table_edge``: a table 0.40-0.72 m high, the target 4-18 cm inside one edge, a chair-sized
  box and a wall near the table;
* ``table_corner``: the same, the target 4-18 cm inside two edges at a corner;
* ``narrow_gap``: a table against a wall, reachable only through a 0.6-0.8 m gap between two
  cabinets in front of it (the Go2's 0.33 m-wide body fits, its 0.80 m bounding disc does not);
* ``shelf``: an open shelf unit against a wall (boards every 0.25-0.35 m, side panels), the
  target on a board 0.30-0.60 m high, 5-15 cm inside its front edge;
* ``chairs``: a table 0.40-0.72 m high with 2-4 chairs pushed in or pulled out around it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from anchor.alignment import (
    BasePoseRefiner,
    CropRegion,
    Objective,
    ReachAnnulus,
    RefinerConfig,
    reach_annulus,
)
from anchor.geometry import Pose2, Pose3
from anchor.reachability.shell import DualEllipsoidShell, Ellipsoid

ROBOT_FAMILIES = ("table_edge", "table_corner", "narrow_gap", "shelf", "chairs")
FAMILIES = ("synthetic", *ROBOT_FAMILIES)

OBJECT_HALF = np.array([0.03, 0.03, 0.05])
"""Half extents of the target object [m]."""


@dataclass
class Scene:
    cloud: np.ndarray
    target: np.ndarray
    approach: np.ndarray
    target_points: np.ndarray
    start: Pose2
    boxes: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)
    """Ground truth: axis-aligned boxes (lo, hi) [m] in the scene frame (target object last)."""
    yaw: float = 0.0
    """The scene frame is turned by this about the world z axis [rad]."""
    family: str = "synthetic"

    def boxes_world(self) -> list[tuple[np.ndarray, np.ndarray, float]]:
        """``(lo, hi, yaw)``: each box in its frame, and the frame's yaw in the world."""
        return [(lo, hi, self.yaw) for lo, hi in self.boxes]

    def objective(
        self, refiner: BasePoseRefiner, dtype: str | None = None
    ) -> tuple[Objective, ReachAnnulus]:
        """The full-resolution objective over the reach annulus's crop, and the annulus."""
        ann = reach_annulus(refiner.shell, refiner.T_base_armbase, float(self.target[2]))
        assert ann is not None
        obj = refiner.build_objective(
            self.target,
            self.approach,
            self.cloud,
            target_points_world=self.target_points,
            region=CropRegion((float(self.target[0]), float(self.target[1])), ann.r_max_m),
            dtype=dtype,
        )
        return obj, ann

    def refine(self, refiner: BasePoseRefiner, **kw):
        """``refiner.refine`` on this scene (target, approach, cloud, start, target points)."""
        return refiner.refine(
            self.target,
            self.approach,
            self.cloud,
            self.start,
            target_points_world=self.target_points,
            **kw,
        )


MOUNT = Pose3.from_translation([0.0, 0.0, 0.35])
"""The synthetic family's arm mount in the base frame."""
R_B = 0.40
"""The synthetic family's footprint disc radius [m]."""
SHELL = DualEllipsoidShell(
    Ellipsoid.from_axes([0.2, 0.0, 0.1], [0.75, 0.65, 0.7]), Ellipsoid.sphere([0.0, 0.0, 0.1], 0.28)
)
"""The synthetic family's shell (a sphere core)."""


def robot_refiner(cfg: RefinerConfig) -> BasePoseRefiner:
    """The refiner the agent builds for the shipped Go2/ARX: its shell, mount and footprint box."""
    from anchor.robots.go2_arx import model

    m = model.robot_model()
    return BasePoseRefiner(
        model.load_shell(),
        m.T_base_armbase,
        m.footprint_radius_m,
        cfg,
        footprint_box=m.footprint_box,
    )


def scene_refiner(family: str, cfg: RefinerConfig) -> BasePoseRefiner:
    """The refiner a family is scored with: the synthetic shell and disc, else the Go2/ARX's."""
    if family == "synthetic":
        return BasePoseRefiner(SHELL, MOUNT, R_B, cfg)
    return robot_refiner(cfg)


def _box_surface(rng, lo, hi, n):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    ext = np.maximum(hi - lo, 1e-6)
    areas = np.array([ext[1] * ext[2]] * 2 + [ext[0] * ext[2]] * 2 + [ext[0] * ext[1]] * 2)
    face = rng.choice(6, size=n, p=areas / areas.sum())
    p = lo + rng.random((n, 3)) * ext
    axis, side = face // 2, face % 2
    p[np.arange(n), axis] = np.where(side == 1, hi[axis], lo[axis])
    return p


def _area(lo, hi):
    e = np.asarray(hi, float) - np.asarray(lo, float)
    return 2 * (e[0] * e[1] + e[1] * e[2] + e[0] * e[2])


def _finish(seed, n_points, boxes, target, approach, n_in, half, geo, family):
    """Sample the cloud, turn the scene by a random yaw, build the :class:`Scene`."""
    rng = np.random.default_rng(seed * 7919 + n_points)
    n_floor, n_target = n_points // 4, max(n_points * 3 // 100, 8)
    n_rest = n_points - n_floor - n_target
    areas = np.array([_area(lo, hi) for lo, hi in boxes])
    counts = rng.multinomial(n_rest, areas / areas.sum())
    parts = [_box_surface(rng, lo, hi, int(k)) for (lo, hi), k in zip(boxes, counts, strict=True)]
    parts.append(np.column_stack([rng.uniform(-half, half, (n_floor, 2)), np.zeros(n_floor)]))
    t_lo, t_hi = target - OBJECT_HALF, target + OBJECT_HALF
    parts.append(_box_surface(rng, t_lo, t_hi, n_target))
    cloud = np.vstack(parts) + rng.normal(0.0, 0.005, (n_points, 3))
    target_pts = cloud[-n_target:]
    yaw = geo.uniform(-math.pi, math.pi)
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    start_xy = target[:2] - 0.9 * n_in
    start = Pose2(*(R[:2, :2] @ start_xy), math.atan2(n_in[1], n_in[0]) + yaw)
    truth = [(np.asarray(lo, float), np.asarray(hi, float)) for lo, hi in boxes]
    truth.append((t_lo, t_hi))
    return Scene(cloud @ R.T, R @ target, R @ approach, target_pts @ R.T, start, truth, yaw, family)


def make_scene(seed: int, n_points: int, family: str = "synthetic") -> Scene:
    """The scene ``seed`` of ``family`` with ``n_points`` cloud points."""
    if family == "synthetic":
        return _synthetic(seed, n_points)
    builders = {
        "table_edge": _table_edge,
        "table_corner": _table_corner,
        "narrow_gap": _narrow_gap,
        "shelf": _shelf,
        "chairs": _chairs,
    }
    if family not in builders:
        raise ValueError(f"unknown scene family {family!r}; choose from {FAMILIES}")
    # A family-specific stream: the same seed in two families gives unrelated scenes.
    geo = np.random.default_rng([seed, 1 + ROBOT_FAMILIES.index(family)])
    return builders[family](seed, n_points, geo)


# ----------------------------------------------------------------------------- synthetic
def _synthetic(seed: int, n_points: int) -> Scene:
    """A room with walls, a table with the target near one edge, and floor clutter."""
    geo = np.random.default_rng(seed)
    half = geo.uniform(1.6, 2.2)
    sx, sy, h = geo.uniform(0.6, 1.4), geo.uniform(0.5, 0.9), geo.uniform(0.55, 0.85)
    cx, cy = geo.uniform(-half + 1.2, half - 1.2, 2)
    boxes = _table(cx, cy, sx, sy, h)
    walls = _walls(half)
    for k in geo.choice(4, size=2, replace=False):  # the camera sees two walls of the room
        boxes.append(walls[int(k)])
    edge = int(geo.integers(4))
    inset = geo.uniform(0.05, 0.2)
    n_in = _NORMALS[edge]
    if edge in (0, 1):
        ex_ = cx - n_in[0] * sx / 2
        pos = np.array([ex_ + n_in[0] * inset, cy + geo.uniform(-1, 1) * (sy / 2 - 0.1)])
    else:
        ey_ = cy - n_in[1] * sy / 2
        pos = np.array([cx + geo.uniform(-1, 1) * (sx / 2 - 0.1), ey_ + n_in[1] * inset])
    target = np.array([pos[0], pos[1], h + 0.05])
    ang = math.atan2(n_in[1], n_in[0]) + geo.uniform(-0.45, 0.45)
    approach = np.array([math.cos(ang), math.sin(ang), -geo.uniform(0.0, 0.5)])
    for _ in range(int(geo.integers(3, 9))):
        w, d, z = geo.uniform(0.2, 0.5), geo.uniform(0.2, 0.5), geo.uniform(0.3, 1.0)
        px, py = geo.uniform(-half + 0.3, half - 0.3, 2)
        if abs(px - cx) < sx / 2 + w / 2 and abs(py - cy) < sy / 2 + d / 2:
            continue
        boxes.append(([px - w / 2, py - d / 2, 0.0], [px + w / 2, py + d / 2, z]))
    return _finish(seed, n_points, boxes, target, approach, n_in, half, geo, "synthetic")


# ----------------------------------------------------------------------------- robot families
_NORMALS = [np.array([1.0, 0]), np.array([-1.0, 0]), np.array([0, 1.0]), np.array([0, -1.0])]
"""Inward normals of a table's edges x_min, x_max, y_min, y_max."""


def _table(cx, cy, sx, sy, h):
    """A 3 cm top and four 4 x 4 cm legs."""
    boxes = [([cx - sx / 2, cy - sy / 2, h - 0.03], [cx + sx / 2, cy + sy / 2, h])]
    for ex in (-1, 1):
        for ey in (-1, 1):
            lx, ly = cx + ex * (sx / 2 - 0.03), cy + ey * (sy / 2 - 0.03)
            boxes.append(([lx - 0.02, ly - 0.02, 0.0], [lx + 0.02, ly + 0.02, h - 0.03]))
    return boxes


def _walls(half, height=1.2):
    return [
        ([-half, -half, 0], [half, -half + 0.05, height]),
        ([-half, half - 0.05, 0], [half, half, height]),
        ([-half, -half, 0], [-half + 0.05, half, height]),
        ([half - 0.05, -half, 0], [half, half, height]),
    ]


def _chair(cx, cy, facing, geo):
    """A 0.45 x 0.45 m seat at 0.45 m on four legs, a backrest to 0.80-0.95 m opposite
    ``facing`` (the unit direction the sitter looks)."""
    s = 0.225
    boxes = [([cx - s, cy - s, 0.42], [cx + s, cy + s, 0.45])]
    for ex in (-1, 1):
        for ey in (-1, 1):
            lx, ly = cx + ex * (s - 0.02), cy + ey * (s - 0.02)
            boxes.append(([lx - 0.015, ly - 0.015, 0.0], [lx + 0.015, ly + 0.015, 0.42]))
    top = geo.uniform(0.80, 0.95)
    bx, by = cx - facing[0] * (s - 0.02), cy - facing[1] * (s - 0.02)
    hx = 0.02 if abs(facing[0]) > 0.5 else s
    hy = s if abs(facing[0]) > 0.5 else 0.02
    boxes.append(([bx - hx, by - hy, 0.45], [bx + hx, by + hy, top]))
    return boxes


def _edge_target(geo, cx, cy, sx, sy, h, edge, inset, along=None):
    """Target position 'inset' inside table edge ``edge`` (index into _NORMALS)."""
    n_in = _NORMALS[edge]
    if along is None:
        along = geo.uniform(-1, 1)
    if edge in (0, 1):
        x = cx - n_in[0] * sx / 2 + n_in[0] * inset
        y = cy + along * (sy / 2 - 0.08)
    else:
        x = cx + along * (sx / 2 - 0.08)
        y = cy - n_in[1] * sy / 2 + n_in[1] * inset
    return np.array([x, y, h + OBJECT_HALF[2]]), n_in


def _approach(geo, n_in):
    ang = math.atan2(n_in[1], n_in[0]) + geo.uniform(-0.45, 0.45)
    return np.array([math.cos(ang), math.sin(ang), -geo.uniform(0.0, 0.6)])


def _table_scene(seed, n_points, geo, family, corner):
    half = 2.2
    sx, sy = geo.uniform(0.5, 1.4), geo.uniform(0.5, 0.9)
    h = geo.uniform(0.40, 0.72)
    cx, cy = geo.uniform(-0.3, 0.3, 2)
    boxes = _table(cx, cy, sx, sy, h)
    edge = int(geo.integers(4))
    target, n_in = _edge_target(geo, cx, cy, sx, sy, h, edge, geo.uniform(0.04, 0.18))
    if corner:  # also 4-18 cm inside a perpendicular edge
        other = int(geo.integers(2)) + (2 if edge < 2 else 0)
        inset2 = geo.uniform(0.04, 0.18)
        n2 = _NORMALS[other]
        if other in (0, 1):
            target[0] = cx - n2[0] * sx / 2 + n2[0] * inset2
        else:
            target[1] = cy - n2[1] * sy / 2 + n2[1] * inset2
        n_in = (n_in + n2) / math.sqrt(2.0)
    # A chair on a random side of the table, 0.1-0.6 m off its edge.
    side = int(geo.integers(4))
    off = geo.uniform(0.1, 0.6) + 0.225
    n_s = _NORMALS[side]
    if side in (0, 1):
        ch = np.array([cx - n_s[0] * (sx / 2 + off), cy + geo.uniform(-0.3, 0.3)])
    else:
        ch = np.array([cx + geo.uniform(-0.3, 0.3), cy - n_s[1] * (sy / 2 + off)])
    boxes += _chair(ch[0], ch[1], n_s, geo)
    # A wall 0.3-1.2 m from a random table edge.
    w_side = int(geo.integers(4))
    gap = geo.uniform(0.3, 1.2)
    n_w = _NORMALS[w_side]
    if w_side in (0, 1):
        x = cx - n_w[0] * (sx / 2 + gap)
        boxes.append(
            ([min(x, x - n_w[0] * 0.05), -half, 0.0], [max(x, x - n_w[0] * 0.05), half, 1.2])
        )
    else:
        y = cy - n_w[1] * (sy / 2 + gap)
        boxes.append(
            ([-half, min(y, y - n_w[1] * 0.05), 0.0], [half, max(y, y - n_w[1] * 0.05), 1.2])
        )
    return _finish(seed, n_points, boxes, target, _approach(geo, n_in), n_in, half, geo, family)


def _table_edge(seed, n_points, geo):
    return _table_scene(seed, n_points, geo, "table_edge", corner=False)


def _table_corner(seed, n_points, geo):
    return _table_scene(seed, n_points, geo, "table_corner", corner=True)


def _narrow_gap(seed, n_points, geo):
    """Table (x in [cx - sx/2, cx + sx/2]) against a wall behind it (+y); two cabinets in front
    (-y side) leave a gap of 0.6-0.8 m centred within 10 cm of the target's x."""
    half = 2.2
    sx, sy = geo.uniform(0.8, 1.4), geo.uniform(0.5, 0.8)
    h = geo.uniform(0.40, 0.60)
    cx, cy = 0.0, 0.0
    boxes = _table(cx, cy, sx, sy, h)
    boxes.append(([-half, cy + sy / 2, 0.0], [half, cy + sy / 2 + 0.05, 1.2]))  # the wall
    target, n_in = _edge_target(
        geo, cx, cy, sx, sy, h, 2, geo.uniform(0.04, 0.15), geo.uniform(-0.5, 0.5)
    )
    gap = geo.uniform(0.6, 0.8)
    gx = target[0] + geo.uniform(-0.1, 0.1)
    front = cy - sy / 2 - geo.uniform(0.05, 0.25)  # cabinets' back faces
    depth = geo.uniform(0.4, 0.6)
    hc = geo.uniform(0.7, 1.0)
    boxes.append(([gx - gap / 2 - 0.8, front - depth, 0.0], [gx - gap / 2, front, hc]))
    boxes.append(([gx + gap / 2, front - depth, 0.0], [gx + gap / 2 + 0.8, front, hc]))
    return _finish(
        seed, n_points, boxes, target, _approach(geo, n_in), n_in, half, geo, "narrow_gap"
    )


def _shelf(seed, n_points, geo):
    """An open shelf against a wall (+y); boards every 0.25-0.35 m from 0.05 m up to 1.0-1.8 m;
    the target on the board nearest a height of 0.30-0.60 m."""
    half = 2.2
    w, d = geo.uniform(0.6, 1.2), geo.uniform(0.30, 0.40)
    top = geo.uniform(1.0, 1.8)
    pitch = geo.uniform(0.25, 0.35)
    cx, y0 = 0.0, 0.0  # front edge at y0, back at y0 + d
    boards = np.arange(0.05, top + 1e-9, pitch)
    boxes = [([-half, y0 + d, 0.0], [half, y0 + d + 0.05, 2.0])]  # the wall
    for z in boards:
        boxes.append(([cx - w / 2, y0, z - 0.02], [cx + w / 2, y0 + d, z]))
    for sx in (-1, 1):
        x = cx + sx * w / 2
        boxes.append(([min(x, x + sx * 0.02), y0, 0.0], [max(x, x + sx * 0.02), y0 + d, top]))
    want = geo.uniform(0.30, 0.60)
    levels = boards[(boards >= 0.30 - 1e-9) & (boards <= 0.60 + 1e-9)]  # 0.05 + pitch is one
    z = float(levels[int(np.argmin(np.abs(levels - want)))])
    inset = geo.uniform(0.05, 0.15)
    target = np.array([cx + geo.uniform(-1, 1) * (w / 2 - 0.1), y0 + inset, z + OBJECT_HALF[2]])
    n_in = np.array([0.0, 1.0])
    return _finish(seed, n_points, boxes, target, _approach(geo, n_in), n_in, half, geo, "shelf")


def _chairs(seed, n_points, geo):
    half = 2.2
    sx, sy = geo.uniform(0.8, 1.4), geo.uniform(0.6, 0.9)
    h = geo.uniform(0.40, 0.72)
    cx, cy = 0.0, 0.0
    boxes = _table(cx, cy, sx, sy, h)
    edge = int(geo.integers(4))
    target, n_in = _edge_target(geo, cx, cy, sx, sy, h, edge, geo.uniform(0.04, 0.18))
    for k in geo.choice(4, size=int(geo.integers(2, 5)), replace=False):
        n_s = _NORMALS[int(k)]
        out = geo.uniform(-0.15, 0.45) + 0.225  # pushed in (under the top) .. pulled out
        along = geo.uniform(-0.3, 0.3)
        if int(k) in (0, 1):
            c = np.array([cx - n_s[0] * (sx / 2 + out), cy + along * sy])
        else:
            c = np.array([cx + along * sx, cy - n_s[1] * (sy / 2 + out)])
        boxes += _chair(c[0], c[1], n_s, geo)
    boxes += [_walls(half)[int(geo.integers(4))]]
    return _finish(seed, n_points, boxes, target, _approach(geo, n_in), n_in, half, geo, "chairs")
