"""Loading and saving typed configuration dataclasses from YAML or JSON.

Every threshold, weight and budget in anchor lives in a frozen dataclass with documented defaults
and units. :func:`load_config` validates a file or mapping against such a class (pydantic does the
type checking) and reports the path of the first bad field.
"""

from __future__ import annotations

import dataclasses
import json
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import ConfigDict, PydanticUserError, TypeAdapter, ValidationError

from anchor.errors import AnchorConfigError

__all__ = ["config_to_dict", "load_config", "read_mapping", "save_config"]

T = TypeVar("T")


def read_mapping(path: str | Path) -> dict[str, Any]:
    """Read a YAML (``.yaml``/``.yml``) or JSON file holding one mapping.

    Raises:
        AnchorConfigError: The file is missing, unparsable, or not a mapping.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise AnchorConfigError(f"cannot read config file {p}: {exc}") from exc
    try:
        data = json.loads(text) if p.suffix == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        raise AnchorConfigError(
            f"{p} is not valid {'JSON' if p.suffix == '.json' else 'YAML'}: {exc}"
        ) from exc
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise AnchorConfigError(
            f"{p} must hold a mapping at the top level, got {type(data).__name__}"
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
        raise AnchorConfigError(
            f"invalid {getattr(cls, '__name__', cls)} config: unknown field(s) {', '.join(where + u for u in unknown)}"
            f"; valid fields: {', '.join(sorted(names))}"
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
        problems = []
        for err in exc.errors():
            where = ".".join(str(p) for p in err["loc"]) or "<root>"
            problems.append(f"{where}: {err['msg']} (got {err.get('input')!r})")
        raise AnchorConfigError(f"invalid {cls.__name__} config: " + "; ".join(problems)) from None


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
