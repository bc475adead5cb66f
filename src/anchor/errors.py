"""The one exception hierarchy of anchor.

Every exception anchor raises derives from :class:`AnchorError`. Subclasses also derive from the
matching builtin (``AnchorValueError`` is a ``ValueError``), so ``except ValueError`` in user code
keeps working. Backend exceptions (pinocchio, coal, unified-planning, a user's adapter) are wrapped,
never leaked. Expected outcomes (an unsolvable plan, an infeasible base pose, an empty grasp) are
result values, not exceptions.
"""

from __future__ import annotations

import importlib
from types import ModuleType


class AnchorError(Exception):
    """Root of every error anchor raises."""


class AnchorValueError(AnchorError, ValueError):
    """An argument has the right type but a bad value (NaN, wrong shape, out of range, unknown)."""


class AnchorTypeError(AnchorError, TypeError):
    """An argument has the wrong type."""


class AnchorConfigError(AnchorValueError):
    """A configuration file or mapping does not validate; the message names the bad field."""


class AnchorParseError(AnchorValueError):
    """Untrusted text (an instruction, a language model's reply, PDDL) could not be parsed."""


class AnchorPlanningError(AnchorError, RuntimeError):
    """The planner backend could not be run (missing binary, crash); not "no plan exists"."""


class AnchorAdapterError(AnchorError, RuntimeError):
    """A user-supplied adapter (controller, perception, language model) raised or misbehaved."""


class AnchorTimeoutError(AnchorError, TimeoutError):
    """An adapter or a backend did not answer within its timeout."""


class AnchorDependencyError(AnchorError, ImportError):
    """An optional dependency is missing; the message names the extra to install."""


def require(module: str, extra: str) -> ModuleType:
    """Import an optional dependency or explain how to install it.

    Args:
        module: Importable module name, e.g. ``"httpx"``.
        extra: The anchor extra that provides it, e.g. ``"llm"``.

    Returns:
        The imported module.

    Raises:
        AnchorDependencyError: The module is not installed; the message gives the pip command.
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise AnchorDependencyError(
            f"{module!r} is required for this feature but is not installed; "
            f"install it with: pip install 'anchor-robotics[{extra}]'"
        ) from exc
