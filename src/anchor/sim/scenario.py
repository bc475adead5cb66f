"""Household scenarios: rooms, regions, walls, furniture, objects, containers, the robot's start.

A scenario is a frozen :class:`Scenario` built from a YAML/JSON file (validated with pydantic;
errors name the path of the bad field, e.g. ``objects[2].size: ...``), one of the built-ins
(``"lab"``, ``"home_office"``, shipped as package data) or :func:`generate_scenario` (seeded
procedural layouts). World frame: z up, metres, radians.

File layout (YAML)::

    name: lab
    rooms:      [{id: lab, box: [x0, y0, x1, y1]}]
    regions:    [{id: bench_area, room: lab, box: [x0, y0, x1, y1]}]
    walls:      [{id: w_south, start: [x, y], end: [x, y], thickness: 0.1, height: 2.0}]
    furniture:  [{id: table_1, kind: table, center: [x, y], yaw: 0, size: [sx, sy, top_z],
                  levels: [z, ...]}]        # shelves: board heights; others: [top_z]
    objects:    [{id: orange_1, category: orange, support: table_1, xy: [x, y], level: 0}]
    containers: [{id: bowl_1, category: bowl, support: table_2, xy: [x, y]}]
    robot_start: [x, y, theta]

Furniture is modelled as solid blocks from the floor to its top (tables and desks have no legs),
shelves as a solid cabinet up to their first level with open boards above, so the lidar, the depth
camera and the collision model agree. Objects without ``support`` stand on the floor.

Heights matter: the X5 on a standing Go2 has its arm base 0.35 m above the floor, over the chassis
centre, and the 0.40 m footprint (plus margin) keeps every target at least ~0.53 m out, where the
fitted high-manipulability shell (mu >= 0.3) ends near 0.55-0.6 m above the floor. Work surfaces
are therefore 0.38-0.45 m (upper shelf boards at 0.75 m stay out of reach); "arrived but
inoperable" still arises from geometry: a target deep on a table top, or a naive endpoint too far
away or at the wrong heading, leaves it outside the operable region.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from anchor.config import clip, parse_text, read_text, validation_problems
from anchor.errors import AnchorConfigError, AnchorValueError
from anchor.geometry import Box2, FloatArray, Pose2

__all__ = [
    "CATEGORIES",
    "Category",
    "Furniture",
    "Region",
    "Room",
    "Scenario",
    "SceneObject",
    "Wall",
    "builtin_scenarios",
    "generate_scenario",
    "load_scenario",
]

ShapeName = Literal["sphere", "cylinder", "box", "open_cylinder", "open_box"]


@dataclass(frozen=True)
class Category:
    """Default geometry and appearance of an object category."""

    name: str
    """Category name, also the default query phrase (``"orange"``)."""
    shape: ShapeName
    """Primitive: ``sphere``, ``cylinder`` (vertical), ``box``; containers are open-topped."""
    size: tuple[float, float, float]
    """Full extents (x, y, z) [m]; spheres and cylinders use x as the diameter."""
    color: str
    """Default colour word (matches adjectives in queries such as ``"red mug"``)."""
    container: bool = False
    """Whether items can be placed in it."""
    synonyms: tuple[str, ...] = ()
    """Other nouns a query may use for it."""


CATEGORIES: Mapping[str, Category] = {
    c.name: c
    for c in (
        Category("orange", "sphere", (0.076, 0.076, 0.076), "orange"),
        Category("apple", "sphere", (0.074, 0.074, 0.074), "red"),
        Category("mug", "cylinder", (0.082, 0.082, 0.095), "white", synonyms=("coffee mug",)),
        Category("cup", "cylinder", (0.072, 0.072, 0.09), "white", synonyms=("paper cup",)),
        Category("bottle", "cylinder", (0.066, 0.066, 0.22), "blue", synonyms=("water bottle",)),
        Category("can", "cylinder", (0.066, 0.066, 0.12), "red", synonyms=("soda can",)),
        Category("block", "box", (0.05, 0.05, 0.05), "green", synonyms=("cube", "toy block")),
        Category("bowl", "open_cylinder", (0.18, 0.18, 0.07), "white", container=True),
        Category("basket", "open_box", (0.32, 0.24, 0.14), "brown", container=True),
        Category("box", "open_box", (0.28, 0.20, 0.12), "brown", container=True),
    )
}
"""Built-in object categories (>= 5 item categories with different geometries, 3 containers)."""

FURNITURE_KINDS = ("table", "desk", "counter", "shelf", "cabinet", "sofa", "bed")


@dataclass(frozen=True)
class Room:
    """A room: an axis-aligned floor box."""

    id: str
    """Room name."""
    box: Box2
    """Floor extent [m], world frame."""


@dataclass(frozen=True)
class Region:
    """A region inside a room (a furniture group), for the scene graph's room -> region level."""

    id: str
    """Region name."""
    room: str
    """Id of the room it is in."""
    box: Box2
    """Floor extent [m], world frame."""


@dataclass(frozen=True, eq=False)
class Wall:
    """A straight wall segment (doors are gaps between segments)."""

    id: str
    """Wall name."""
    start: FloatArray
    """Start of the centre line ``(2,)`` [m]."""
    end: FloatArray
    """End of the centre line ``(2,)`` [m]."""
    thickness: float
    """Thickness [m]."""
    height: float
    """Height [m]."""


@dataclass(frozen=True, eq=False)
class Furniture:
    """A piece of furniture: a yawed block with one or more support surfaces."""

    id: str
    """Furniture name."""
    kind: str
    """``table``, ``desk``, ``counter``, ``shelf``, ``cabinet``, ``sofa`` or ``bed``."""
    center: FloatArray
    """Footprint centre ``(2,)`` [m], world frame."""
    yaw: float
    """Rotation of the footprint about +z [rad]."""
    size: FloatArray
    """Extents (length along its x, depth along its y, total height) ``(3,)`` [m]."""
    levels: tuple[float, ...]
    """Heights of the support surfaces [m], ascending (shelf boards; the top for the rest)."""
    region: str | None = None
    """Id of the region it belongs to."""

    def contains_xy(self, xy: FloatArray, margin: float = 0.0) -> bool:
        """Whether the floor point ``xy`` lies on the footprint shrunk by ``margin`` [m]."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        d = np.asarray(xy, dtype=np.float64) - self.center
        local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
        return bool(np.all(np.abs(local) <= 0.5 * self.size[:2] - margin))


@dataclass(frozen=True, eq=False)
class SceneObject:
    """An item or a container placed in the scene."""

    id: str
    """Object id, PDDL-safe (``orange_1``)."""
    category: str
    """Key into :data:`CATEGORIES`."""
    position: FloatArray
    """Bottom-centre ``(3,)`` [m], world frame."""
    yaw: float
    """Rotation about +z [rad]."""
    size: FloatArray
    """Full extents ``(3,)`` [m] (diameter first for round shapes)."""
    color: str
    """Colour word."""
    support: str | None = None
    """Id of the furniture it stands on (``None`` = the floor)."""

    @property
    def spec(self) -> Category:
        """The category's defaults."""
        return CATEGORIES[self.category]

    @property
    def is_container(self) -> bool:
        """Whether it is a container."""
        return CATEGORIES[self.category].container


@dataclass(frozen=True, eq=False)
class Scenario:
    """A complete household layout."""

    name: str
    """Scenario name."""
    rooms: tuple[Room, ...]
    """Rooms."""
    regions: tuple[Region, ...]
    """Regions (furniture groups) inside rooms."""
    walls: tuple[Wall, ...]
    """Wall segments."""
    furniture: tuple[Furniture, ...]
    """Furniture."""
    objects: tuple[SceneObject, ...]
    """Graspable items."""
    containers: tuple[SceneObject, ...]
    """Containers."""
    robot_start: Pose2
    """Default chassis start pose, world frame."""

    @property
    def bounds(self) -> Box2:
        """The box around all rooms [m]."""
        lo = np.min([r.box.lo for r in self.rooms], axis=0)
        hi = np.max([r.box.hi for r in self.rooms], axis=0)
        return Box2(lo, hi)

    def item(self, object_id: str) -> SceneObject:
        """The item or container with ``object_id``."""
        for obj in (*self.objects, *self.containers):
            if obj.id == object_id:
                return obj
        raise AnchorValueError(
            f"scenario {self.name!r} has no object {object_id!r}; known: "
            f"{sorted(o.id for o in (*self.objects, *self.containers))}"
        )

    def furniture_by_id(self, furniture_id: str) -> Furniture:
        """The furniture with ``furniture_id``."""
        for f in self.furniture:
            if f.id == furniture_id:
                return f
        raise AnchorValueError(
            f"scenario {self.name!r} has no furniture {furniture_id!r}; known: "
            f"{sorted(f.id for f in self.furniture)}"
        )

    def room_of(self, xy: FloatArray) -> str | None:
        """Id of the room containing the floor point ``xy`` (``None`` outside every room)."""
        p = np.asarray(xy, dtype=np.float64).reshape(1, 2)
        for room in self.rooms:
            if bool(room.box.contains(p)[0]):
                return room.id
        return None

    def with_start(self, start: Pose2) -> Scenario:
        """A copy with another robot start pose."""
        return replace(self, robot_start=start)


# ----------------------------------------------------------------------------------------------
# schema (pydantic) -> dataclasses


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


Vec2 = tuple[float, float]
Box4 = tuple[float, float, float, float]


class _RoomM(_Strict):
    id: str = Field(pattern=r"^[a-z][a-z0-9_\-]*$")
    box: Box4


class _RegionM(_Strict):
    id: str = Field(pattern=r"^[a-z][a-z0-9_\-]*$")
    room: str
    box: Box4


class _WallM(_Strict):
    id: str
    start: Vec2
    end: Vec2
    thickness: float = Field(default=0.1, gt=0.0, le=1.0)
    height: float = Field(default=2.0, gt=0.0, le=5.0)


class _FurnitureM(_Strict):
    id: str = Field(pattern=r"^[a-z][a-z0-9_\-]*$")
    kind: Literal["table", "desk", "counter", "shelf", "cabinet", "sofa", "bed"]
    center: Vec2
    yaw: float = 0.0
    size: tuple[float, float, float]
    levels: list[float] | None = None
    region: str | None = None


class _ObjectM(_Strict):
    id: str = Field(pattern=r"^[a-z][a-z0-9_\-]*$")
    category: str
    support: str | None = None
    xy: Vec2
    level: int = Field(default=-1, ge=-1)
    yaw: float = 0.0
    size: tuple[float, float, float] | None = None
    color: str | None = None


class _ScenarioM(_Strict):
    name: str
    rooms: list[_RoomM] = Field(min_length=1)
    regions: list[_RegionM] = []
    walls: list[_WallM] = []
    furniture: list[_FurnitureM] = []
    objects: list[_ObjectM] = Field(min_length=1)
    containers: list[_ObjectM] = Field(min_length=1)
    robot_start: tuple[float, float, float]


def _loc(loc: Sequence[int | str]) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "<root>"


def _fail(where: str, msg: str) -> AnchorConfigError:
    return AnchorConfigError(f"invalid scenario: {clip(where, 80)}: {clip(msg, 400)}")


def _box2(values: Sequence[float], where: str) -> Box2:
    x0, y0, x1, y1 = (float(v) for v in values)
    if not all(math.isfinite(v) for v in (x0, y0, x1, y1)) or x1 <= x0 or y1 <= y0:
        raise _fail(where, f"box must be [x0, y0, x1, y1] with x0 < x1, y0 < y1, got {values}")
    return Box2(np.array([x0, y0]), np.array([x1, y1]))


def _positive_size(size: Sequence[float], where: str) -> FloatArray:
    arr = np.asarray(size, dtype=np.float64)
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise _fail(where, f"every extent must be a finite number > 0 [m], got {list(size)}")
    return arr


def scenario_from_mapping(data: Mapping[str, Any], source: str = "<mapping>") -> Scenario:
    """Validate a mapping (the parsed YAML/JSON) into a :class:`Scenario`.

    Raises:
        AnchorConfigError: Naming the path of the first bad field, e.g. ``objects[2].size``.
    """
    if not isinstance(data, Mapping):
        raise AnchorConfigError(
            f"scenario {clip(source, 200)} must hold a mapping, got {type(data).__name__}"
        )
    try:
        model = _ScenarioM.model_validate(dict(data))
    except ValidationError as exc:
        raise AnchorConfigError(
            f"invalid scenario {clip(source, 200)}: {validation_problems(exc, loc=_loc)}"
        ) from None
    ids: set[str] = set()

    def unique(kind: str, i: int, name: str) -> None:
        if name in ids:
            raise _fail(f"{kind}[{i}].id", f"duplicate id {name!r}")
        ids.add(name)

    rooms = []
    for i, r in enumerate(model.rooms):
        unique("rooms", i, r.id)
        rooms.append(Room(r.id, _box2(r.box, f"rooms[{i}].box")))
    room_ids = {r.id for r in rooms}
    regions = []
    for i, g in enumerate(model.regions):
        unique("regions", i, g.id)
        if g.room not in room_ids:
            raise _fail(f"regions[{i}].room", f"unknown room {g.room!r}; known: {sorted(room_ids)}")
        regions.append(Region(g.id, g.room, _box2(g.box, f"regions[{i}].box")))
    region_ids = {g.id for g in regions}
    walls = []
    for i, w in enumerate(model.walls):
        start, end = np.asarray(w.start, dtype=np.float64), np.asarray(w.end, dtype=np.float64)
        if not (np.all(np.isfinite(start)) and np.all(np.isfinite(end))) or np.allclose(start, end):
            raise _fail(f"walls[{i}]", f"start and end must differ, got {w.start} and {w.end}")
        walls.append(Wall(w.id, start, end, w.thickness, w.height))
    furniture: dict[str, Furniture] = {}
    for i, f in enumerate(model.furniture):
        unique("furniture", i, f.id)
        size = _positive_size(f.size, f"furniture[{i}].size")
        levels = tuple(float(v) for v in (f.levels if f.levels else [size[2]]))
        if list(levels) != sorted(levels) or levels[0] <= 0.0 or levels[-1] > size[2] + 1e-9:
            raise _fail(
                f"furniture[{i}].levels",
                f"levels must ascend within (0, height={size[2]}], got {list(levels)}",
            )
        if f.region is not None and f.region not in region_ids:
            raise _fail(
                f"furniture[{i}].region",
                f"unknown region {f.region!r}; known: {sorted(region_ids)}",
            )
        furniture[f.id] = Furniture(
            f.id, f.kind, np.asarray(f.center, dtype=np.float64), f.yaw, size, levels, f.region
        )

    def place(kind: str, i: int, o: _ObjectM, want_container: bool) -> SceneObject:
        where = f"{kind}[{i}]"
        unique(kind, i, o.id)
        cat = CATEGORIES.get(o.category)
        if cat is None or cat.container != want_container:
            valid = sorted(n for n, c in CATEGORIES.items() if c.container == want_container)
            raise _fail(f"{where}.category", f"unknown category {o.category!r}; valid: {valid}")
        size = _positive_size(o.size if o.size is not None else cat.size, f"{where}.size")
        if size[0] > 0.6 or size[1] > 0.6 or size[2] > 0.6:
            raise _fail(
                f"{where}.size", f"objects must be at most 0.6 m per side, got {list(size)}"
            )
        xy = np.asarray(o.xy, dtype=np.float64)
        z = 0.0
        if o.support is not None:
            support = furniture.get(o.support)
            if support is None:
                raise _fail(
                    f"{where}.support",
                    f"unknown furniture {o.support!r}; known: {sorted(furniture)}",
                )
            if not support.contains_xy(xy, margin=0.5 * min(size[0], size[1]) * 0.5):
                raise _fail(f"{where}.xy", f"{list(o.xy)} is not on the top of {o.support!r}")
            level = o.level if o.level >= 0 else len(support.levels) - 1
            if level >= len(support.levels):
                raise _fail(
                    f"{where}.level",
                    f"{o.support!r} has {len(support.levels)} level(s), got {o.level}",
                )
            z = support.levels[level]
        return SceneObject(
            o.id,
            o.category,
            np.array([xy[0], xy[1], z]),
            o.yaw,
            size,
            o.color or cat.color,
            o.support,
        )

    objects = tuple(place("objects", i, o, False) for i, o in enumerate(model.objects))
    containers = tuple(place("containers", i, o, True) for i, o in enumerate(model.containers))
    start_pose = Pose2(*model.robot_start)
    scenario = Scenario(
        model.name,
        tuple(rooms),
        tuple(regions),
        tuple(walls),
        tuple(furniture.values()),
        objects,
        containers,
        start_pose,
    )
    if scenario.room_of(start_pose.xy) is None:
        raise _fail("robot_start", f"{list(model.robot_start)} is outside every room")
    return scenario


def scenario_to_mapping(scenario: Scenario) -> dict[str, Any]:
    """The YAML/JSON-ready mapping of ``scenario`` (inverse of :func:`scenario_from_mapping`)."""

    def obj(o: SceneObject) -> dict[str, Any]:
        out: dict[str, Any] = {
            "id": o.id,
            "category": o.category,
            "xy": [float(o.position[0]), float(o.position[1])],
            "yaw": float(o.yaw),
            "size": [float(v) for v in o.size],
            "color": o.color,
        }
        if o.support is not None:
            out["support"] = o.support
            levels = next(f.levels for f in scenario.furniture if f.id == o.support)
            out["level"] = int(np.argmin([abs(v - o.position[2]) for v in levels]))
        return out

    return {
        "name": scenario.name,
        "rooms": [
            {"id": r.id, "box": [*r.box.lo.tolist(), *r.box.hi.tolist()]} for r in scenario.rooms
        ],
        "regions": [
            {"id": g.id, "room": g.room, "box": [*g.box.lo.tolist(), *g.box.hi.tolist()]}
            for g in scenario.regions
        ],
        "walls": [
            {
                "id": w.id,
                "start": w.start.tolist(),
                "end": w.end.tolist(),
                "thickness": w.thickness,
                "height": w.height,
            }
            for w in scenario.walls
        ],
        "furniture": [
            {
                "id": f.id,
                "kind": f.kind,
                "center": f.center.tolist(),
                "yaw": f.yaw,
                "size": f.size.tolist(),
                "levels": list(f.levels),
                **({"region": f.region} if f.region else {}),
            }
            for f in scenario.furniture
        ],
        "objects": [obj(o) for o in scenario.objects],
        "containers": [obj(o) for o in scenario.containers],
        "robot_start": scenario.robot_start.as_array().tolist(),
    }


def builtin_scenarios() -> tuple[str, ...]:
    """Names of the shipped scenarios."""
    return ("home_office", "lab")


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a built-in scenario by name (``"lab"``, ``"home_office"``) or a YAML/JSON file.

    Raises:
        AnchorConfigError: Unknown name, unreadable file, or a schema error naming the bad field.
    """
    name = str(name_or_path)
    if name in builtin_scenarios():
        text = (
            resources.files("anchor.sim")
            .joinpath("scenarios", f"{name}.yaml")
            .read_text(encoding="utf-8")
        )
        data = parse_text(text, json_format=False, source=f"builtin scenario {name!r}")
        return scenario_from_mapping(data, f"builtin {name!r}")
    path = Path(name)
    if not path.exists():
        raise AnchorConfigError(
            f"no scenario {name!r}: not a built-in ({', '.join(builtin_scenarios())}) and no such "
            "file"
        )
    text = read_text(path, "scenario")
    data = parse_text(text, json_format=path.suffix == ".json", source=clip(str(path), 200))
    if not isinstance(data, dict):
        raise AnchorConfigError(
            f"scenario {clip(str(path), 200)} must hold a mapping, got {type(data).__name__}"
        )
    return scenario_from_mapping(data, str(path))


# ----------------------------------------------------------------------------------------------
# procedural layouts

_ITEM_CATS = ("orange", "apple", "mug", "cup", "bottle", "can", "block")
_CONTAINER_CATS = ("bowl", "basket", "box")


def generate_scenario(
    seed: int,
    *,
    n_rooms: int = 2,
    n_objects: int = 6,
    n_containers: int = 2,
    room_size_m: tuple[float, float] = (4.0, 5.0),
) -> Scenario:
    """A seeded procedural layout: rooms in a row joined by doors, furniture along the walls.

    Args:
        seed: Random seed; the same seed gives the same layout.
        n_rooms: Number of rooms (1 ... 4).
        n_objects: Number of items (>= 1), drawn from seven categories; every item category of
            the first five (orange, apple, mug, cup, bottle) appears before repeats.
        n_containers: Number of containers (>= 1).
        room_size_m: Range of room side lengths [m].

    Returns:
        A validated :class:`Scenario` named ``"procedural_<seed>"``.
    """
    if not 1 <= n_rooms <= 4:
        raise AnchorValueError(f"n_rooms must be in 1 ... 4, got {n_rooms}")
    if n_objects < 1 or n_containers < 1:
        raise AnchorValueError(
            f"need n_objects >= 1 and n_containers >= 1, got {n_objects}, {n_containers}"
        )
    lo_size, hi_size = room_size_m
    if not 3.0 <= lo_size <= hi_size <= 10.0:
        raise AnchorValueError(f"room_size_m must satisfy 3 <= lo <= hi <= 10, got {room_size_m}")
    rng = np.random.default_rng(seed)
    depth = float(rng.uniform(lo_size, hi_size))
    rooms: list[dict[str, Any]] = []
    regions: list[dict[str, Any]] = []
    walls: list[dict[str, Any]] = []
    furniture: list[dict[str, Any]] = []
    x = 0.0
    door_w = 1.1
    for r in range(n_rooms):
        width = float(rng.uniform(lo_size, hi_size))
        rid = f"room_{r}"
        rooms.append({"id": rid, "box": [x, 0.0, x + width, depth]})
        walls.append({"id": f"{rid}_s", "start": [x, 0.0], "end": [x + width, 0.0]})
        walls.append({"id": f"{rid}_n", "start": [x, depth], "end": [x + width, depth]})
        if r == 0:
            walls.append({"id": f"{rid}_w", "start": [x, 0.0], "end": [x, depth]})
        # east wall with a door (the last room's east wall is closed)
        if r == n_rooms - 1:
            walls.append({"id": f"{rid}_e", "start": [x + width, 0.0], "end": [x + width, depth]})
        else:
            door_y = float(rng.uniform(1.0, depth - 1.0 - door_w))
            walls.append({"id": f"{rid}_e0", "start": [x + width, 0.0], "end": [x + width, door_y]})
            walls.append(
                {
                    "id": f"{rid}_e1",
                    "start": [x + width, door_y + door_w],
                    "end": [x + width, depth],
                }
            )
        # two furniture pieces per room: one against the north wall, one against the south wall
        for k, (wall_y, sign) in enumerate(((depth, -1.0), (0.0, 1.0))):
            kind = str(rng.choice(["table", "desk", "counter", "shelf"]))
            length = float(rng.uniform(1.0, min(1.8, width - 1.5)))
            fdepth = 0.4 if kind == "shelf" else float(rng.uniform(0.55, 0.8))
            # work surfaces as in the built-in scenes (see the module docstring); counters may
            # stand a little higher, at the edge of the operable region
            top = float(rng.uniform(0.38, 0.45 if kind != "counter" else 0.55))
            height = 1.1 if kind == "shelf" else top
            levels = [0.4, 0.75] if kind == "shelf" else None
            cx = float(rng.uniform(x + 0.6 + length / 2, x + width - 0.6 - length / 2))
            cy = wall_y + sign * (0.06 + fdepth / 2)
            gid = f"{rid}_area_{k}"
            regions.append(
                {
                    "id": gid,
                    "room": rid,
                    "box": [
                        cx - length / 2 - 0.5,
                        min(cy, cy - sign * (fdepth / 2 + 1.0)) - (fdepth / 2 if sign > 0 else 0),
                        cx + length / 2 + 0.5,
                        max(cy, cy - sign * (fdepth / 2 + 1.0)) + (fdepth / 2 if sign < 0 else 0),
                    ],
                }
            )
            item: dict[str, Any] = {
                "id": f"{kind}_{r}_{k}",
                "kind": kind,
                "center": [cx, cy],
                "yaw": 0.0 if sign < 0 else math.pi,
                "size": [length, fdepth, height],
                "region": gid,
            }
            if levels:
                item["levels"] = levels
            furniture.append(item)
        x += width
    # clip region boxes to their rooms
    for g in regions:
        room = next(r for r in rooms if r["id"] == g["room"])
        b, rb = g["box"], room["box"]
        g["box"] = [max(b[0], rb[0]), max(b[1], rb[1]), min(b[2], rb[2]), min(b[3], rb[3])]
    # objects and containers on furniture tops, kept apart
    placed: list[tuple[float, float, float]] = []

    def spot(radius: float) -> tuple[dict[str, Any], float, float, int]:
        for _ in range(200):
            f = furniture[int(rng.integers(len(furniture)))]
            length, fdepth, _h = f["size"]
            n_levels = len(f.get("levels") or [0])
            lx = float(rng.uniform(-length / 2 + radius + 0.03, length / 2 - radius - 0.03))
            # items sit near the front edge (local -y, facing the room) to be reachable
            ly = -max(0.0, fdepth / 2 - radius - float(rng.uniform(0.02, 0.06)))
            c, s = math.cos(f["yaw"]), math.sin(f["yaw"])
            px = f["center"][0] + c * lx - s * ly
            py = f["center"][1] + s * lx + c * ly
            if all(math.hypot(px - qx, py - qy) > radius + qr + 0.05 for qx, qy, qr in placed):
                placed.append((px, py, radius))
                return f, px, py, int(rng.integers(n_levels))
        raise AnchorValueError(f"could not place {n_objects + n_containers} objects; use fewer")

    objects: list[dict[str, Any]] = []
    containers: list[dict[str, Any]] = []
    cats = list(_ITEM_CATS[:5]) + [
        str(rng.choice(_ITEM_CATS)) for _ in range(max(0, n_objects - 5))
    ]
    rng.shuffle(cats)
    counts: dict[str, int] = {}
    for cat in cats[:n_objects]:
        counts[cat] = counts.get(cat, 0) + 1
        f, px, py, level = spot(0.5 * max(CATEGORIES[cat].size[:2]))
        objects.append(
            {
                "id": f"{cat}_{counts[cat]}",
                "category": cat,
                "support": f["id"],
                "xy": [px, py],
                "level": level,
            }
        )
    for j in range(n_containers):
        cat = _CONTAINER_CATS[j % len(_CONTAINER_CATS)] if j else "bowl"
        counts[cat] = counts.get(cat, 0) + 1
        f, px, py, _level = spot(0.5 * max(CATEGORIES[cat].size[:2]))
        n_levels = len(f.get("levels") or [0])
        containers.append(
            {
                "id": f"{cat}_{counts[cat]}",
                "category": cat,
                "support": f["id"],
                "xy": [px, py],
                "level": n_levels - 1,
            }
        )
    start_room = rooms[0]["box"]
    data = {
        "name": f"procedural_{seed}",
        "rooms": rooms,
        "regions": regions,
        "walls": walls,
        "furniture": furniture,
        "objects": objects,
        "containers": containers,
        "robot_start": [
            0.5 * (start_room[0] + start_room[2]),
            0.5 * (start_room[1] + start_room[3]),
            float(rng.uniform(-math.pi, math.pi)),
        ],
    }
    return scenario_from_mapping(data, f"generate_scenario(seed={seed})")
