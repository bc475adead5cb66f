"""The dual-ellipsoid reachability shell (paper Eqs. 5-6, soft membership of Eq. 9).

All quantities are in the arm-base frame [m] unless a method says otherwise. The shell is the set
``{p | d_out(p) <= 1 and d_in(p) >= 1}`` with ``d(p) = (p - c)^T E (p - c)``; the inner ellipsoid's
centre may be offset from the outer one (``o = c_in - c_out``). ``inner=None`` gives a plain
(outer-only) ellipsoid, the single-ellipsoid baseline.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import expit

from anchor.config import clip, parse_text, read_text, short
from anchor.errors import AnchorValueError
from anchor.geometry import FloatArray, Pose3, as_points

__all__ = ["SHELL_FORMAT", "DualEllipsoidShell", "Ellipsoid"]

SHELL_FORMAT = "anchor.shell/1"
"""The ``format`` tag of shell JSON files."""


@dataclass(frozen=True, slots=True, eq=False)
class Ellipsoid:
    """``{p | (p - center)^T matrix (p - center) <= 1}`` with ``matrix`` symmetric positive definite."""

    center: FloatArray
    """Centre ``(3,)`` [m]."""
    matrix: FloatArray
    """Shape matrix E ``(3, 3)`` [1/m^2], symmetric positive definite."""

    def __post_init__(self) -> None:
        c = np.array(self.center, dtype=np.float64).reshape(-1)
        m = np.array(self.matrix, dtype=np.float64)
        if c.shape != (3,) or m.shape != (3, 3):
            raise AnchorValueError(
                f"Ellipsoid needs a (3,) centre and a (3, 3) matrix, got {c.shape} and {m.shape}"
            )
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(m))):
            raise AnchorValueError(
                f"Ellipsoid has non-finite entries: center={c}, matrix={m.tolist()}"
            )
        if not np.allclose(m, m.T, rtol=1e-9, atol=1e-9 * max(1.0, float(np.abs(m).max()))):
            raise AnchorValueError(f"Ellipsoid matrix is not symmetric: {m.tolist()}")
        m = 0.5 * (m + m.T)
        eig = np.linalg.eigvalsh(m)
        if eig[0] <= 0.0:
            raise AnchorValueError(
                f"Ellipsoid matrix is not positive definite (eigenvalues {eig.tolist()}); "
                "each semi-axis a needs an eigenvalue 1/a^2 > 0"
            )
        c.flags.writeable = False
        m.flags.writeable = False
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "matrix", m)

    @classmethod
    def sphere(cls, center: ArrayLike, radius: float) -> Ellipsoid:
        """A sphere of ``radius`` [m]."""
        if not radius > 0.0:
            raise AnchorValueError(f"sphere radius must be > 0, got {radius}")
        return cls(np.asarray(center, dtype=np.float64), np.eye(3) / radius**2)

    @classmethod
    def from_axes(
        cls, center: ArrayLike, semi_axes: ArrayLike, rotation: ArrayLike | None = None
    ) -> Ellipsoid:
        """From semi-axis lengths ``(3,)`` [m] along the columns of ``rotation`` (identity default)."""
        axes = np.asarray(semi_axes, dtype=np.float64).reshape(-1)
        if axes.shape != (3,) or np.any(~np.isfinite(axes)) or np.any(axes <= 0.0):
            raise AnchorValueError(f"semi_axes must be 3 positive lengths, got {axes}")
        rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
        return cls(np.asarray(center, dtype=np.float64), rot @ np.diag(1.0 / axes**2) @ rot.T)

    @property
    def semi_axes(self) -> FloatArray:
        """Semi-axis lengths ``(3,)`` [m], ascending."""
        return np.asarray(1.0 / np.sqrt(np.linalg.eigvalsh(self.matrix)[::-1]), dtype=np.float64)

    @property
    def volume(self) -> float:
        """Volume [m^3]."""
        return float(4.0 / 3.0 * math.pi / math.sqrt(np.linalg.det(self.matrix)))

    def distance(self, points: FloatArray) -> FloatArray:
        """The quadratic form d(p) for ``(..., 3)`` points (no validation: hot path)."""
        if points.ndim == 2:
            return self._distance_columns(points[:, 0], points[:, 1], points[:, 2])
        diff = points - self.center
        # Two 2-operand einsums: no BLAS threads (slow on a loaded machine), ~1.4x faster than
        # the 3-operand einsum.
        Ed = np.einsum("...i,ij->...j", diff, self.matrix)
        return np.asarray(np.einsum("...i,...i->...", Ed, diff), dtype=np.float64)

    def _distance_columns(self, x: FloatArray, y: FloatArray, z: FloatArray) -> FloatArray:
        # d = dx (E00 dx + 2 E01 dy + 2 E02 dz) + dy (E11 dy + 2 E12 dz) + E22 dz^2, computed in
        # place on three temporaries: ~2.5x faster than the einsum path for (N, 3) clouds (no
        # (N, 3) intermediates, no BLAS), same values to rounding.
        e = self.matrix
        dx = x - self.center[0]
        dy = y - self.center[1]
        dz = z - self.center[2]
        a = e[0, 0] * dx
        a += (2.0 * e[0, 1]) * dy
        a += (2.0 * e[0, 2]) * dz
        a *= dx
        b = e[1, 1] * dy
        b += (2.0 * e[1, 2]) * dz
        b *= dy
        a += b
        dz *= dz
        dz *= e[2, 2]
        a += dz
        return np.asarray(a, dtype=np.float64)

    def transformed(self, T_new_old: Pose3) -> Ellipsoid:
        """The same ellipsoid expressed in another frame (rigid transform)."""
        rot = T_new_old.rotation
        return Ellipsoid(T_new_old.apply(self.center), rot @ self.matrix @ rot.T)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping ``{"center": [...], "matrix": [[...]]}``."""
        return {"center": self.center.tolist(), "matrix": self.matrix.tolist()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "ellipsoid") -> Ellipsoid:
        """Inverse of :meth:`to_dict`."""
        if not isinstance(data, Mapping) or "center" not in data or "matrix" not in data:
            raise AnchorValueError(f"{where}: expected an object with 'center' and 'matrix'")
        try:
            return cls(
                np.asarray(data["center"], dtype=np.float64),
                np.asarray(data["matrix"], dtype=np.float64),
            )
        except (TypeError, ValueError, OverflowError) as exc:
            if isinstance(exc, AnchorValueError):
                raise AnchorValueError(f"{where}: {clip(str(exc), 400)}") from exc
            raise AnchorValueError(
                f"{where}: center/matrix must be numeric arrays: {clip(str(exc), 200)}"
            ) from exc


@dataclass(frozen=True, slots=True, eq=False)
class DualEllipsoidShell:
    """The operable region S approximated by an outer ellipsoid minus an inner one (Eqs. 5-6)."""

    outer: Ellipsoid
    """Outer ellipsoid: points with d_out <= 1 are within reach."""
    inner: Ellipsoid | None = None
    """Inner ellipsoid (low-manipulability core, e.g. too close to the body); ``None`` = no core."""
    mu_threshold: float = 0.0
    """The mu_th the shell approximates ``{p | mu(p) >= mu_th}`` for (Eq. 4)."""
    robot: str = ""
    """Robot name."""
    arm_base_frame: str = "arm_base"
    """Frame the shell is expressed in."""
    ee_frame: str = "ee"
    """TCP frame whose positions were sampled."""
    fit: Mapping[str, Any] = field(default_factory=dict)
    """Fit quality (precision, recall, f1, iou, n_samples, ...), as stored in the JSON."""
    sampling: Mapping[str, Any] = field(default_factory=dict)
    """Sampling settings used to produce the samples."""

    @property
    def offset(self) -> FloatArray:
        """Centre offset o = c_in - c_out ``(3,)`` [m] (zero without an inner ellipsoid)."""
        if self.inner is None:
            return np.zeros(3)
        return np.asarray(self.inner.center - self.outer.center, dtype=np.float64)

    def d_out(self, points: ArrayLike) -> FloatArray:
        """Eq. (5) for ``(N, 3)`` points in the arm-base frame."""
        return self.outer.distance(as_points(points))

    def d_in(self, points: ArrayLike) -> FloatArray:
        """Eq. (6) for ``(N, 3)`` points in the arm-base frame (+inf without an inner ellipsoid)."""
        pts = as_points(points)
        if self.inner is None:
            return np.full(pts.shape[0], np.inf)
        return self.inner.distance(pts)

    def contains(self, points: ArrayLike) -> NDArray[np.bool_]:
        """Hard membership: d_out <= 1 and d_in >= 1, ``(N,)`` booleans."""
        pts = as_points(points)
        inside = self.outer.distance(pts) <= 1.0
        if self.inner is not None:
            inside &= self.inner.distance(pts) >= 1.0
        return np.asarray(inside, dtype=np.bool_)

    def soft_membership(self, points: ArrayLike, alpha: float) -> FloatArray:
        """The relaxation sigma(alpha (1 - d_out)) * sigma(alpha (d_in - 1)) of Eq. (9), in (0, 1)."""
        if not (math.isfinite(alpha) and alpha > 0.0):
            raise AnchorValueError(f"alpha must be a positive finite number, got {alpha}")
        pts = as_points(points)
        value = expit(alpha * (1.0 - self.outer.distance(pts)))
        if self.inner is not None:
            value = value * expit(alpha * (self.inner.distance(pts) - 1.0))
        return np.asarray(value, dtype=np.float64)

    def soft_membership_batch(
        self, points_world: ArrayLike, T_world_armbase: ArrayLike, alpha: float
    ) -> FloatArray:
        """Eq. (9)'s soft membership of world points for a batch of arm-base poses.

        Args:
            points_world: ``(N, 3)`` points in the world frame [m].
            T_world_armbase: ``(P, 4, 4)`` homogeneous arm-base poses in the world frame.
            alpha: Sigmoid sharpness (> 0).

        Returns:
            ``(P, N)`` memberships in (0, 1); row ``k`` equals
            ``soft_membership(T_k^-1 points_world, alpha)``.
        """
        if not (math.isfinite(alpha) and alpha > 0.0):
            raise AnchorValueError(f"alpha must be a positive finite number, got {alpha}")
        local = self._points_in_armbase(points_world, T_world_armbase)
        value = expit(alpha * (1.0 - self.outer.distance(local)))
        if self.inner is not None:
            value = value * expit(alpha * (self.inner.distance(local) - 1.0))
        return np.asarray(value, dtype=np.float64)

    def contains_batch(
        self, points_world: ArrayLike, T_world_armbase: ArrayLike
    ) -> NDArray[np.bool_]:
        """Hard membership ``(P, N)`` of world points for a batch of ``(P, 4, 4)`` arm-base poses."""
        local = self._points_in_armbase(points_world, T_world_armbase)
        inside = self.outer.distance(local) <= 1.0
        if self.inner is not None:
            inside &= self.inner.distance(local) >= 1.0
        return np.asarray(inside, dtype=np.bool_)

    @staticmethod
    def _points_in_armbase(points_world: ArrayLike, T_world_armbase: ArrayLike) -> FloatArray:
        pts = as_points(points_world, "points_world")
        T = np.asarray(T_world_armbase, dtype=np.float64)
        if T.ndim == 2:
            T = T[None]
        if T.ndim != 3 or T.shape[1:] != (4, 4) or not np.all(np.isfinite(T)):
            raise AnchorValueError(
                f"T_world_armbase must be finite (P, 4, 4) poses, got shape {T.shape}"
            )
        rot = T[:, :3, :3]
        trans = T[:, :3, 3]
        # p_armbase = R^T (p_world - t), for every pose: (P, N, 3)
        return np.asarray(np.einsum("pji,pnj->pni", rot, pts[None, :, :] - trans[:, None, :]))

    def transformed(self, T_new_armbase: Pose3) -> DualEllipsoidShell:
        """The shell expressed in another frame, e.g. the world for a given arm-base pose."""
        return DualEllipsoidShell(
            self.outer.transformed(T_new_armbase),
            None if self.inner is None else self.inner.transformed(T_new_armbase),
            self.mu_threshold,
            self.robot,
            self.arm_base_frame,
            self.ee_frame,
            self.fit,
            self.sampling,
        )

    def outer_only(self) -> DualEllipsoidShell:
        """The single-ellipsoid baseline: the same outer ellipsoid, no inner core."""
        return DualEllipsoidShell(
            self.outer, None, self.mu_threshold, self.robot, self.arm_base_frame, self.ee_frame
        )

    @property
    def max_reach(self) -> float:
        """An upper bound on the distance [m] from the arm-base origin to any point of the shell."""
        return float(np.linalg.norm(self.outer.center) + self.outer.semi_axes.max())

    # ---------------------------------------------------------------------------- JSON

    def to_dict(self) -> dict[str, Any]:
        """The ``anchor.shell/1`` mapping (see DESIGN.md, Formats)."""
        return {
            "format": SHELL_FORMAT,
            "robot": self.robot,
            "arm_base_frame": self.arm_base_frame,
            "ee_frame": self.ee_frame,
            "outer": self.outer.to_dict(),
            "inner": None if self.inner is None else self.inner.to_dict(),
            "mu_threshold": self.mu_threshold,
            "fit": dict(self.fit),
            "sampling": dict(self.sampling),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> DualEllipsoidShell:
        """Validate and load an ``anchor.shell/1`` mapping.

        Raises:
            AnchorValueError: Wrong format tag, missing fields, bad shapes, NaN, or a matrix that
                is not positive definite; the message names the field.
        """
        if not isinstance(data, Mapping):
            raise AnchorValueError(f"shell JSON must be an object, got {type(data).__name__}")
        if data.get("format") != SHELL_FORMAT:
            raise AnchorValueError(
                f"shell JSON 'format' must be {SHELL_FORMAT!r}, got {short(data.get('format'))}"
            )
        if "outer" not in data:
            raise AnchorValueError("shell JSON has no 'outer' ellipsoid")
        outer = Ellipsoid.from_dict(data["outer"], "shell.outer")
        inner_data = data.get("inner")
        inner = None if inner_data is None else Ellipsoid.from_dict(inner_data, "shell.inner")
        mu = data.get("mu_threshold", 0.0)
        if isinstance(mu, bool) or not isinstance(mu, (int, float)) or not 0.0 <= float(mu) <= 1.0:
            raise AnchorValueError(
                f"shell.mu_threshold must be a number in [0, 1], got {short(mu)}"
            )
        for key in ("fit", "sampling"):
            if not isinstance(data.get(key, {}), Mapping):
                raise AnchorValueError(f"shell.{key} must be an object, got {short(data.get(key))}")
        return cls(
            outer,
            inner,
            float(mu),
            str(data.get("robot", "")),
            str(data.get("arm_base_frame", "arm_base")),
            str(data.get("ee_frame", "ee")),
            dict(data.get("fit", {})),
            dict(data.get("sampling", {})),
        )

    def to_json(self, path: str | Path | None = None) -> str:
        """Serialise; also write to ``path`` when given. Floats round-trip exactly."""
        text = json.dumps(self.to_dict(), indent=2, sort_keys=False)
        if path is not None:
            Path(path).write_text(text + "\n", encoding="utf-8")
        return text

    @classmethod
    def from_json(cls, path_or_text: str | Path) -> DualEllipsoidShell:
        """Load from a file path or a JSON string (bounded: :func:`anchor.config.parse_text`).

        Raises:
            AnchorValueError: Unreadable, malformed, too large or too deep, or not a valid shell.
        """
        text = str(path_or_text)
        source = "shell JSON"
        if isinstance(path_or_text, Path) or not text.lstrip().startswith("{"):
            source = f"shell file {clip(text, 200)}"
            text = read_text(Path(path_or_text), "shell file")
        return cls.from_dict(parse_text(text, json_format=True, source=source))
