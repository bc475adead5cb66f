"""The four action primitives (paper §III-D), built only on :mod:`anchor.interfaces`.

``obj_find`` (:class:`ObjFind`), ``align`` (:class:`Align`), ``grasp`` (:class:`Grasp`, Eq. 11)
and ``place`` (:class:`Place`) share the :class:`Primitive` driver and the :class:`WorldModel`
(A_t, S_t, x̂_o); every adapter call goes through :class:`GuardedRobot` (timeouts, wrapped errors).
"""

from anchor.primitives.align import Align as Align
from anchor.primitives.context import Deadline as Deadline
from anchor.primitives.context import Primitive as Primitive
from anchor.primitives.context import PrimitiveConfig as PrimitiveConfig
from anchor.primitives.context import PrimitiveResult as PrimitiveResult
from anchor.primitives.context import PrimitiveStatus as PrimitiveStatus
from anchor.primitives.context import WorldModel as WorldModel
from anchor.primitives.context import seat_on_pads as seat_on_pads
from anchor.primitives.find import ObjFind as ObjFind
from anchor.primitives.grasp import Grasp as Grasp
from anchor.primitives.grasp import GraspScores as GraspScores
from anchor.primitives.grasp import score_grasps as score_grasps
from anchor.primitives.grasp import tilt_penalty as tilt_penalty
from anchor.primitives.guard import AdapterTimeouts as AdapterTimeouts
from anchor.primitives.guard import GuardedRobot as GuardedRobot
from anchor.primitives.guard import call_with_timeout as call_with_timeout
from anchor.primitives.place import Place as Place

__all__ = [
    "AdapterTimeouts",
    "Align",
    "Deadline",
    "Grasp",
    "GraspScores",
    "GuardedRobot",
    "ObjFind",
    "Place",
    "Primitive",
    "PrimitiveConfig",
    "PrimitiveResult",
    "PrimitiveStatus",
    "WorldModel",
    "call_with_timeout",
    "score_grasps",
    "seat_on_pads",
    "tilt_penalty",
]
