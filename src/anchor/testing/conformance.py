"""The adapter conformance checks as pytest tests.

Point it at your adapters with a factory, ``module:function``, called without arguments and
returning a :class:`~anchor.interfaces.Robot` or a mapping of adapters (keys ``base``, ``arm``,
``perception``, ``grasps``, ``language_model``, ``model``; see
:func:`~anchor.testing.checks.run_conformance`)::

    ANCHOR_CONFORMANCE_FACTORY=my_robot.adapters:make_robot pytest --pyargs anchor.testing.conformance

Optional: ``ANCHOR_CONFORMANCE_QUERIES="red mug,bowl"`` (phrases for the perception checks) and
``ANCHOR_CONFORMANCE_TIMEOUT_S=10`` (per-call timeout). Without a factory the suite checks the
scripted robot of :mod:`anchor.testing` (a self-test of the suite). One test per check; checks of
adapters the factory does not provide are skipped.
"""

from __future__ import annotations

import importlib
import os
import re
from collections.abc import Callable
from typing import Any

import pytest

from anchor.errors import AnchorValueError
from anchor.testing.checks import CHECKS, ConformanceReport, run_conformance

__all__ = ["FACTORY_ENV", "load_factory", "report_from_environment"]

FACTORY_ENV = "ANCHOR_CONFORMANCE_FACTORY"
"""Environment variable naming the adapter factory, ``module:function``."""

_SPEC = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")


def load_factory(spec: str) -> Callable[[], Any]:
    """Import the factory named ``module:function``.

    Raises:
        AnchorValueError: Malformed spec, module not importable or no such callable.
    """
    if not _SPEC.match(spec):
        raise AnchorValueError(f"{FACTORY_ENV}={spec!r} must look like 'package.module:function'")
    module_name, func_name = spec.split(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise AnchorValueError(
            f"cannot import {module_name!r} named by {FACTORY_ENV}: {exc}"
        ) from exc
    factory = getattr(module, func_name, None)
    if not callable(factory):
        raise AnchorValueError(f"{module_name!r} has no callable {func_name!r}")
    return factory  # type: ignore[no-any-return]


def _scripted() -> Any:
    from anchor.testing.scripted import ScriptedLanguageModel, ScriptedScene

    scene = ScriptedScene()
    scene.add_object("orange", "orange", (0.8, 0.0, 0.45), (0.07, 0.07, 0.07))
    return {**_robot_parts(scene.robot()), "language_model": ScriptedLanguageModel([], "ok")}


def _robot_parts(robot: Any) -> dict[str, Any]:
    return {
        "base": robot.base,
        "arm": robot.arm,
        "perception": robot.perception,
        "grasps": robot.grasps,
        "model": robot.model,
    }


def report_from_environment() -> ConformanceReport:
    """Run the checks on the adapters the environment names (the scripted robot by default)."""
    spec = os.environ.get(FACTORY_ENV, "").strip()
    adapters = load_factory(spec)() if spec else _scripted()
    raw = os.environ.get("ANCHOR_CONFORMANCE_QUERIES", "orange,bowl")
    queries = tuple(q.strip() for q in raw.split(",") if q.strip())
    timeout = float(os.environ.get("ANCHOR_CONFORMANCE_TIMEOUT_S", "10"))
    return run_conformance(adapters, queries=queries, timeout_s=timeout)


@pytest.fixture(scope="module")
def conformance_report() -> ConformanceReport:
    """The report for the adapters named by the environment."""
    return report_from_environment()


@pytest.mark.parametrize("name", [name for name, _, _ in CHECKS])
def test_conformance(name: str, conformance_report: ConformanceReport) -> None:
    """One conformance check."""
    for bad in conformance_report.checks:
        if bad.name.endswith(".type") and bad.passed is False:
            pytest.fail(bad.message)
    check = conformance_report.check(name)
    if check.passed is None:
        pytest.skip(check.message)
    assert check.passed, f"{name}: {check.message}"
