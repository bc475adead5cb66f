"""Loading and saving typed configuration dataclasses from YAML or JSON, with bounded errors.

Every threshold, weight and budget in anchor lives in a frozen dataclass with documented defaults
and units. :func:`load_config` validates a file or mapping against such a class (pydantic does the
type checking) and reports the path of the first bad field.

Every file anchor reads (configs, scenarios, shells) goes through :func:`read_text` and
:func:`parse_text`: at most :data:`MAX_FILE_BYTES`, nesting at most :data:`MAX_DEPTH` deep and at
most :data:`MAX_NODES` values once YAML aliases are expanded (a "billion laughs" file is
refused, not expanded); pydantic errors are reduced by :func:`validation_problems` to field
path, problem and the offending value truncated, never the whole input. Every failure is an
:class:`~anchor.errors.AnchorConfigError` (an ``AnchorValueError``) under 1 000 characters.
"""

from __future__ import annotations

import dataclasses
import json
import typing
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import ConfigDict, PydanticUserError, TypeAdapter, ValidationError

from anchor.errors import AnchorConfigError

__all__ = [
    "MAX_DEPTH",
    "MAX_FILE_BYTES",
    "MAX_NODES",
    "clip",
    "config_to_dict",
    "load_config",
    "parse_text",
    "read_mapping",
    "read_text",
    "save_config",
    "short",
    "validation_problems",
]

T = TypeVar("T")

MAX_FILE_BYTES = 4_000_000
"""Largest configuration, scenario or shell file read [bytes]."""
MAX_DEPTH = 32
"""Deepest nesting of lists and mappings accepted."""
MAX_NODES = 200_000
"""Most values (scalars, lists, mappings) in one file, counted with YAML aliases expanded."""
_MAX_PROBLEMS = 5
_MAX_VALUE_CHARS = 60


def short(value: object, limit: int = _MAX_VALUE_CHARS) -> str:
    """``repr(value)`` cut to ``limit`` characters (for error messages that must stay short)."""
    if isinstance(value, (dict, list, tuple, set)) and len(value) > limit:
        return f"<{type(value).__name__} of {len(value)} entries>"
    try:
        text = repr(value)
    except RecursionError:
        return f"<deeply nested {type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def clip(text: str, limit: int) -> str:
    """``text`` cut to ``limit`` characters (with ``...`` when cut)."""
    return text if len(text) <= limit else text[: limit - 3] + "..."


def read_text(path: str | Path, what: str = "file") -> str:
    """The UTF-8 text of ``path``, refusing files over :data:`MAX_FILE_BYTES`.

    Raises:
        AnchorConfigError: Missing, unreadable, too large or not UTF-8.
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_FILE_BYTES:
            raise AnchorConfigError(
                f"{what} {clip(str(p), 200)} has {size} bytes; at most {MAX_FILE_BYTES} are read"
            )
        with p.open("rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise AnchorConfigError(f"cannot read {what} {clip(str(p), 200)}: {exc.strerror}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise AnchorConfigError(f"{what} {clip(str(p), 200)} exceeds {MAX_FILE_BYTES} bytes")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise AnchorConfigError(
            f"{what} {clip(str(p), 200)} is not UTF-8 text (byte {exc.start})"
        ) from None


def _check_shape(data: Any, source: str) -> None:
    """Refuse nesting deeper than MAX_DEPTH or more than MAX_NODES values (aliases expanded)."""
    sizes: dict[int, int] = {}
    stack: list[tuple[Any, int, bool]] = [(data, 1, False)]
    while stack:
        node, depth, done = stack.pop()
        if not isinstance(node, (dict, list)):
            continue
        key = id(node)
        if done:
            children = node.values() if isinstance(node, dict) else node
            total = 1 + sum(
                sizes.get(id(c), 1) if isinstance(c, (dict, list)) else 1 for c in children
            )
            if total > MAX_NODES:
                raise AnchorConfigError(
                    f"{source} holds more than {MAX_NODES} values once its aliases are expanded; "
                    "write the values out or split the file"
                )
            sizes[key] = total
            continue
        if key in sizes:
            continue
        if depth > MAX_DEPTH:
            raise AnchorConfigError(f"{source} is nested deeper than {MAX_DEPTH} levels")
        stack.append((node, depth, True))
        children = node.values() if isinstance(node, dict) else node
        stack.extend((c, depth + 1, False) for c in children if isinstance(c, (dict, list)))


def parse_text(text: str, *, json_format: bool, source: str) -> Any:
    """Parse YAML (safe loader) or JSON text with the size, depth and alias bounds.

    Raises:
        AnchorConfigError: Unparsable, too long, too deep or too large once expanded; the
            message names the line and column, not the text.
    """
    if len(text) > MAX_FILE_BYTES:
        raise AnchorConfigError(f"{source} has {len(text)} characters; at most {MAX_FILE_BYTES}")
    kind = "JSON" if json_format else "YAML"
    try:
        data = json.loads(text) if json_format else yaml.safe_load(text)
    except json.JSONDecodeError as exc:
        raise AnchorConfigError(
            f"{source} is not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}"
        ) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1} column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise AnchorConfigError(
            f"{source} is not valid YAML: {clip(str(problem), 120)}{where}"
        ) from None
    except RecursionError:
        raise AnchorConfigError(f"{source} is nested too deeply to parse as {kind}") from None
    except (ValueError, TypeError, OverflowError) as exc:  # e.g. a number too long to convert
        raise AnchorConfigError(f"{source} is not valid {kind}: {clip(str(exc), 120)}") from None
    _check_shape(data, source)
    return data


def validation_problems(
    exc: ValidationError,
    limit: int = _MAX_PROBLEMS,
    loc: Callable[[Sequence[int | str]], str] | None = None,
) -> str:
    """``field.path: problem (got <value, truncated>)`` for the first ``limit`` pydantic errors.

    Args:
        exc: The pydantic error.
        limit: How many errors to describe.
        loc: Formats an error location (default: dotted, ``pso.particles``).
    """
    errors = exc.errors()
    problems = []
    for err in errors[:limit]:
        where = loc(err["loc"]) if loc is not None else ".".join(str(p) for p in err["loc"])
        problems.append(
            f"{clip(where or '<root>', 80)}: {clip(err['msg'], 120)} (got {short(err.get('input'))})"
        )
    more = f"; and {len(errors) - limit} more" if len(errors) > limit else ""
    return "; ".join(problems) + more


def read_mapping(path: str | Path) -> dict[str, Any]:
    """Read a YAML (``.yaml``/``.yml``) or JSON file holding one mapping (bounded, see above).

    Raises:
        AnchorConfigError: The file is missing, too large, unparsable, or not a mapping.
    """
    p = Path(path)
    text = read_text(p, "config file")
    data = parse_text(text, json_format=p.suffix == ".json", source=clip(str(p), 200))
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise AnchorConfigError(
            f"{clip(str(p), 200)} must hold a mapping at the top level, got {type(data).__name__}"
        )
    return data


def _reject_unknown_keys(cls: Any, data: Any, where: str) -> None:
    """Raise on keys that are not fields of the (nested) config dataclass ``cls``."""
    if not (dataclasses.is_dataclass(cls) and isinstance(data, Mapping)):
        return
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(str(k) for k in data if k not in names)
    if unknown:
        shown = ", ".join(clip(where + u, 60) for u in unknown[:_MAX_PROBLEMS])
        more = f" and {len(unknown) - _MAX_PROBLEMS} more" if len(unknown) > _MAX_PROBLEMS else ""
        raise AnchorConfigError(
            f"invalid {getattr(cls, '__name__', cls)} config: unknown field(s) {shown}{more}"
            f"; valid fields: {clip(', '.join(sorted(names)), 400)}"
        )
    for name, value in data.items():
        _reject_unknown_keys(hints.get(name), value, f"{where}{name}.")


def load_config(cls: type[T], source: str | Path | Mapping[str, Any]) -> T:
    """Validate ``source`` (a path or a mapping) into the dataclass ``cls``.

    Unknown keys are rejected, missing keys take the documented defaults.

    Raises:
        AnchorConfigError: Naming the field path (``pso.particles``), the value and the expectation.
    """
    data = dict(source) if isinstance(source, Mapping) else read_mapping(source)
    if not dataclasses.is_dataclass(cls):
        raise AnchorConfigError(f"{cls!r} is not a config dataclass")
    try:
        adapter: TypeAdapter[T] = TypeAdapter(cls, config=ConfigDict(extra="forbid", strict=False))
    except PydanticUserError:
        # pydantic >= 2.10 refuses a config for dataclasses: check unknown keys ourselves.
        _reject_unknown_keys(cls, data, "")
        adapter = TypeAdapter(cls)
    try:
        return adapter.validate_python(data)
    except ValidationError as exc:
        raise AnchorConfigError(
            f"invalid {cls.__name__} config: {validation_problems(exc)}"
        ) from None


def config_to_dict(config: Any) -> dict[str, Any]:
    """A JSON/YAML-ready mapping of a config dataclass."""
    if not dataclasses.is_dataclass(config) or isinstance(config, type):
        raise AnchorConfigError(
            f"expected a config dataclass instance, got {type(config).__name__}"
        )
    return dataclasses.asdict(config)


def save_config(config: Any, path: str | Path) -> None:
    """Write a config dataclass to ``path`` (YAML unless the suffix is ``.json``)."""
    data = config_to_dict(config)
    p = Path(path)
    text = (
        json.dumps(data, indent=2) if p.suffix == ".json" else yaml.safe_dump(data, sort_keys=False)
    )
    p.write_text(text, encoding="utf-8")
