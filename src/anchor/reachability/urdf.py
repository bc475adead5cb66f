"""URDF and SRDF text for :class:`~anchor.reachability.kinematics.ArmModel`.

What the kinematics needs from a robot description beyond pinocchio's parser: where the
``package://`` meshes live, which joints mimic others (gripper fingers), which link pairs an SRDF
disables, and the rotation that turns a TCP frame's approach axis into anchor's +x.

``package://NAME/rest`` is looked up, in order, under: the directories the caller passes
(``package_dirs=`` / ``anchor fit-shell --package-dir``), the URDF's own directory and its
ancestors (a URDF inside ``NAME/urdf/`` finds ``NAME``), every entry of ``ROS_PACKAGE_PATH``,
``share/`` of every entry of ``AMENT_PREFIX_PATH``, the ``cmeel.prefix/share`` directories of
installed description wheels (example-robot-data), and the parent of an importable Python
package ``NAME``. The first directory that holds the file wins.

Text is parsed with :mod:`xml.etree.ElementTree` (no entity expansion beyond XML's own, no code).
"""

from __future__ import annotations

import importlib.util
import math
import os
import sys
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from anchor.errors import AnchorValueError
from anchor.geometry import FloatArray

__all__ = [
    "Mimic",
    "UrdfText",
    "approach_rotation",
    "package_search_dirs",
    "resolve_package_uri",
    "srdf_disabled_pairs",
]

_MAX_TEXT_CHARS = 50_000_000
"""Longest URDF/SRDF accepted [characters] (the PR2's URDF is 0.2 MB)."""


@dataclass(frozen=True, slots=True)
class Mimic:
    """A URDF ``<mimic>``: ``q_joint = multiplier * q_master + offset``."""

    joint: str
    """The mimicking joint."""
    master: str
    """The joint it follows."""
    multiplier: float
    """Gain (dimensionless)."""
    offset: float
    """Offset [rad or m]."""


def _parse_xml(text: str, what: str) -> ET.Element:
    if len(text) > _MAX_TEXT_CHARS:
        raise AnchorValueError(f"{what} is {len(text)} characters; at most {_MAX_TEXT_CHARS}")
    if "<!ENTITY" in text:
        raise AnchorValueError(f"{what} declares XML entities; remove the <!ENTITY ...> lines")
    try:
        return ET.fromstring(text)
    except ET.ParseError as exc:
        raise AnchorValueError(f"{what} is not well-formed XML: {exc}") from exc


@dataclass(frozen=True, slots=True)
class UrdfText:
    """A URDF's XML with what :class:`ArmModel` reads from it besides pinocchio."""

    xml: str
    """The URDF document."""
    path: Path | None
    """The file it was read from (``None`` for a ``robot_description`` string)."""
    mimics: tuple[Mimic, ...]
    """Mimic joints, in document order."""
    collision_uris: tuple[str, ...]
    """``filename`` of every collision mesh, in document order."""

    @classmethod
    def from_file(cls, path: str | Path) -> UrdfText:
        """Read a URDF file.

        Raises:
            AnchorValueError: Missing, unreadable or malformed file.
        """
        urdf = Path(path)
        if not urdf.is_file():
            raise AnchorValueError(f"URDF file not found: {urdf}; pass the path of a .urdf file")
        try:
            text = urdf.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise AnchorValueError(f"cannot read URDF {urdf}: {exc}") from exc
        return cls._parse(text, urdf.resolve())

    @classmethod
    def from_string(cls, xml: str) -> UrdfText:
        """Parse a URDF document (e.g. a ROS ``robot_description`` parameter).

        Raises:
            AnchorValueError: Malformed XML or a root other than ``<robot>``.
        """
        if not isinstance(xml, str) or not xml.strip():
            raise AnchorValueError("robot_description must be a non-empty URDF XML string")
        return cls._parse(xml, None)

    @classmethod
    def _parse(cls, text: str, path: Path | None) -> UrdfText:
        what = f"URDF {path}" if path else "URDF string"
        root = _parse_xml(text, what)
        if root.tag != "robot":
            raise AnchorValueError(f"{what}: root element is <{root.tag}>, expected <robot>")
        mimics = []
        for joint in root.iter("joint"):
            m = joint.find("mimic")
            if m is None:
                continue
            name, master = joint.get("name"), m.get("joint")
            if not name or not master:
                raise AnchorValueError(f"{what}: a <mimic> needs a joint name and a master joint")
            try:
                mult = float(m.get("multiplier", "1"))
                off = float(m.get("offset", "0"))
            except ValueError as exc:
                raise AnchorValueError(f"{what}: mimic of joint {name!r}: {exc}") from exc
            if not (math.isfinite(mult) and math.isfinite(off)):
                raise AnchorValueError(f"{what}: mimic of joint {name!r} has non-finite numbers")
            mimics.append(Mimic(name, master, mult, off))
        uris = []
        for coll in root.iter("collision"):
            for mesh in coll.iter("mesh"):
                fn = mesh.get("filename")
                if fn:
                    uris.append(fn)
        return cls(text, path, tuple(mimics), tuple(uris))

    def check_meshes(self, package_dirs: Sequence[str | Path]) -> list[str]:
        """The search directories for ``package://`` URIs, after checking every collision mesh.

        Args:
            package_dirs: Directories given by the caller (searched first).

        Returns:
            The directories to hand to pinocchio, as strings.

        Raises:
            AnchorValueError: A collision mesh that is not found; the message lists the places
                searched and names ``package_dirs`` / ``--package-dir``.
        """
        dirs = package_search_dirs(self.path, package_dirs)
        for uri in self.collision_uris:
            if uri.startswith("package://"):
                if resolve_package_uri(uri, dirs) is None:
                    shown = ", ".join(str(d) for d in dirs[:8]) + (" ..." if len(dirs) > 8 else "")
                    raise AnchorValueError(
                        f"collision mesh {uri} not found (searched {shown or 'nothing'}); pass "
                        "the directory that contains the package "
                        f"{uri[len('package://') :].split('/', 1)[0]!r} as "
                        "package_dirs=[...] (anchor fit-shell --package-dir DIR), add it to "
                        "ROS_PACKAGE_PATH, or load kinematics only (check_collisions=False)"
                    )
            elif uri.startswith("file://"):
                if not Path(uri[len("file://") :]).is_file():
                    raise AnchorValueError(f"collision mesh {uri} not found")
            elif (
                self.path is not None
                and not (self.path.parent / uri).is_file()
                and not Path(uri).is_file()
            ):
                raise AnchorValueError(
                    f"collision mesh {uri!r} not found next to {self.path}; fix the path "
                    "or load kinematics only (check_collisions=False)"
                )
        return [str(d) for d in dirs]


def package_search_dirs(
    urdf_path: Path | None, package_dirs: Sequence[str | Path] = ()
) -> list[Path]:
    """Candidate parents of ``package://`` packages, in search order (see the module docstring).

    Every returned directory ``D`` is used as ``D / NAME / rest``; a listed directory that is
    itself a package ``NAME`` is covered by also listing its parent.
    """
    out: list[Path] = []

    def add(d: Path) -> None:
        if d.is_dir() and d not in out:
            out.append(d)

    def add_with_parent(d: Path) -> None:
        add(d)
        add(d.parent)

    for d in package_dirs:
        add_with_parent(Path(d).expanduser().resolve())
    if urdf_path is not None:
        for d in urdf_path.resolve().parents:
            add(d)
    for entry in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if entry:
            add_with_parent(Path(entry).expanduser())
    for entry in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if entry:
            add(Path(entry).expanduser() / "share")
    for entry in sys.path:
        if entry:
            add(Path(entry) / "cmeel.prefix" / "share")
    return out


def resolve_package_uri(uri: str, dirs: Iterable[Path]) -> Path | None:
    """The file ``package://NAME/rest`` names, or ``None`` when no directory holds it."""
    if not uri.startswith("package://"):
        raise AnchorValueError(f"not a package:// URI: {uri!r}")
    rest = uri[len("package://") :]
    name, _, rel = rest.partition("/")
    candidates = list(dirs)
    spec = None
    if name.isidentifier():
        try:
            spec = importlib.util.find_spec(name)
        except (ImportError, ValueError):
            spec = None
    if spec is not None and spec.origin:
        candidates.append(Path(spec.origin).parent.parent)
    for d in candidates:
        f = d / name / rel
        if f.is_file():
            return f
    return None


def srdf_disabled_pairs(srdf: str | Path) -> list[tuple[str, str]]:
    """The ``<disable_collisions link1= link2=>`` pairs of an SRDF (a file path or its XML).

    Raises:
        AnchorValueError: Missing file, malformed XML, or an entry without both links.
    """
    if isinstance(srdf, Path) or not str(srdf).lstrip().startswith("<"):
        p = Path(srdf)
        if not p.is_file():
            raise AnchorValueError(f"SRDF file not found: {p}; pass an .srdf path or its XML")
        try:
            text = p.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise AnchorValueError(f"cannot read SRDF {p}: {exc}") from exc
        what = f"SRDF {p}"
    else:
        text, what = str(srdf), "SRDF string"
    root = _parse_xml(text, what)
    if root.tag != "robot":
        raise AnchorValueError(f"{what}: root element is <{root.tag}>, expected <robot>")
    pairs = []
    for dc in root.iter("disable_collisions"):
        a, b = dc.get("link1"), dc.get("link2")
        if not a or not b:
            raise AnchorValueError(f"{what}: <disable_collisions> needs link1 and link2")
        pairs.append((a, b))
    return pairs


_AXES = {
    "+x": (1.0, 0.0, 0.0),
    "-x": (-1.0, 0.0, 0.0),
    "+y": (0.0, 1.0, 0.0),
    "-y": (0.0, -1.0, 0.0),
    "+z": (0.0, 0.0, 1.0),
    "-z": (0.0, 0.0, -1.0),
}


def approach_rotation(spec: str | ArrayLike | None) -> FloatArray:
    """Rotation ``R_ee_tcp`` (3, 3) from a URDF TCP frame to anchor's TCP (+x = approach).

    Args:
        spec: ``None`` or ``"+x"`` (identity); an approach axis of the URDF frame, ``"+z"``
            for ROS-Industrial ``tool0`` (``"x"``, ``"-y"``, ... accepted); three roll, pitch,
            yaw angles [rad] (``"r,p,y"`` or a sequence); or a (3, 3) rotation matrix.
            For an axis, anchor's closing axis (+y) is the frame's first of y, z, x that is not
            parallel to the approach.

    Raises:
        AnchorValueError: An unknown axis name, a matrix that is not a rotation, or non-finite
            angles.
    """
    if spec is None:
        return np.eye(3)
    if isinstance(spec, str):
        key = spec.strip().lower()
        if key in ("x", "y", "z"):
            key = "+" + key
        if key in _AXES:
            a = np.array(_AXES[key])
            for cand in ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)):
                y = np.array(cand)
                if abs(float(a @ y)) < 0.5:
                    break
            return np.stack((a, y, np.cross(a, y)), axis=1)
        try:
            values = [float(v) for v in key.split(",")]
        except ValueError:
            values = []
        if len(values) != 3:
            raise AnchorValueError(
                f"ee_rotation {spec!r} is not an axis (+x, -x, +y, -y, +z, -z) nor 'roll,pitch,yaw'"
            )
        spec = values
    arr = np.asarray(spec, dtype=np.float64)
    if arr.shape == (3,):
        if not np.all(np.isfinite(arr)):
            raise AnchorValueError(f"ee_rotation angles must be finite, got {arr.tolist()}")
        from anchor.geometry import Pose3

        return np.array(Pose3.from_rpy(*arr.tolist()).rotation)
    if arr.shape != (3, 3) or not np.all(np.isfinite(arr)):
        raise AnchorValueError(f"ee_rotation must be an axis, 3 angles or (3, 3), got {spec!r}")
    if not np.allclose(arr @ arr.T, np.eye(3), atol=1e-6) or np.linalg.det(arr) <= 0.0:
        raise AnchorValueError(f"ee_rotation is not a rotation matrix: {arr.tolist()}")
    return arr
