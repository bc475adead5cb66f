"""Arm kinematics and collision checking for any URDF: :class:`ArmModel` over pinocchio + coal.

An :class:`ArmModel` is the serial chain of a URDF from ``base_frame`` (the arm's mounting frame)
to ``ee_frame`` (the TCP). Every joint that is not on that chain (fingers, legs, a torso, wheels)
is locked at a reference value. Poses are expressed in the ``base_frame`` [m, rad].

Kinematics are evaluated two ways: pinocchio for single configurations (``fk``,
``frame_placements``, collisions, distances) and an equivalent vectorised numpy chain for batches
(``fk_batch``, ``ik_batch``), used by the reachability sampler (Eq. 3) where thousands of IK trials
run at once. Inverse kinematics is a Levenberg-Marquardt iteration with the error-dependent
damping of Sugihara (2011), projected onto the joint limits, from random restarts.

Joints on the chain are revolute (with limits), continuous (pinocchio's unbounded revolute, stored
by pinocchio as (cos, sin), nq = 2) or prismatic. Every configuration ``q`` anchor handles has one
value per chain joint [rad or m]; a continuous joint's angle lies in [-pi, pi) and IK wraps it
there instead of clipping. Joints off the chain that mimic another joint (gripper fingers) are
locked at ``multiplier * q_master + offset``.

Collision model: every pair of collision geometries on links that can move relative to each other,
minus (i) pairs of links joined directly by a URDF joint, (ii) pairs in collision at every one of
``n_pair_samples`` random configurations (the "always in collision" rule of MoveIt's setup
assistant), (iii) the SRDF's ``disable_collisions`` pairs when one is given, (iv) ``ignore_pairs``. Geometries fixed to the base (the robot body,
e.g. the Go2 trunk) are checked against the arm when ``body_collision`` is true, and the ground is
a half-space ``z <= ground_z`` (in the base frame) when ``ground_z`` is given.
"""

from __future__ import annotations

import enum
import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anchor.errors import AnchorValueError
from anchor.geometry import FloatArray, Pose3
from anchor.reachability.urdf import UrdfText, approach_rotation, srdf_disabled_pairs

__all__ = [
    "ArmModel",
    "Clearance",
    "IKResult",
    "IKStatus",
    "rotation_log_batch",
]

BoolArray = NDArray[np.bool_]

_REVOLUTE = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0)}
_REVOLUTE["JointModelRZ"] = (0.0, 0.0, 1.0)
_PRISMATIC = {"JointModelPX": (1.0, 0.0, 0.0), "JointModelPY": (0.0, 1.0, 0.0)}
_PRISMATIC["JointModelPZ"] = (0.0, 0.0, 1.0)
_CONTINUOUS = {"JointModelRUBX": (1.0, 0.0, 0.0), "JointModelRUBY": (0.0, 1.0, 0.0)}
_CONTINUOUS["JointModelRUBZ"] = (0.0, 0.0, 1.0)
_UNALIGNED = ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned")
_CONTINUOUS_UNALIGNED = "JointModelRevoluteUnboundedUnaligned"


class IKStatus(enum.Enum):
    """How an inverse-kinematics query ended."""

    SUCCEEDED = "succeeded"
    """A solution within tolerance, within the joint limits (and collision-free when checked)."""
    NOT_CONVERGED = "not_converged"
    """No restart reached the tolerance (the pose is probably out of reach)."""
    IN_COLLISION = "in_collision"
    """Solutions were found but every one of them is in collision."""


@dataclass(frozen=True, slots=True, eq=False)
class IKResult:
    """Outcome of :meth:`ArmModel.ik`."""

    status: IKStatus
    """How the query ended."""
    q: FloatArray
    """Best configuration ``(nq,)`` [rad or m]: the solution, or the closest attempt on failure."""
    position_error_m: float
    """|p_target - p(q)| in the base frame [m]."""
    rotation_error_rad: float
    """Angle of R_target R(q)^T [rad] (0 when solved position-only)."""
    iterations: int
    """Solver iterations summed over the restarts that ran."""
    restarts: int
    """Initial configurations tried."""

    @property
    def success(self) -> bool:
        """Whether ``status`` is ``SUCCEEDED``."""
        return self.status is IKStatus.SUCCEEDED


@dataclass(frozen=True, slots=True)
class Clearance:
    """The closest pair of checked collision geometries at one configuration."""

    distance_m: float
    """Signed distance [m] (negative = penetration depth) of the closest checked pair."""
    link_a: str
    """Link (or ``"ground"``) of the first geometry of the closest pair."""
    link_b: str
    """Link (or ``"ground"``) of the second geometry of the closest pair."""

    @property
    def in_collision(self) -> bool:
        """Whether the closest pair touches or penetrates."""
        return self.distance_m <= 0.0


def _skew(v: ArrayLike) -> FloatArray:
    x, y, z = np.asarray(v, dtype=np.float64)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rotation_log_batch(R: FloatArray) -> FloatArray:
    """Rotation vectors ``(B, 3)`` (axis times angle in [0, pi]) of rotations ``(B, 3, 3)``."""
    # The same operations as 0.5 * stack(...), linalg.norm and clip, without their per-call
    # overhead (this runs once per IK iteration): same bits.
    v = np.empty((R.shape[0], 3))
    np.subtract(R[:, 2, 1], R[:, 1, 2], out=v[:, 0])
    np.subtract(R[:, 0, 2], R[:, 2, 0], out=v[:, 1])
    np.subtract(R[:, 1, 0], R[:, 0, 1], out=v[:, 2])
    v *= 0.5
    s = np.sqrt(np.add.reduce(v * v, axis=-1))
    c = 0.5 * (R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2] - 1.0)
    np.minimum(np.maximum(c, -1.0, out=c), 1.0, out=c)
    theta = np.arctan2(s, c)
    scale = np.where(s > 1e-12, theta / np.maximum(s, 1e-300), 1.0)
    w = v * scale[:, None]
    near_pi = (c < -0.99) & (s < 0.1)
    if np.any(near_pi):
        idx = np.flatnonzero(near_pi)
        # Symmetric part: S = c I + (1 - c) a a^T, exact for any angle, well-conditioned near pi.
        Ri = R[idx]
        S = 0.5 * (Ri + Ri.transpose(0, 2, 1)) - c[idx][:, None, None] * np.eye(3)
        B = S / (1.0 - c[idx])[:, None, None]
        diag = np.clip(np.diagonal(B, axis1=1, axis2=2), 0.0, None)
        k = np.argmax(diag, axis=1)
        col = B[np.arange(idx.size), :, k]
        axis = col / np.sqrt(np.maximum(diag[np.arange(idx.size), k], 1e-300))[:, None]
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        sign = np.where(np.einsum("bi,bi->b", axis, v[idx]) < 0.0, -1.0, 1.0)
        w[idx] = axis * (sign * theta[idx])[:, None]
    return np.asarray(w, dtype=np.float64)


class ArmModel:
    """A URDF arm between ``base_frame`` and ``ee_frame``: FK, IK, collision checks.

    Build it with :meth:`from_urdf`. Instances pickle by rebuilding from the URDF (worker
    processes of the sampler receive a copy this way). One instance holds one pinocchio ``Data``
    and is not thread-safe: give each thread its own copy (``pickle.loads(pickle.dumps(arm))``).
    """

    _spec: tuple[str | None, str | None, str, str, dict[str, Any]]

    def __init__(self) -> None:
        raise AnchorValueError("use ArmModel.from_urdf(path, base_frame, ee_frame) to build one")

    # ------------------------------------------------------------------------ construction

    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        base_frame: str,
        ee_frame: str,
        *,
        body_collision: bool = True,
        ground_z: float | None = None,
        locked_joints: Mapping[str, float] | None = None,
        home_q: Sequence[float] | None = None,
        package_dirs: Sequence[str | Path] = (),
        ignore_pairs: Iterable[tuple[str, str]] = (),
        n_pair_samples: int = 200,
        check_collisions: bool = True,
        srdf: str | Path | None = None,
        ee_rotation: str | ArrayLike | None = None,
    ) -> ArmModel:
        """Load an arm from a URDF file.

        Args:
            path: URDF file.
            base_frame: Frame the arm is mounted on; poses are expressed in it.
            ee_frame: TCP frame (+x = approach direction by anchor's convention; see
                ``ee_rotation`` for frames that approach along another axis).
            body_collision: Check the arm against geometries fixed to the base (robot body).
            ground_z: Height [m] of the ground plane in ``base_frame``; ``None`` for no ground.
            locked_joints: Values [rad or m] for joints off the chain (default: the value nearest
                0 within the joint's limits; a mimic joint follows its master).
            home_q: Home configuration of the chain (default: 0 clipped into the limits).
            package_dirs: Directories searched first for ``package://`` mesh URIs; then the
                URDF's directory and its ancestors, ``ROS_PACKAGE_PATH``, ``AMENT_PREFIX_PATH``
                and installed description wheels (see :mod:`anchor.reachability.urdf`).
            ignore_pairs: Extra link-name pairs never checked against each other.
            n_pair_samples: Random configurations for the "always in collision" pair rule
                (0 disables it).
            check_collisions: Load collision geometry at all (``False`` gives kinematics only).
            srdf: An SRDF file (or its XML) whose ``disable_collisions`` pairs are not checked.
            ee_rotation: The approach axis of ``ee_frame`` (``"+z"`` for ROS-Industrial
                ``tool0``), roll-pitch-yaw [rad] or a (3, 3) matrix ``R_ee_tcp``; anchor's TCP is
                ``ee_frame`` rotated by it (see :func:`~anchor.reachability.urdf.approach_rotation`).

        Raises:
            AnchorValueError: Missing file or mesh (the message names ``package_dirs``), unknown
                frame, a base frame that is not an ancestor of the TCP, an unsupported joint type
                on the chain, or bad numbers.
        """
        return cls._load(
            UrdfText.from_file(path),
            base_frame,
            ee_frame,
            _options(
                body_collision,
                ground_z,
                locked_joints,
                home_q,
                package_dirs,
                ignore_pairs,
                n_pair_samples,
                check_collisions,
                srdf,
                ee_rotation,
            ),
        )

    @classmethod
    def from_urdf_string(
        cls,
        robot_description: str,
        base_frame: str,
        ee_frame: str,
        *,
        body_collision: bool = True,
        ground_z: float | None = None,
        locked_joints: Mapping[str, float] | None = None,
        home_q: Sequence[float] | None = None,
        package_dirs: Sequence[str | Path] = (),
        ignore_pairs: Iterable[tuple[str, str]] = (),
        n_pair_samples: int = 200,
        check_collisions: bool = True,
        srdf: str | Path | None = None,
        ee_rotation: str | ArrayLike | None = None,
    ) -> ArmModel:
        """Load an arm from URDF XML (e.g. the ROS ``robot_description`` parameter).

        The arguments are those of :meth:`from_urdf`; relative mesh paths have no file to be
        relative to, so meshes must be ``package://`` or absolute.

        Raises:
            AnchorValueError: As for :meth:`from_urdf`, and malformed XML.
        """
        return cls._load(
            UrdfText.from_string(robot_description),
            base_frame,
            ee_frame,
            _options(
                body_collision,
                ground_z,
                locked_joints,
                home_q,
                package_dirs,
                ignore_pairs,
                n_pair_samples,
                check_collisions,
                srdf,
                ee_rotation,
            ),
        )

    @classmethod
    def _load(cls, text: UrdfText, base_frame: str, ee_frame: str, kw: dict[str, Any]) -> ArmModel:
        import pinocchio as pin

        what = text.path if text.path is not None else "the URDF string"
        try:
            if kw["check_collisions"]:
                dirs = text.check_meshes(kw["package_dirs"])
            else:
                dirs = [str(d) for d in kw["package_dirs"]]
            if text.path is not None:
                full = pin.buildModelFromUrdf(str(text.path))
            else:
                full = pin.buildModelFromXML(text.xml)
            gfull = pin.GeometryModel()
            if kw["check_collisions"]:
                if text.path is not None:
                    pin.buildGeomFromUrdf(
                        full, str(text.path), pin.GeometryType.COLLISION, gfull, package_dirs=dirs
                    )
                else:
                    pin.buildGeomFromUrdfString(
                        full, text.xml, pin.GeometryType.COLLISION, gfull, package_dirs=dirs
                    )
        except (RuntimeError, ValueError) as exc:
            if isinstance(exc, AnchorValueError):
                raise
            raise AnchorValueError(f"pinocchio cannot load {what}: {exc}") from exc
        self = object.__new__(cls)
        self._spec = (
            None if text.path is None else str(text.path),
            text.xml if text.path is None else None,
            base_frame,
            ee_frame,
            kw,
        )
        self._build(pin, full, gfull, base_frame, ee_frame, kw, text)
        return self

    def __reduce__(self) -> tuple[Any, ...]:
        return (_rebuild, self._spec)

    def _build(
        self,
        pin: Any,
        full: Any,
        gfull: Any,
        base_frame: str,
        ee_frame: str,
        kw: Mapping[str, Any],
        text: UrdfText,
    ) -> None:
        for name in (base_frame, ee_frame):
            if not full.existFrame(name):
                frames = sorted({f.name for f in full.frames})
                raise AnchorValueError(
                    f"frame {name!r} is not in the URDF; known frames: {', '.join(frames)}"
                )
        j_ee = full.frames[_frame_index(pin, full, ee_frame)].parentJoint
        j_base = full.frames[_frame_index(pin, full, base_frame)].parentJoint
        support = list(full.supports[j_ee])
        if j_base not in support:
            raise AnchorValueError(
                f"base frame {base_frame!r} is not an ancestor of {ee_frame!r} in the URDF tree"
            )
        chain = support[support.index(j_base) + 1 :]
        if not chain:
            raise AnchorValueError(f"no movable joint between {base_frame!r} and {ee_frame!r}")
        locked = dict(kw["locked_joints"])
        for name in locked:
            if not full.existJointName(name):
                raise AnchorValueError(f"locked joint {name!r} is not in the URDF")
        chain_names = {full.names[j] for j in chain}
        mimics = {m.joint: m for m in text.mimics}
        for m in mimics.values():
            if m.joint in chain_names:
                raise AnchorValueError(
                    f"joint {m.joint!r} on the chain mimics {m.master!r}; ArmModel's chain joints "
                    "are independent: choose an ee_frame before the mimic joint"
                )
            if m.master in chain_names and m.joint not in locked:
                raise AnchorValueError(
                    f"joint {m.joint!r} off the chain mimics chain joint {m.master!r}; lock it "
                    "explicitly with locked_joints or choose another ee_frame"
                )
        q_ref = pin.neutral(full)
        lo_full, hi_full = full.lowerPositionLimit, full.upperPositionLimit
        to_lock = [j for j in range(1, full.njoints) if j not in chain]
        values: dict[str, float] = {}
        # masters first, then mimic joints (a mimic of a mimic follows the chain of masters)
        order = sorted(to_lock, key=lambda j: full.names[j] in mimics)
        for _ in range(2):
            for j in order:
                jm = full.joints[j]
                name = full.names[j]
                if jm.nq == 1:
                    lo, hi = float(lo_full[jm.idx_q]), float(hi_full[jm.idx_q])
                elif jm.nq == 2:
                    lo, hi = -math.pi, math.pi
                else:
                    continue
                if name in locked:
                    value = float(locked[name])
                elif name in mimics and mimics[name].master in values:
                    m = mimics[name]
                    value = min(max(m.multiplier * values[m.master] + m.offset, lo), hi)
                else:
                    value = min(max(0.0, lo), hi)
                if not lo - 1e-9 <= value <= hi + 1e-9:
                    raise AnchorValueError(
                        f"locked joint {name!r} value {value} is outside its limits [{lo}, {hi}]"
                    )
                values[name] = value
                if jm.nq == 1:
                    q_ref[jm.idx_q] = value
                else:
                    q_ref[jm.idx_q : jm.idx_q + 2] = (math.cos(value), math.sin(value))
        self.locked_values: dict[str, float] = values
        """Values [rad or m] of the joints off the chain (1-DoF and continuous ones)."""
        for j in chain:
            kind = full.joints[j].shortname()
            if not (
                kind in _REVOLUTE
                or kind in _PRISMATIC
                or kind in _CONTINUOUS
                or kind in _UNALIGNED
                or kind == _CONTINUOUS_UNALIGNED
            ):
                raise AnchorValueError(
                    f"joint {full.names[j]!r} on the chain has type {kind}; ArmModel supports "
                    "revolute (with limits), continuous and prismatic joints"
                )
        # Link adjacency by URDF joints (body frame -> joint frame -> parent body frame).
        adjacent: set[frozenset[str]] = set()
        for f in full.frames:
            if f.type == pin.FrameType.BODY and f.parentFrame < len(full.frames):
                jf = full.frames[f.parentFrame]
                if jf.parentFrame < len(full.frames) and jf.name != f.name:
                    parent = full.frames[jf.parentFrame].name
                    adjacent.add(frozenset((f.name, parent)))
        if to_lock:
            model, gmodel = pin.buildReducedModel(full, gfull, to_lock, q_ref)
        else:
            model, gmodel = full, gfull
        self._pin = pin
        self.model = model
        """The reduced pinocchio model (only the chain's joints)."""
        self.data = model.createData()
        self.base_frame = base_frame
        """Frame the arm is mounted on (poses are in it)."""
        self.ee_frame = ee_frame
        """TCP frame."""
        self.joint_names: tuple[str, ...] = tuple(model.names[1:])
        """Chain joint names, base to tip."""
        self.nq: int = int(model.nv)
        """Number of chain joints (one value per joint, also for continuous ones)."""
        cont, lo_q, hi_q, idx_q = [], [], [], []
        for j in range(1, model.njoints):
            jm = model.joints[j]
            idx_q.append(int(jm.idx_q))
            cont.append(int(jm.nq) == 2)
            if jm.nq == 2:
                lo_q.append(-math.pi)
                hi_q.append(math.pi)
            else:
                lo_q.append(float(model.lowerPositionLimit[jm.idx_q]))
                hi_q.append(float(model.upperPositionLimit[jm.idx_q]))
        self.continuous: NDArray[np.bool_] = np.array(cont, dtype=bool)
        """``(nq,)``: which chain joints are continuous (angle kept in [-pi, pi))."""
        self._has_continuous = bool(self.continuous.any())
        self._idx_q = np.array(idx_q, dtype=np.intp)
        self.lower: FloatArray = np.array(lo_q, dtype=np.float64)
        """Lower joint limits ``(nq,)`` (-pi for continuous joints)."""
        self.upper: FloatArray = np.array(hi_q, dtype=np.float64)
        """Upper joint limits ``(nq,)`` (pi for continuous joints)."""
        if not (np.all(np.isfinite(self.lower)) and np.all(np.isfinite(self.upper))) or np.any(
            self.upper - self.lower > 4.0 * math.pi + 1e-6
        ):
            raise AnchorValueError(
                f"chain joints need finite limits within 4 pi, got lower={self.lower.tolist()}, "
                f"upper={self.upper.tolist()}"
            )
        if np.any(self.upper < self.lower):
            raise AnchorValueError(f"joint limits cross: {self.lower} > {self.upper}")
        home = (
            np.clip(np.zeros(self.nq), self.lower, self.upper)
            if kw["home_q"] is None
            else np.asarray(kw["home_q"], dtype=np.float64).reshape(-1)
        )
        self.home_q: FloatArray = self._check_q(home, "home_q")
        """Home configuration ``(nq,)``."""
        self._base_fid = _frame_index(pin, model, base_frame)
        self._ee_fid = _frame_index(pin, model, ee_frame)
        R_ee_tcp = np.asarray(kw["ee_rotation"], dtype=np.float64)
        self.R_ee_tcp: FloatArray = R_ee_tcp
        """Rotation ``(3, 3)`` from ``ee_frame`` to anchor's TCP (+x = approach); identity unless
        ``ee_rotation`` was given."""
        if not np.array_equal(R_ee_tcp, np.eye(3)):
            f = model.frames[self._ee_fid]
            tcp = pin.Frame(
                f"{ee_frame}/anchor_tcp",
                f.parentJoint,
                self._ee_fid,
                f.placement * pin.SE3(R_ee_tcp, np.zeros(3)),
                pin.FrameType.OP_FRAME,
            )
            self._ee_fid = model.addFrame(tcp)
            self.data = model.createData()
        pin.framesForwardKinematics(model, self.data, pin.neutral(model))
        T_univ_base = Pose3.from_pinocchio(self.data.oMf[self._base_fid])
        self._T_base_univ = T_univ_base.inverse()
        self._setup_chain()
        self._setup_collisions(gmodel, adjacent, kw)

    def _setup_chain(self) -> None:
        model = self.model
        rots, trans, axes, revolute = [], [], [], []
        for j in range(1, model.njoints):
            jm = model.joints[j]
            kind = jm.shortname()
            place = model.jointPlacements[j]
            rots.append(np.array(place.rotation))
            trans.append(np.array(place.translation))
            fixed_axis = _REVOLUTE.get(kind) or _PRISMATIC.get(kind) or _CONTINUOUS.get(kind)
            if fixed_axis is not None:
                axes.append(np.array(fixed_axis))
            else:
                axes.append(np.array(jm.extract().axis, dtype=np.float64))
            revolute.append(
                kind in _REVOLUTE
                or kind in _CONTINUOUS
                or kind in ("JointModelRevoluteUnaligned", _CONTINUOUS_UNALIGNED)
            )
        self._M_rot = np.array(rots)
        self._M_trans = np.array(trans)
        self._axes = np.array(axes)
        self._revolute = np.array(revolute, dtype=bool)
        self._all_revolute = bool(self._revolute.all())
        self._K = np.array([_skew(a) for a in self._axes])
        self._M_identity = [bool(np.allclose(r, np.eye(3), atol=0.0)) for r in self._M_rot]
        self._axis_index = [
            int(np.argmax(np.abs(a))) if np.count_nonzero(a) == 1 and a.max() == 1.0 else -1
            for a in self._axes
        ]
        self._K2 = np.einsum("kij,kjl->kil", self._K, self._K)
        fee = model.frames[self._ee_fid]
        if fee.parentJoint != model.njoints - 1:
            raise AnchorValueError(f"{self.ee_frame!r} is not attached to the last chain joint")
        self._ee_rot = np.array(fee.placement.rotation)
        self._ee_trans = np.array(fee.placement.translation)
        # Upper bound on the reach from the first joint's origin (triangle inequality).
        origin0 = self._T_base_univ.apply(self._M_trans[0])
        self.first_joint_origin: FloatArray = np.asarray(origin0, dtype=np.float64)
        """Origin of the first chain joint in the base frame [m]."""
        links = [float(np.linalg.norm(t)) for t in self._M_trans[1:]]
        links.append(float(np.linalg.norm(self._ee_trans)))
        stroke = float(np.sum((self.upper - self.lower)[~self._revolute]))
        self.max_reach_m: float = float(sum(links) + stroke)
        """Upper bound [m] on |p_ee - first_joint_origin| over all configurations."""
        q = self.home_q
        Rb, pb, _ = self._fk_arrays(q[None, :])
        ref = self.fk(q)
        if not (
            np.allclose(Rb[0], ref.rotation, atol=1e-9) and np.allclose(pb[0], ref.translation)
        ):
            raise AnchorValueError("internal: batched kinematics disagree with pinocchio")

    def _setup_collisions(
        self, gmodel: Any, adjacent: set[frozenset[str]], kw: Mapping[str, Any]
    ) -> None:
        pin = self._pin
        model = self.model
        if kw["ground_z"] is not None:
            import coal

            gz = float(kw["ground_z"])
            if not math.isfinite(gz):
                raise AnchorValueError(f"ground_z must be finite, got {gz}")
            T_univ_ground = self._T_base_univ.inverse() @ Pose3.from_translation((0.0, 0.0, gz))
            ground = pin.GeometryObject(
                "ground",
                0,
                0,
                T_univ_ground.to_pinocchio(),
                coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0),
            )
            gmodel.addGeometryObject(ground)
        names = []
        for g in gmodel.geometryObjects:
            names.append("ground" if g.name == "ground" else model.frames[g.parentFrame].name)
        ignore = {frozenset(p) for p in kw["ignore_pairs"]}
        srdf = {frozenset(p) for p in kw["srdf_pairs"]}
        pairs = []
        for a, b in itertools.combinations(range(len(gmodel.geometryObjects)), 2):
            ga, gb = gmodel.geometryObjects[a], gmodel.geometryObjects[b]
            if ga.parentJoint == gb.parentJoint:
                continue
            key = frozenset((names[a], names[b]))
            if key in adjacent or key in ignore or key in srdf:
                continue
            fixed = ga.parentJoint == 0 or gb.parentJoint == 0
            is_ground = "ground" in (names[a], names[b])
            if fixed and not is_ground and not kw["body_collision"]:
                continue
            pairs.append((a, b))
        for a, b in pairs:
            gmodel.addCollisionPair(pin.CollisionPair(a, b))
        self.gmodel = gmodel
        """The pinocchio geometry model (with the checked collision pairs)."""
        self.gdata: Any = gmodel.createData() if pairs else None
        """Pinocchio geometry data (``None`` without collision pairs)."""
        self._geom_links = names
        n_samples = int(kw["n_pair_samples"])
        self.always_colliding_pairs: tuple[tuple[str, str], ...] = ()
        """Link pairs dropped because they collided at every sampled configuration."""
        if pairs and n_samples > 0:
            rng = np.random.default_rng(0)
            Q = self.random_configurations(n_samples, rng)
            hits = np.zeros(len(pairs), dtype=np.int64)
            gdata: Any = self.gdata
            for q in Q:
                pin.computeCollisions(model, self.data, gmodel, gdata, self._pin_q(q), False)
                hits += np.array([r.isCollision() for r in gdata.collisionResults])
            drop = np.flatnonzero(hits == n_samples)
            if drop.size:
                self.always_colliding_pairs = tuple(
                    (names[pairs[k][0]], names[pairs[k][1]]) for k in drop
                )
                keep = [p for k, p in enumerate(pairs) if k not in set(drop.tolist())]
                gmodel.removeAllCollisionPairs()
                for a, b in keep:
                    gmodel.addCollisionPair(pin.CollisionPair(a, b))
                pairs = keep
                self.gdata = gmodel.createData()
        self.collision_pairs: tuple[tuple[str, str], ...] = tuple(
            (names[a], names[b]) for a, b in pairs
        )
        """Link-name pairs that are checked, one entry per geometry pair."""

    # ------------------------------------------------------------------------ helpers

    def _check_q(self, q: ArrayLike, name: str = "q") -> FloatArray:
        arr = np.asarray(q, dtype=np.float64).reshape(-1)
        if arr.shape != (self.nq,) or not np.all(np.isfinite(arr)):
            raise AnchorValueError(
                f"{name} must be {self.nq} finite joint values for {self.joint_names}, got {arr}"
            )
        return arr

    def _pin_q(self, q: FloatArray) -> FloatArray:
        """Pinocchio's configuration ``(model.nq,)`` of chain values ``(nq,)`` (cos, sin pairs)."""
        if not self._has_continuous:
            return q
        out = np.empty(self.model.nq)
        c = self.continuous
        out[self._idx_q[~c]] = q[~c]
        out[self._idx_q[c]] = np.cos(q[c])
        out[self._idx_q[c] + 1] = np.sin(q[c])
        return out

    def _joint_distance(self, Q: FloatArray, q: FloatArray) -> FloatArray:
        """``(B,)`` joint-space distances of ``Q`` from ``q`` (continuous joints the short way)."""
        d = Q - q
        if self._has_continuous:
            c = self.continuous
            d[:, c] = np.mod(d[:, c] + math.pi, 2.0 * math.pi) - math.pi
        return np.asarray(np.linalg.norm(d, axis=1), dtype=np.float64)

    def project(self, Q: ArrayLike) -> FloatArray:
        """Configurations ``(..., nq)`` clipped into the limits, continuous ones wrapped to +-pi."""
        arr = np.asarray(Q, dtype=np.float64)
        if self._has_continuous:
            arr = arr.copy()
            c = self.continuous
            arr[..., c] = np.mod(arr[..., c] + math.pi, 2.0 * math.pi) - math.pi
        return np.asarray(np.clip(arr, self.lower, self.upper), dtype=np.float64)

    def within_limits(self, q: ArrayLike, tol: float = 1e-9) -> bool:
        """Whether ``q`` ``(nq,)`` respects the joint limits."""
        arr = self._check_q(q)
        return bool(np.all(arr >= self.lower - tol) and np.all(arr <= self.upper + tol))

    def random_configurations(self, n: int, rng: np.random.Generator | int | None) -> FloatArray:
        """``n`` configurations ``(n, nq)`` drawn uniformly within the limits."""
        gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        return np.asarray(
            self.lower + gen.random((n, self.nq)) * (self.upper - self.lower), dtype=np.float64
        )

    # ------------------------------------------------------------------------ kinematics

    def fk(self, q: ArrayLike, frame: str | None = None) -> Pose3:
        """T_base_frame at ``q`` (default frame: the TCP), via pinocchio.

        Raises:
            AnchorValueError: Bad ``q`` or an unknown frame.
        """
        pin = self._pin
        arr = self._check_q(q)
        fid = self._ee_fid if frame is None else self._frame_id(frame)
        pin.forwardKinematics(self.model, self.data, self._pin_q(arr))
        oMf = pin.updateFramePlacement(self.model, self.data, fid)
        return self._T_base_univ @ Pose3.from_pinocchio(oMf)

    def _frame_id(self, frame: str) -> int:
        if not self.model.existFrame(frame):
            raise AnchorValueError(
                f"frame {frame!r} is not in the model; known: "
                + ", ".join(sorted({f.name for f in self.model.frames}))
            )
        return _frame_index(self._pin, self.model, frame)

    def frame_placements(self, q: ArrayLike, frames: Sequence[str]) -> dict[str, Pose3]:
        """T_base_frame ``{frame: Pose3}`` for several frames (e.g. ``"camera"``) at ``q``."""
        pin = self._pin
        arr = self._check_q(q)
        ids = [self._frame_id(f) for f in frames]
        pin.framesForwardKinematics(self.model, self.data, self._pin_q(arr))
        return {
            f: self._T_base_univ @ Pose3.from_pinocchio(self.data.oMf[i])
            for f, i in zip(frames, ids, strict=True)
        }

    def link_boxes(self) -> tuple[tuple[str, Pose3, FloatArray, FloatArray, bool], ...]:
        """The moving links' collision geometries as boxes: ``(link, T_link_geom, lo, hi, hand)``.

        Each geometry's local axis-aligned bounding box (exact for a box, conservative for a
        cylinder, sphere or mesh) in its own frame, ``T_link_geom`` its placement in the parent
        frame ``link``; ``hand`` marks geometries carried by the last chain joint (the wrist
        link, fingers, a wrist camera). Geometries fixed to the base (a mobile base's body) are
        left out: the base's footprint covers them.
        """
        cached = getattr(self, "_link_boxes", None)
        if cached is not None:
            return cast("tuple[tuple[str, Pose3, FloatArray, FloatArray, bool], ...]", cached)
        out = []
        last = self.model.njoints - 1
        for g in self.gmodel.geometryObjects:
            if g.parentJoint == 0 or g.name == "ground":
                continue
            shape = g.geometry
            shape.computeLocalAABB()
            box = shape.aabb_local
            out.append(
                (
                    self.model.frames[g.parentFrame].name,
                    Pose3.from_pinocchio(g.placement),
                    np.array(box.min_, dtype=np.float64),
                    np.array(box.max_, dtype=np.float64),
                    bool(g.parentJoint == last),
                )
            )
        self._link_boxes = tuple(out)
        return self._link_boxes

    def body_boxes(self) -> tuple[tuple[str, Pose3, FloatArray, FloatArray], ...]:
        """The fixed collision geometries (a mobile base's body) as boxes: ``(name, T_base_geom, lo, hi)``.

        The geometries on no moving joint (the trunk, hips, legs and head of a legged base)
        except the ground plane, each as its local axis-aligned bounding box (``lo``, ``hi``
        ``(3,)`` [m]) placed in the base frame by ``T_base_geom``: what a load carried in the
        hand must keep clear of (:meth:`link_boxes` has the moving links).
        """
        cached = getattr(self, "_body_boxes", None)
        if cached is not None:
            return cast("tuple[tuple[str, Pose3, FloatArray, FloatArray], ...]", cached)
        out = []
        for g in self.gmodel.geometryObjects:
            if g.parentJoint != 0 or g.name == "ground":
                continue
            shape = g.geometry
            shape.computeLocalAABB()
            box = shape.aabb_local
            out.append(
                (
                    str(g.name),
                    self._T_base_univ @ Pose3.from_pinocchio(g.placement),
                    np.array(box.min_, dtype=np.float64),
                    np.array(box.max_, dtype=np.float64),
                )
            )
        self._body_boxes = tuple(out)
        return self._body_boxes

    def points_near_links(
        self, q: ArrayLike, points: ArrayLike, margin_m: float, *, hand: bool = True
    ) -> int:
        """How many ``points`` ``(N, 3)`` (base frame) lie within ``margin_m`` of the moving links.

        Inside a link geometry's bounding box (:meth:`link_boxes`) grown by ``margin_m`` [m]:
        the test a planner makes of an arm configuration against an observed cloud.
        ``hand=False`` leaves out the geometries carried by the last joint.

        Raises:
            AnchorValueError: Bad ``q``, points not ``(N, 3)`` finite, or a negative margin.
        """
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3 or not np.all(np.isfinite(pts)):
            raise AnchorValueError(f"points must be a finite (N, 3) array, got shape {pts.shape}")
        if not (math.isfinite(margin_m) and margin_m >= 0.0):
            raise AnchorValueError(f"margin_m must be a finite length >= 0, got {margin_m!r}")
        boxes = [b for b in self.link_boxes() if hand or not b[4]]
        if pts.shape[0] == 0 or not boxes:
            return 0
        placed = self.frame_placements(q, sorted({b[0] for b in boxes}))
        hit = np.zeros(pts.shape[0], dtype=bool)
        for link, T_link_geom, lo, hi, _ in boxes:
            T = placed[link] @ T_link_geom
            local = (pts - T.translation) @ T.rotation
            hit |= np.all((local >= lo - margin_m) & (local <= hi + margin_m), axis=1)
        return int(np.count_nonzero(hit))

    def _fk_arrays(
        self, Q: FloatArray, with_jacobian: bool = False
    ) -> tuple[FloatArray, FloatArray, FloatArray | None]:
        """Batched chain FK: rotations ``(B, 3, 3)``, positions ``(B, 3)`` [, J ``(B, 6, nq)``].

        Products of the batch with one fixed matrix or vector run as one BLAS product of the
        ``(3 B, 3)`` stacked rows (the same rows through the same kernel: the same bits as the
        ``(B, 3, 3)`` broadcast product, which loops over the batch; this runs once per IK
        iteration).
        """
        B = Q.shape[0]
        nq = self.nq
        # the base rotation / translation repeated B times (np.broadcast_to(...).copy(): the same
        # C-contiguous array, without broadcast_to's Python-level set-up)
        R = np.empty((B, 3, 3))
        R[...] = self._T_base_univ.rotation
        p = np.empty((B, 3))
        p[...] = self._T_base_univ.translation
        J = O = None
        if with_jacobian:
            J = np.empty((B, 6, nq))
            O = np.empty((B, 3, nq))
        for k in range(nq):
            p = p + (R.reshape(3 * B, 3) @ self._M_trans[k]).reshape(B, 3)
            if not self._M_identity[k]:
                R = (R.reshape(3 * B, 3) @ self._M_rot[k]).reshape(B, 3, 3)
            qk = Q[:, k]
            a = self._axis_index[k]
            if self._revolute[k]:
                s, c = np.sin(qk)[:, None], np.cos(qk)[:, None]
                if a >= 0:
                    # R @ R_axis(q) only mixes the two columns orthogonal to the axis.
                    i, j = (a + 1) % 3, (a + 2) % 3
                    ci, cj = R[:, :, i], R[:, :, j]
                    new_i = c * ci + s * cj
                    new_j = c * cj - s * ci
                    R[:, :, i] = new_i
                    R[:, :, j] = new_j
                else:
                    Rj = (
                        np.eye(3) + s[:, :, None] * self._K[k] + (1.0 - c)[:, :, None] * self._K2[k]
                    )
                    R = R @ Rj
            else:
                p = p + (R.reshape(3 * B, 3) @ self._axes[k]).reshape(B, 3) * qk[:, None]
            if J is not None and O is not None:
                # the joint axis in the base frame goes to J's angular rows (linear for a slider)
                J[:, 3:, k] = (
                    R[:, :, a] if a >= 0 else (R.reshape(3 * B, 3) @ self._axes[k]).reshape(B, 3)
                )
                O[:, :, k] = p
        p_ee = p + (R.reshape(3 * B, 3) @ self._ee_trans).reshape(B, 3)
        R_ee = (R.reshape(3 * B, 3) @ self._ee_rot).reshape(B, 3, 3)
        if J is None or O is None:
            return R_ee, p_ee, None
        # revolute columns: w x (p_ee - o), np.cross written out with numpy's own operation
        # order (same bits, without its per-call axis handling); prismatic columns: (w, 0)
        r = p_ee[:, :, None] - O
        w0, w1, w2 = J[:, 3], J[:, 4], J[:, 5]
        r0, r1, r2 = r[:, 0], r[:, 1], r[:, 2]
        J[:, 0] = w1 * r2 - w2 * r1
        J[:, 1] = w2 * r0 - w0 * r2
        J[:, 2] = w0 * r1 - w1 * r0
        if not self._all_revolute:
            slide = ~self._revolute
            J[:, :3, slide] = J[:, 3:, slide]
            J[:, 3:, slide] = 0.0
        return R_ee, p_ee, J

    def fk_batch(self, Q: ArrayLike) -> FloatArray:
        """T_base_ee ``(B, 4, 4)`` for configurations ``(B, nq)`` (vectorised numpy)."""
        arr = np.asarray(Q, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != self.nq or not np.all(np.isfinite(arr)):
            raise AnchorValueError(f"Q must be finite (B, {self.nq}), got shape {arr.shape}")
        R, p, _ = self._fk_arrays(arr)
        T = np.zeros((arr.shape[0], 4, 4))
        T[:, :3, :3] = R
        T[:, :3, 3] = p
        T[:, 3, 3] = 1.0
        return T

    def ik_batch(
        self,
        R_target: FloatArray | None,
        p_target: FloatArray,
        Q0: FloatArray,
        *,
        max_iterations: int = 60,
        tol_position_m: float = 1e-5,
        tol_rotation_rad: float = 1e-4,
        rotation_weight_m: float = 0.25,
        stall_iterations: int = 10,
        damping: float = 0.1,
        max_step_rad: float = 1.0,
    ) -> tuple[FloatArray, BoolArray, FloatArray, FloatArray, NDArray[np.int64]]:
        """Vectorised projected Levenberg-Marquardt IK for ``B`` independent targets.

        Args:
            R_target: Target rotations ``(B, 3, 3)`` in the base frame, or ``None`` for
                position-only IK.
            p_target: Target TCP positions ``(B, 3)`` [m] in the base frame.
            Q0: Initial configurations ``(B, nq)``.
            max_iterations: Iteration cap per target.
            tol_position_m: Position tolerance [m].
            tol_rotation_rad: Rotation tolerance [rad].
            rotation_weight_m: Length [m] that makes 1 rad of rotation error cost as much as
                that much position error.
            stall_iterations: Stop a target whose error has not dropped 1 % in this many
                iterations (a local minimum at the limits).
            damping: Scale of the error-dependent damping ``damping * E(q) + 1e-6``.
            max_step_rad: Largest joint step per iteration [rad or m].

        Returns:
            ``(Q, converged, position_error_m, rotation_error_rad, iterations)``; every ``Q``
            row is within the limits.
        """
        Q = self.project(np.array(Q0, dtype=np.float64))
        B = Q.shape[0]
        pos_only = R_target is None
        m = 3 if pos_only else 6
        weights = np.ones(m)
        if not pos_only:
            weights[3:] = rotation_weight_m**2
        err_p = np.full(B, np.inf)
        err_r = np.zeros(B)
        converged = np.zeros(B, dtype=bool)
        iters = np.zeros(B, dtype=np.int64)
        eye = np.eye(self.nq)
        # The active rows' state is carried compacted (configurations, targets, best cost, stall
        # count) and a row's outputs are written once, when it stops: the values the per-
        # iteration gathers from and scatters to the (B,) arrays gave, with fewer operations.
        active = np.arange(B)
        q = Q[active]
        p_t = p_target[active]
        R_t = None if R_target is None else R_target[active]
        best = np.full(B, np.inf)
        since = np.zeros(B, dtype=np.int64)
        for it in range(max_iterations + 1):
            if active.size == 0:
                break
            R, p, J_full = self._fk_arrays(q, with_jacobian=True)
            assert J_full is not None
            J = J_full
            e = np.empty((active.size, m))
            e[:, :3] = p_t - p
            if R_t is not None:
                e[:, 3:] = rotation_log_batch(R_t @ R.transpose(0, 2, 1))
            else:
                J = np.ascontiguousarray(J[:, :3, :])  # the layout J[keep] gives
            # np.linalg.norm(x, axis=1) is sqrt(add.reduce(x * x, axis=1)) for real x
            e_p = e[:, :3]
            ep = np.sqrt(np.add.reduce(e_p * e_p, axis=1))
            if pos_only:
                er = np.zeros(active.size)
            else:
                e_r = e[:, 3:]
                er = np.sqrt(np.add.reduce(e_r * e_r, axis=1))
            done = (ep <= tol_position_m) & (er <= tol_rotation_rad)
            cost = 0.5 * np.einsum("bi,i,bi->b", e, weights, e)
            improved = cost < 0.99 * best
            best = np.where(improved, cost, best)
            since = np.where(improved, 0, since + 1)
            stalled = since >= stall_iterations
            keep = ~(done | stalled)
            last = it == max_iterations or not np.any(keep)
            if last or not keep.all():
                out = slice(None) if last else ~keep
                rows = active[out]
                err_p[rows] = ep[out]
                err_r[rows] = er[out]
                converged[active[done]] = True
                Q[rows] = q[out]
                iters[rows] = it
                if last:
                    break
                active, q, J, e, cost = active[keep], q[keep], J[keep], e[keep], cost[keep]
                p_t, best, since = p_t[keep], best[keep], since[keep]
                if R_t is not None:
                    R_t = R_t[keep]
            JtW = J.transpose(0, 2, 1) * weights[None, None, :]
            H = JtW @ J + (damping * cost + 1e-6)[:, None, None] * eye
            g = np.einsum("bij,bj->bi", JtW, e)
            dq = np.linalg.solve(H, g[:, :, None])[:, :, 0]
            step = np.abs(dq).max(axis=1, keepdims=True)
            dq = dq * np.minimum(1.0, max_step_rad / np.maximum(step, 1e-300))
            q = self.project(q + dq)
        return Q, converged, err_p, err_r, iters

    def ik(
        self,
        T_base_ee: Pose3,
        *,
        q0: ArrayLike | None = None,
        rng: np.random.Generator | int | None = None,
        restarts: int = 32,
        position_only: bool = False,
        check_collision: bool = True,
        max_iterations: int = 60,
        tol_position_m: float = 1e-5,
        tol_rotation_rad: float = 1e-4,
    ) -> IKResult:
        """Inverse kinematics for one TCP pose in the base frame, from ``restarts`` seeds.

        Seeds are ``q0`` (or ``home_q``) and ``restarts - 1`` uniform random configurations,
        solved in two vectorised stages (``q0`` and 3 random seeds, then the rest, only if the
        first stage found nothing); of a stage's converged (and, with ``check_collision``,
        collision-free) solutions the one nearest to ``q0`` in joint space is returned.

        Args:
            T_base_ee: Target TCP pose in ``base_frame``.
            q0: Preferred/initial configuration ``(nq,)``.
            rng: Seed or generator for the random restarts (``None`` = seed 0: deterministic).
            restarts: Number of initial configurations (>= 1). The second stage runs only when
                the first four seeds fail, so reachable poses cost the same for any value (on the
                X5: median 4.8 ms CPU; 8 restarts solve 91 % of reachable poses, 32 all of 100).
            position_only: Ignore the orientation.
            check_collision: Reject solutions in collision.
            max_iterations: Iteration cap per seed.
            tol_position_m: Position tolerance [m].
            tol_rotation_rad: Rotation tolerance [rad].

        Returns:
            An :class:`IKResult`; failures are results, not exceptions.

        Raises:
            AnchorValueError: Bad ``q0`` or ``restarts``.
        """
        if restarts < 1:
            raise AnchorValueError(f"restarts must be >= 1, got {restarts}")
        start = self.home_q if q0 is None else self._check_q(q0, "q0")
        gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng or 0)
        Q0_all = np.vstack([start[None, :], self.random_configurations(restarts - 1, gen)])
        total = 0
        any_converged = False
        best: tuple[float, FloatArray, float, float] | None = None
        # Two stages: q0 and a few random seeds first (most reachable poses end here), then the
        # remaining seeds. Within a stage the solution nearest to q0 wins.
        first = min(restarts, 4)
        for lo, hi in ((0, first), (first, restarts)):
            if hi <= lo:
                continue
            n = hi - lo
            R_t = None if position_only else np.broadcast_to(T_base_ee.rotation, (n, 3, 3))
            Q, ok, ep, er, it = self.ik_batch(
                None if R_t is None else np.ascontiguousarray(R_t),
                np.ascontiguousarray(np.broadcast_to(T_base_ee.translation, (n, 3))),
                Q0_all[lo:hi],
                max_iterations=max_iterations,
                tol_position_m=tol_position_m,
                tol_rotation_rad=tol_rotation_rad,
            )
            total += int(it.sum())
            order = np.argsort(self._joint_distance(Q, start), kind="stable")
            for k in order:
                if not ok[k]:
                    continue
                any_converged = True
                if check_collision and self.in_collision(Q[k]):
                    continue
                return IKResult(
                    IKStatus.SUCCEEDED, Q[k].copy(), float(ep[k]), float(er[k]), total, hi
                )
            cost = ep + 0.25 * er
            k = int(np.argmin(cost))
            if best is None or cost[k] < best[0]:
                best = (float(cost[k]), Q[k].copy(), float(ep[k]), float(er[k]))
        assert best is not None
        status = IKStatus.IN_COLLISION if any_converged else IKStatus.NOT_CONVERGED
        return IKResult(status, best[1], best[2], best[3], total, restarts)

    def ik_many(
        self,
        T_base_ee: Sequence[Pose3],
        *,
        restarts: int = 32,
        position_only: bool = False,
        check_collision: bool = True,
        max_iterations: int = 60,
        tol_position_m: float = 1e-5,
        tol_rotation_rad: float = 1e-4,
    ) -> list[IKResult]:
        """:meth:`ik` (default ``q0`` and seed) for many poses in one vectorised solve per stage.

        Every pose's seeds go into one :meth:`ik_batch` call (its rows are independent), and
        each pose's solution is picked as :meth:`ik` picks it, so the results are those of
        ``[ik(T, restarts=restarts, ...) for T in T_base_ee]`` at a fraction of the Python
        overhead when many candidate poses are checked.

        Raises:
            AnchorValueError: Bad ``restarts``.
        """
        if restarts < 1:
            raise AnchorValueError(f"restarts must be >= 1, got {restarts}")
        poses = list(T_base_ee)
        n = len(poses)
        start = self.home_q
        Q0_all = np.vstack(
            [start[None, :], self.random_configurations(restarts - 1, np.random.default_rng(0))]
        )
        results: list[IKResult | None] = [None] * n
        totals = [0] * n
        any_converged = [False] * n
        best: list[tuple[float, FloatArray, float, float] | None] = [None] * n
        pending = list(range(n))
        first = min(restarts, 4)
        for lo, hi in ((0, first), (first, restarts)):
            if hi <= lo or not pending:
                continue
            m = hi - lo
            R_t = (
                None
                if position_only
                else np.repeat(np.stack([poses[i].rotation for i in pending]), m, axis=0)
            )
            p_t = np.repeat(np.stack([poses[i].translation for i in pending]), m, axis=0)
            Q, ok, ep, er, it = self.ik_batch(
                R_t,
                p_t,
                np.tile(Q0_all[lo:hi], (len(pending), 1)),
                max_iterations=max_iterations,
                tol_position_m=tol_position_m,
                tol_rotation_rad=tol_rotation_rad,
            )
            still = []
            for j, i in enumerate(pending):
                rows = slice(j * m, (j + 1) * m)
                Qi, oki, epi, eri = Q[rows], ok[rows], ep[rows], er[rows]
                totals[i] += int(it[rows].sum())
                order = np.argsort(self._joint_distance(Qi, start), kind="stable")
                for k in order:
                    if not oki[k]:
                        continue
                    any_converged[i] = True
                    if check_collision and self.in_collision(Qi[k]):
                        continue
                    results[i] = IKResult(
                        IKStatus.SUCCEEDED,
                        Qi[k].copy(),
                        float(epi[k]),
                        float(eri[k]),
                        totals[i],
                        hi,
                    )
                    break
                if results[i] is not None:
                    continue
                cost = epi + 0.25 * eri
                k = int(np.argmin(cost))
                prev = best[i]
                if prev is None or cost[k] < prev[0]:
                    best[i] = (float(cost[k]), Qi[k].copy(), float(epi[k]), float(eri[k]))
                still.append(i)
            pending = still
        out: list[IKResult] = []
        for i in range(n):
            res = results[i]
            if res is None:
                b = best[i]
                assert b is not None
                status = IKStatus.IN_COLLISION if any_converged[i] else IKStatus.NOT_CONVERGED
                res = IKResult(status, b[1], b[2], b[3], totals[i], restarts)
            out.append(res)
        return out

    # ------------------------------------------------------------------------ collisions

    def in_collision(self, q: ArrayLike) -> bool:
        """Whether any checked pair collides at ``q`` (self, body, ground)."""
        if self.gdata is None:
            return False
        arr = self._check_q(q)
        return bool(
            self._pin.computeCollisions(
                self.model, self.data, self.gmodel, self.gdata, self._pin_q(arr), True
            )
        )

    def is_collision_free(self, q: ArrayLike) -> bool:
        """``not in_collision(q)``."""
        return not self.in_collision(q)

    def collision_free_batch(self, Q: ArrayLike) -> BoolArray:
        """``(B,)`` booleans: is each configuration ``(B, nq)`` collision-free."""
        arr = np.asarray(Q, dtype=np.float64)
        out = np.ones(arr.shape[0], dtype=bool)
        if self.gdata is None:
            return out
        pin, model, data, gm, gd = self._pin, self.model, self.data, self.gmodel, self.gdata
        for i in range(arr.shape[0]):
            out[i] = not pin.computeCollisions(model, data, gm, gd, self._pin_q(arr[i]), True)
        return out

    def clearance(self, q: ArrayLike) -> Clearance:
        """Distance of the closest checked pair at ``q`` (coal distance queries).

        Raises:
            AnchorValueError: The model has no collision pairs.
        """
        if self.gdata is None or not self.collision_pairs:
            raise AnchorValueError("this ArmModel has no collision pairs to measure")
        arr = self._check_q(q)
        pin = self._pin
        pin.computeDistances(self.model, self.data, self.gmodel, self.gdata, self._pin_q(arr))
        d = np.array([r.min_distance for r in self.gdata.distanceResults])
        k = int(np.argmin(d))
        pair = self.gmodel.collisionPairs[k]
        return Clearance(float(d[k]), self._geom_links[pair.first], self._geom_links[pair.second])


def _frame_index(pin: Any, model: Any, name: str) -> int:
    """Index of frame ``name``; a link's body frame wins over a joint of the same name."""
    matches = [i for i, f in enumerate(model.frames) if f.name == name]
    if len(matches) == 1:
        return matches[0]
    rank = {pin.FrameType.BODY: 0, pin.FrameType.OP_FRAME: 1, pin.FrameType.FIXED_JOINT: 2}
    return min(matches, key=lambda i: rank.get(model.frames[i].type, 3))


def _options(
    body_collision: bool,
    ground_z: float | None,
    locked_joints: Mapping[str, float] | None,
    home_q: Sequence[float] | None,
    package_dirs: Sequence[str | Path],
    ignore_pairs: Iterable[tuple[str, str]],
    n_pair_samples: int,
    check_collisions: bool,
    srdf: str | Path | None,
    ee_rotation: str | ArrayLike | None,
) -> dict[str, Any]:
    """The loader options as plain data (what a pickled ArmModel carries to rebuild itself)."""
    return {
        "body_collision": body_collision,
        "ground_z": ground_z,
        "locked_joints": dict(locked_joints or {}),
        "home_q": None if home_q is None else list(home_q),
        "package_dirs": [str(d) for d in package_dirs],
        "ignore_pairs": [tuple(p) for p in ignore_pairs],
        "n_pair_samples": n_pair_samples,
        "check_collisions": check_collisions,
        "srdf_pairs": [] if srdf is None else srdf_disabled_pairs(srdf),
        "ee_rotation": approach_rotation(ee_rotation).tolist(),
    }


def _rebuild(path: str | None, xml: str | None, base: str, ee: str, kw: dict[str, Any]) -> ArmModel:
    text = UrdfText.from_file(path) if path is not None else UrdfText.from_string(xml or "")
    return ArmModel._load(text, base, ee, kw)
