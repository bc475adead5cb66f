"""Grasping in the simulator: the grasp-outcome model and the default antipodal grasp proposer.

:func:`assess_grasp` is the simulator's physics of record for a closing gripper: the object whose
centre lies between the fingers is held with probability

    p = grasp_success_max * f_tilt * f_centre * f_width

where ``f_tilt`` penalises an approach axis more than ``grasp_tilt_tolerance_deg`` away from both
top-down and horizontal (``exp(-(excess / scale)^2)``), ``f_centre = exp(-0.5 (d / sigma)^2)`` with
``d`` the object centre's offset from the middle of the finger pads (22.7 mm behind the TCP along
the approach, :data:`PAD_CENTRE_BEHIND_TCP_M`), and
``f_width = 1 - exp(-clearance / grasp_width_sigma_m)`` with the opening's clearance over the
object's width across the fingers (0 when the object is wider than the opening).

:class:`AntipodalGraspProposer` implements :class:`anchor.interfaces.GraspProposer` on a segmented
point cloud in numpy, with AnyGrasp / graspnetAPI-compatible output: per grasp a score in [0, 1],
the opening ``width``, finger ``height``, insertion ``depth``, a rotation whose columns are
(approach, closing, binormal) — column 0 points from the gripper towards the object and is the
TCP's +x — and the ``translation`` of the grasp centre between the fingertips (where the TCP
goes). Users plug AnyGrasp or another proposer in on hardware through the same interface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from anchor.errors import AnchorValueError
from anchor.geometry import FloatArray, Pose3, as_points, drop_nonfinite, voxel_downsample
from anchor.interfaces import GraspProposer
from anchor.sim.settings import SimSettings
from anchor.sim.world import ObjectState
from anchor.types import GraspCandidates

__all__ = [
    "PAD_CENTRE_BEHIND_TCP_M",
    "AntipodalGraspProposer",
    "GraspAssessment",
    "assess_grasp",
    "width_across",
]

_FINGER_HALF_HEIGHT_M = 0.015

PAD_CENTRE_BEHIND_TCP_M = 0.145 - 0.5 * (0.0866 + 0.158)
"""How far the middle of the X5's finger pads lies behind the TCP along the approach [m]: the
pads run from 0.0866 m to 0.158 m along link6 and the TCP is at 0.145 m (the project's URDF,
FACTS §1), so 0.0227 m. An object is held best centred there."""


@dataclass(frozen=True)
class GraspAssessment:
    """How well a closing gripper matches one object."""

    object_id: str
    """The object assessed."""
    candidate: bool
    """Whether the object's centre lies between the fingers at all."""
    probability: float
    """Success probability of the grasp [0, 1]."""
    offset_m: float
    """Offset of the object centre from the TCP across the finger pads [m]."""
    object_width_m: float
    """Object width along the closing axis [m]."""
    reason: str
    """The dominant factor, in words."""


def width_across(obj: ObjectState, axis_world: FloatArray) -> float:
    """Width [m] of ``obj`` along the unit direction ``axis_world`` ``(3,)``."""
    u = np.asarray(axis_world, dtype=np.float64)
    sx, sy, sz = (float(v) for v in obj.spec.size)
    shape = obj.spec.spec.shape
    if shape == "sphere":
        return float(sx)
    if shape in ("cylinder", "open_cylinder"):
        return float(sx * math.hypot(float(u[0]), float(u[1])) + sz * abs(float(u[2])))
    c, s = math.cos(obj.yaw), math.sin(obj.yaw)
    ax = np.array([c, s, 0.0])
    ay = np.array([-s, c, 0.0])
    return float(sx * abs(u @ ax) + sy * abs(u @ ay) + sz * abs(u[2]))


def assess_grasp(
    T_world_ee: Pose3, obj: ObjectState, opening_m: float, settings: SimSettings
) -> GraspAssessment:
    """Success probability of closing the gripper at ``T_world_ee`` on ``obj`` (module doc)."""
    R = T_world_ee.rotation
    pads = T_world_ee.translation - PAD_CENTRE_BEHIND_TCP_M * R[:, 0]
    d = R.T @ (obj.center - pads)
    half_h = 0.5 * float(obj.spec.size[2])
    reach_z = _FINGER_HALF_HEIGHT_M + max(obj.radius_xy, half_h)
    candidate = (
        abs(d[0]) <= settings.grasp_capture_depth_m
        and abs(d[1]) <= 0.5 * opening_m + 0.005
        and abs(d[2]) <= reach_z
    )
    offset = math.hypot(d[0], d[2])
    width = width_across(obj, R[:, 1])
    if not candidate:
        return GraspAssessment(obj.id, False, 0.0, offset, width, "object not between the fingers")
    if width + settings.grasp_width_margin_m > opening_m:
        return GraspAssessment(
            obj.id,
            True,
            0.0,
            offset,
            width,
            f"object {width:.3f} m wider than opening {opening_m:.3f} m",
        )
    a = R[:, 0]
    tilt_down = math.degrees(math.acos(float(np.clip(-a[2], -1.0, 1.0))))
    tilt_side = math.degrees(abs(math.asin(float(np.clip(a[2], -1.0, 1.0)))))
    tilt = min(tilt_down, tilt_side)
    excess = max(0.0, tilt - settings.grasp_tilt_tolerance_deg)
    f_tilt = math.exp(-((excess / max(settings.grasp_tilt_scale_deg, 1e-9)) ** 2))
    f_centre = math.exp(-0.5 * (offset / max(settings.grasp_centring_sigma_m, 1e-9)) ** 2)
    clearance = opening_m - width
    f_width = 1.0 - math.exp(-clearance / max(settings.grasp_width_sigma_m, 1e-9))
    p = settings.grasp_success_max * f_tilt * f_centre * f_width
    factors = {"tilt": f_tilt, "centring": f_centre, "width": f_width}
    worst = min(factors, key=lambda k: factors[k])
    reason = f"tilt {tilt:.0f} deg, offset {offset * 1000:.0f} mm, clearance {clearance * 1000:.0f} mm; worst: {worst}"
    return GraspAssessment(obj.id, True, float(p), offset, width, reason)


def _normals(points: FloatArray, k: int) -> FloatArray:
    """Unit normals ``(N, 3)`` by PCA over the ``k`` nearest neighbours, pointing away from the centroid."""
    from scipy.spatial import cKDTree

    n = points.shape[0]
    k = min(k, n)
    _, idx = cKDTree(points).query(points, k=k)
    nb = points[np.asarray(idx).reshape(n, k)]
    centred = nb - nb.mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", centred, centred)
    _, vecs = np.linalg.eigh(cov)
    normals = vecs[:, :, 0]
    outward = points - points.mean(axis=0)
    flip = np.einsum("ni,ni->n", normals, outward) < 0.0
    normals[flip] *= -1.0
    return np.asarray(normals, dtype=np.float64)


class AntipodalGraspProposer(GraspProposer):
    """Antipodal parallel-jaw grasps on a segmented cloud (numpy; AnyGrasp-compatible output).

    For each approach direction (top-down; eight yaws at 0, 20 and 45 degrees down) and each of
    ``n_closing`` closing directions perpendicular to it, the points within the finger slab are
    projected on the closing axis: their extent is the required width, and the normals of the
    points at the two extremes, compared with the closing axis, give the antipodal quality
    (parallel-jaw contacts need opposing normals inside the friction cone). The grasp centre is
    the midpoint between the extremes, pushed along the approach axis to half the width (the
    centre of a round object seen from one side). In a partial view the extreme points of a face
    seen head-on are silhouette edges of hidden side faces; they count at reduced quality. When
    the cloud is a one-sided view (its mean outward normal is long), only approaches from the seen
    side are kept. Scores combine antipodal quality, width margin
    a mild preference for top-down approaches and for horizontal closing axes (upright objects are
    held across their side walls), normalised to [0, 1].
    """

    def __init__(
        self,
        *,
        max_width_m: float = 0.088,
        finger_height_m: float = 0.03,
        max_depth_m: float = 0.04,
        n_closing: int = 12,
        voxel_m: float = 0.005,
        friction_deg: float = 35.0,
        max_candidates: int = 64,
        min_points: int = 8,
    ) -> None:
        """Configure the gripper geometry [m] and the search resolution."""
        for name, value in (
            ("max_width_m", max_width_m),
            ("finger_height_m", finger_height_m),
            ("max_depth_m", max_depth_m),
            ("voxel_m", voxel_m),
            ("friction_deg", friction_deg),
        ):
            if not (math.isfinite(value) and value > 0.0):
                raise AnchorValueError(f"AntipodalGraspProposer: {name} must be > 0, got {value}")
        if n_closing < 1 or max_candidates < 1 or min_points < 3:
            raise AnchorValueError(
                "AntipodalGraspProposer: need n_closing >= 1, max_candidates >= 1, min_points >= 3"
            )
        self.max_width_m = max_width_m
        self.finger_height_m = finger_height_m
        self.max_depth_m = max_depth_m
        self.n_closing = n_closing
        self.voxel_m = voxel_m
        self.cos_friction = math.cos(math.radians(friction_deg))
        self.max_candidates = max_candidates
        self.min_points = min_points

    @staticmethod
    def approach_directions() -> FloatArray:
        """The approach axes tried ``(25, 3)``: top-down, then 8 yaws at 0, 20 and 45 degrees down."""
        yaws = np.linspace(0.0, 2.0 * math.pi, 8, endpoint=False)
        rings = [np.array([[0.0, 0.0, -1.0]])]
        for down_deg in (0.0, 20.0, 45.0):
            c, s = math.cos(math.radians(down_deg)), math.sin(math.radians(down_deg))
            rings.append(np.stack([c * np.cos(yaws), c * np.sin(yaws), -s * np.ones(8)], axis=1))
        return np.vstack(rings)

    def propose(
        self, points_world: FloatArray, colors: FloatArray | None = None
    ) -> GraspCandidates:
        """Grasps on ``points_world`` ``(N, 3)`` [m], best first; empty when none fits."""
        pts, _ = drop_nonfinite(np.asarray(points_world, dtype=np.float64))
        pts = as_points(pts, "grasp proposer points")
        if pts.shape[0] < self.min_points:
            return GraspCandidates.empty()
        pts = voxel_downsample(pts, self.voxel_m)
        if pts.shape[0] < self.min_points:
            return GraspCandidates.empty()
        normals = _normals(pts, 10)
        centroid = pts.mean(axis=0)
        # a one-sided view (long mean outward normal m, pointing at the sensor) sees the near
        # half of the object: its surface centroid sits about half a radius in front of the
        # centre (r / 2 for a sphere's hemisphere, 2 r / pi for a cylinder's half), with r half
        # the silhouette width across m in the horizontal plane (not the largest extent across
        # m, which for an upright bottle is its height)
        mean_normal = normals.mean(axis=0)
        m_len = float(np.linalg.norm(mean_normal))
        m_hat = np.zeros(3)
        width_across = 0.0
        if m_len > 0.3:
            m_hat = mean_normal / m_len
            side = np.cross(np.array([0.0, 0.0, 1.0]), m_hat)
            if float(np.linalg.norm(side)) > 0.2:
                side /= np.linalg.norm(side)
            else:  # looking straight down: the smaller horizontal extent
                side = np.array([1.0, 0.0, 0.0])
            width_across = float(np.ptp((pts - centroid) @ side))
            centroid = centroid - m_hat * (0.25 * width_across)
        rel = pts - centroid
        approaches = self.approach_directions()
        # orthonormal helpers per approach
        ref = np.where(
            np.abs(approaches[:, 2:3]) > 0.9,
            np.array([[1.0, 0.0, 0.0]]),
            np.array([[0.0, 0.0, 1.0]]),
        )
        e1 = np.cross(approaches, ref)
        e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
        e2 = np.cross(approaches, e1)
        phis = np.linspace(0.0, math.pi, self.n_closing, endpoint=False)
        A = np.repeat(approaches, self.n_closing, axis=0)
        U = np.repeat(e1, self.n_closing, axis=0) * np.tile(np.cos(phis), len(approaches))[:, None]
        U += np.repeat(e2, self.n_closing, axis=0) * np.tile(np.sin(phis), len(approaches))[:, None]
        B = np.cross(A, U)
        proj_u = U @ rel.T  # (G, N)
        proj_b = B @ rel.T
        proj_a = A @ rel.T
        in_slab = np.abs(proj_b) <= 0.5 * self.finger_height_m
        count = in_slab.sum(axis=1)
        big = 1e9
        u_max = np.where(in_slab, proj_u, -big).max(axis=1)
        u_min = np.where(in_slab, proj_u, big).min(axis=1)
        # a closing axis along the viewing direction sees only the near half of the object:
        # blend towards the silhouette width (a round object is as deep as it is wide) and the
        # corrected centre
        w_view = np.abs(U @ m_hat)
        width = (1.0 - w_view) * (u_max - u_min) + w_view * np.maximum(u_max - u_min, width_across)
        u_mid = (1.0 - w_view) * 0.5 * (u_max + u_min)
        tol = max(2.0 * self.voxel_m, 0.004)
        near_max = in_slab & (proj_u >= (u_max - tol)[:, None])
        near_min = in_slab & (proj_u <= (u_min + tol)[:, None])
        n_dot_u = np.einsum("gi,ni->gn", U, normals)
        with np.errstate(invalid="ignore", divide="ignore"):
            q_max = np.where(near_max, n_dot_u, 0.0).sum(axis=1) / np.maximum(
                near_max.sum(axis=1), 1
            )
            q_min = np.where(near_min, -n_dot_u, 0.0).sum(axis=1) / np.maximum(
                near_min.sum(axis=1), 1
            )
        # partial views: an extreme on a face seen head-on (normal along the approach) is a
        # silhouette edge whose side face is hidden; accept it at reduced quality
        n_dot_a = np.abs(np.einsum("gi,ni->gn", A, normals))
        with np.errstate(invalid="ignore", divide="ignore"):
            e_max = np.where(near_max, n_dot_a, 0.0).sum(axis=1) / np.maximum(
                near_max.sum(axis=1), 1
            )
            e_min = np.where(near_min, n_dot_a, 0.0).sum(axis=1) / np.maximum(
                near_min.sum(axis=1), 1
            )
        q_max = np.maximum(q_max, 0.55 * e_max)
        q_min = np.maximum(q_min, 0.55 * e_min)
        antipodal = np.clip(np.minimum(q_max, q_min), 0.0, 1.0)
        # open 2 cm wider than the object where the stroke allows; 6 mm clearance at least
        opening = np.minimum(width + 0.02, self.max_width_m)
        feasible = (
            (count >= self.min_points) & (width + 0.006 <= self.max_width_m) & (width > 0.005)
        )
        feasible &= antipodal >= self.cos_friction * 0.5
        if not np.any(feasible):
            return GraspCandidates.empty()
        first_contact = np.where(in_slab, proj_a, big).min(axis=1)
        depth = np.clip(0.5 * width, 0.01, self.max_depth_m)
        centre = centroid[None, :] + U * u_mid[:, None] + A * (first_contact + depth)[:, None]
        # a partial view: the mean outward normal points at the sensor; the fingers come from
        # that side (a grasp approaching from the hidden side would pass through the support)
        if m_len > 0.3:
            feasible &= (A @ mean_normal) < 0.1
            if not np.any(feasible):
                return GraspCandidates.empty()
        top_down = np.clip(-A[:, 2], 0.0, 1.0)
        margin = np.clip((self.max_width_m - width) / 0.02, 0.0, 1.0)
        # gravity: fingers closing horizontally hold upright objects across their side walls;
        # a tilted closing axis spans the (partly hidden) height and needs a wider opening
        level = 1.0 - 0.5 * np.abs(U[:, 2])
        score = antipodal * (0.6 + 0.4 * margin) * (0.85 + 0.15 * top_down) * level
        score *= 1.0 - 0.3 * w_view
        score *= np.minimum(1.0, count / 30.0) ** 0.25
        idx = np.flatnonzero(feasible)
        idx = idx[np.argsort(-score[idx], kind="stable")][: self.max_candidates]
        rot = np.stack([A[idx], U[idx], B[idx]], axis=2)
        return GraspCandidates(
            scores=np.clip(score[idx], 0.0, 1.0),
            widths=np.minimum(opening[idx], self.max_width_m),
            heights=np.full(idx.size, self.finger_height_m),
            depths=depth[idx],
            rotations=rot,
            translations=centre[idx],
        )
