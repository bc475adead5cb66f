"""docs/configuration.md lists every field of every config dataclass with its current default.

The tables between the ``BEGIN GENERATED`` / ``END GENERATED`` markers are generated from the
code: field names, defaults and the per-field docstrings (which carry units and effect). If this
test fails, regenerate the page with ``python tests/test_config_reference.py`` and commit it.
"""

from __future__ import annotations

import ast
import dataclasses
import enum
import importlib
import inspect
import math
import re
import sys
import textwrap
from pathlib import Path

PAGE = Path(__file__).resolve().parents[1] / "docs" / "configuration.md"
BEGIN = "<!-- BEGIN GENERATED: python tests/test_config_reference.py -->"
END = "<!-- END GENERATED -->"

# (section title, [public import path, ...]); dataclasses get field tables, callables get their
# keyword parameters (defaults from the signature, text from the "Args:" docstring section).
SECTIONS: list[tuple[str, list[str]]] = [
    ("Predicates: G(A_t)", ["anchor.predicates.Thresholds", "anchor.world.TrackerConfig"]),
    (
        "Planning",
        [
            "anchor.planning.FastDownwardPlanner",
            "anchor.planning.ReferencePlanner",
            "anchor.planning.LLMProblemGenerator",
            "anchor.planning.llm.OpenAIChatModel",
        ],
    ),
    (
        "Reachability shell",
        ["anchor.reachability.sampling.SamplingConfig", "anchor.reachability.fit.fit_shell"],
    ),
    (
        "Base alignment",
        [
            "anchor.alignment.RefinerConfig",
            "anchor.alignment.StageConfig",
            "anchor.alignment.ParticleSwarm",
        ],
    ),
    (
        "Recovery, primitives and the agent",
        [
            "anchor.agent.AgentConfig",
            "anchor.recovery.RecoveryConfig",
            "anchor.primitives.PrimitiveConfig",
            "anchor.primitives.AdapterTimeouts",
        ],
    ),
    ("Simulator", ["anchor.sim.SimSettings"]),
    (
        "Go2 + ARX X5 adapters",
        [
            "anchor.robots.go2_arx.adapters.BaseControllerConfig",
            "anchor.robots.go2_arx.adapters.ArmControllerConfig",
            "anchor.robots.go2_arx.adapters.PerceptionConfig",
        ],
    ),
    ("OK-Robot* baseline", ["anchor.baselines.okrobot.OKRobotConfig"]),
]

_UNIT_BRACKET = re.compile(r"\[((?:1/)?[A-Za-z%][A-Za-z/^0-9 ]*)\]")
_SUFFIX_UNITS = {
    "_m": "m",
    "_s": "s",
    "_a": "A",
    "_rad": "rad",
    "_deg": "deg",
    "_px": "px",
    "_mps": "m/s",
    "_mps2": "m/s^2",
    "_rps": "rad/s",
    "_hz": "Hz",
    "_mb": "MiB",
    "_frac": "fraction",
}


def resolve(path: str) -> object:
    module, _, name = path.rpartition(".")
    return getattr(importlib.import_module(module), name)


def field_docs(cls: type) -> dict[str, str]:
    """Attribute docstrings (the string literal after each annotated field)."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if klass is object or not dataclasses.is_dataclass(klass):
            continue
        tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        body = tree.body[0].body  # type: ignore[attr-defined]
        for node, after in zip(body, [*body[1:], None], strict=True):
            if (
                isinstance(node, ast.AnnAssign)
                and isinstance(node.target, ast.Name)
                and isinstance(after, ast.Expr)
                and isinstance(after.value, ast.Constant)
            ):
                docs[node.target.id] = inspect.cleandoc(str(after.value.value))
    return docs


def args_docs(obj: object) -> dict[str, str]:
    """The ``Args:`` section of a Google-style docstring, by parameter name."""
    doc = inspect.getdoc(obj) or ""
    out: dict[str, str] = {}
    lines = doc.splitlines()
    try:
        start = lines.index("Args:") + 1
    except ValueError:
        return out
    current = None
    for line in lines[start:]:
        if line and not line.startswith(" "):
            break
        m = re.match(r"^    (\*{0,2}\w+)(?: \([^)]*\))?: (.*)$", line)
        if m:
            current = m.group(1)
            out[current] = m.group(2).strip()
        elif current is not None and line.strip():
            out[current] += " " + line.strip()
    return out


_NOT_SUFFIX_UNITS = {"stability_m": "frames"}
"""Names whose suffix is not a unit."""


def unit_of(name: str, doc: str) -> str:
    if name in _NOT_SUFFIX_UNITS:
        return _NOT_SUFFIX_UNITS[name]
    m = _UNIT_BRACKET.search(doc)
    if m:
        return m.group(1)
    for suffix, unit in sorted(_SUFFIX_UNITS.items(), key=lambda kv: -len(kv[0])):
        if name.endswith(suffix) and len(name) - len(suffix) >= 3:  # not w_a, w_s
            return unit
    return "–"


def show(value: object) -> str:
    if isinstance(value, enum.Enum):
        text = f"{type(value).__name__}.{value.name}"
    elif isinstance(value, float):
        text = "inf" if math.isinf(value) else min(repr(value), f"{value:.6g}", key=len)
    elif isinstance(value, Path):
        text = repr(str(value))
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        changed = [
            f"{f.name}={show(getattr(value, f.name)).strip('`')}"
            for f in dataclasses.fields(value)
            if f.init and getattr(value, f.name) != _default(f)
        ]
        text = f"{type(value).__name__}({', '.join(changed)})"
    else:
        text = repr(value)
    if len(text) > 70:
        text = text[:66] + " ..."
    return "`" + text.replace("|", "\\|") + "`"


def _default(f: dataclasses.Field) -> object:  # type: ignore[type-arg]
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return dataclasses.MISSING


def cell(text: str) -> str:
    """One table cell: one line, Sphinx roles and RST literals as Markdown code."""
    text = re.sub(r":\w+:`~?([^`]+)`", lambda m: f"`{m.group(1).split('.')[-1]}`", text)
    text = re.sub(r"``([^`]+)``", r"`\1`", text)
    return " ".join(text.split()).replace("|", "\\|")


def table(path: str) -> str:
    obj = resolve(path)
    summary = (inspect.getdoc(obj) or "").split("\n\n")[0]
    rows = ["| Field | Default | Unit | Effect |", "|---|---|---|---|"]
    if isinstance(obj, type) and dataclasses.is_dataclass(obj):
        docs = field_docs(obj)
        for f in dataclasses.fields(obj):
            if not f.init:
                continue
            default = _default(f)
            shown = "required" if default is dataclasses.MISSING else show(default)
            doc = docs.get(f.name, "")
            rows.append(f"| `{f.name}` | {shown} | {unit_of(f.name, doc)} | {cell(doc)} |")
        kind = "dataclass"
    else:
        docs = args_docs(obj)
        target = obj.__init__ if isinstance(obj, type) else obj  # type: ignore[misc]
        for p in inspect.signature(target).parameters.values():
            if p.name == "self" or p.default is inspect.Parameter.empty:
                continue
            doc = docs.get(p.name, "")
            rows.append(
                f"| `{p.name}` | {show(p.default)} | {unit_of(p.name, doc)} | {cell(doc)} |"
            )
        kind = "keyword arguments"
    head = f"### `{path}`\n\n{cell(summary)} ({kind})\n"
    return head + "\n" + "\n".join(rows) + "\n"


def generate() -> str:
    parts = [BEGIN, ""]
    for title, paths in SECTIONS:
        parts.append(f"## {title}\n")
        parts.extend(table(p) for p in paths)
    parts.append(END)
    return "\n".join(parts)


def _split(text: str) -> tuple[str, str, str]:
    head, _, rest = text.partition(BEGIN)
    _, _, tail = rest.partition(END)
    return head, rest, tail


def test_page_lists_every_field_with_its_current_default():
    text = PAGE.read_text(encoding="utf-8")
    assert BEGIN in text and END in text, f"{PAGE} lost its generated-section markers"
    head, _, tail = _split(text)
    expected = head + generate() + tail
    assert text == expected, (
        "docs/configuration.md is out of date with the config dataclasses; "
        "run `python tests/test_config_reference.py` and commit the page"
    )


def test_every_field_is_documented():
    missing = []
    for _, paths in SECTIONS:
        for path in paths:
            obj = resolve(path)
            if isinstance(obj, type) and dataclasses.is_dataclass(obj):
                docs = field_docs(obj)
                missing += [
                    f"{path}.{f.name}"
                    for f in dataclasses.fields(obj)
                    if f.init and not docs.get(f.name)
                ]
    assert not missing, f"fields without a docstring (unit and effect): {missing}"


def test_unit_parsing():
    assert unit_of("eps_near_m", "planar distance [m] between") == "m"
    assert unit_of("eps_in", "ratio in [0, 1]") == "–"
    assert unit_of("chassis_sharpness", "sharpness beta [1/m]: z") == "1/m"
    assert unit_of("timeout_s", "no unit in the text") == "s"
    assert unit_of("w_a", "Weight of J_align") == "–"


if __name__ == "__main__":
    text = PAGE.read_text(encoding="utf-8")
    if BEGIN not in text:
        text = text.rstrip("\n") + "\n\n" + BEGIN + "\n" + END + "\n"
    head, _, tail = _split(text)
    PAGE.write_text(head + generate() + tail, encoding="utf-8")
    print(f"wrote {PAGE}", file=sys.stderr)
