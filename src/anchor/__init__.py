"""anchor: physically grounded closed-loop mobile manipulation (the ANCHOR framework).

The three mechanisms live in their own subpackages: :mod:`anchor.predicates` and
:mod:`anchor.planning` (physically anchored task planning), :mod:`anchor.reachability` and
:mod:`anchor.alignment` (operability-aware base alignment), :mod:`anchor.recovery`
(minimum-responsible-layer recovery). Users implement :mod:`anchor.interfaces` for their robot.
"""

from __future__ import annotations

import logging

from anchor.errors import (
    AnchorAdapterError as AnchorAdapterError,
)
from anchor.errors import (
    AnchorConfigError as AnchorConfigError,
)
from anchor.errors import (
    AnchorDependencyError as AnchorDependencyError,
)
from anchor.errors import (
    AnchorError as AnchorError,
)
from anchor.errors import (
    AnchorParseError as AnchorParseError,
)
from anchor.errors import (
    AnchorPlanningError as AnchorPlanningError,
)
from anchor.errors import (
    AnchorTimeoutError as AnchorTimeoutError,
)
from anchor.errors import (
    AnchorTypeError as AnchorTypeError,
)
from anchor.errors import (
    AnchorValueError as AnchorValueError,
)
from anchor.geometry import AABB as AABB
from anchor.geometry import Box2 as Box2
from anchor.geometry import Pose2 as Pose2
from anchor.geometry import Pose3 as Pose3

__version__ = "0.1.0"

logging.getLogger("anchor").addHandler(logging.NullHandler())
