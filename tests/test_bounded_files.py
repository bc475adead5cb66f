"""Every file anchor reads fails with a short AnchorError: size, depth and alias bounds, fuzzing."""

from __future__ import annotations

import json
import time
from importlib import resources
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from anchor.config import MAX_FILE_BYTES, load_config, read_mapping
from anchor.errors import AnchorConfigError, AnchorError, AnchorValueError
from anchor.reachability.shell import DualEllipsoidShell
from anchor.sim.scenario import load_scenario
from anchor.sim.settings import SimSettings

SCENARIO = resources.files("anchor.sim").joinpath("scenarios", "lab.yaml").read_text("utf-8")
SHELL = resources.files("anchor.robots.go2_arx").joinpath("shell.json").read_text("utf-8")
LIMIT = 1000


def _laughs(levels: int = 8, width: int = 9) -> str:
    lines = ['a0: &a0 ["lol"]']
    for i in range(1, levels + 1):
        refs = ", ".join([f"*a{i - 1}"] * width)
        lines.append(f"a{i}: &a{i} [{refs}]")
    return "\n".join(lines) + "\n"


def test_nested_aliases_are_refused_quickly_and_briefly(tmp_path: Path) -> None:
    path = tmp_path / "laughs.yaml"
    path.write_text(SCENARIO + _laughs(), encoding="utf-8")
    start = time.perf_counter()
    with pytest.raises(AnchorConfigError, match="aliases are expanded") as info:
        load_scenario(path)
    assert time.perf_counter() - start < 5.0
    assert len(str(info.value)) < LIMIT


def test_a_misspelled_key_names_the_field_without_echoing_the_file(tmp_path: Path) -> None:
    path = tmp_path / "typo.yaml"
    path.write_text(SCENARIO.replace("robot_start:", "robto_start:"), encoding="utf-8")
    with pytest.raises(AnchorConfigError) as info:
        load_scenario(path)
    message = str(info.value)
    assert "robto_start" in message and len(message) < 400
    assert "workbench" not in message  # no piece of the rest of the scenario


def test_deeply_nested_json_is_an_anchor_error_not_a_recursion_error(tmp_path: Path) -> None:
    path = tmp_path / "deep.json"
    path.write_text("[" * 100_000 + "]" * 100_000, encoding="utf-8")
    with pytest.raises(AnchorValueError, match="nested") as info:
        DualEllipsoidShell.from_json(path)
    assert len(str(info.value)) < LIMIT
    with pytest.raises(AnchorConfigError, match="nested"):
        read_mapping(path)
    shallow = tmp_path / "deep.yaml"
    shallow.write_text("a: " + "[" * 40 + "]" * 40 + "\n", encoding="utf-8")
    with pytest.raises(AnchorConfigError, match="deeper than"):
        read_mapping(shallow)


def test_files_over_the_size_cap_are_not_read(tmp_path: Path) -> None:
    path = tmp_path / "big.yaml"
    path.write_text("x: " + "a" * (MAX_FILE_BYTES + 10) + "\n", encoding="utf-8")
    for load in (load_scenario, read_mapping, DualEllipsoidShell.from_json):
        with pytest.raises(AnchorValueError, match="bytes") as info:
            load(path)
        assert len(str(info.value)) < LIMIT


def test_config_errors_truncate_the_offending_value() -> None:
    with pytest.raises(AnchorConfigError) as info:
        load_config(SimSettings, {"physics_dt_s": "x" * 5000})
    message = str(info.value)
    assert "physics_dt_s" in message and len(message) < 400
    with pytest.raises(AnchorConfigError) as info:
        load_config(SimSettings, {f"bogus_{i}": i for i in range(500)})
    assert "and 495 more" in str(info.value) and len(str(info.value)) < LIMIT


_JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=3000),
    st.lists(st.integers(), max_size=2000),
    st.recursive(st.integers(), lambda c: st.lists(c, max_size=3), max_leaves=60),
    st.dictionaries(st.text(max_size=20), st.integers(), max_size=20),
)


def _paths(data: object, prefix: tuple[object, ...] = ()) -> list[tuple[object, ...]]:
    out = [prefix]
    if isinstance(data, dict):
        for key, value in data.items():
            out += _paths(value, (*prefix, key))
    elif isinstance(data, list):
        for i, value in enumerate(data):
            out += _paths(value, (*prefix, i))
    return out


def _replace(data: object, path: tuple[object, ...], value: object) -> object:
    if not path:
        return value
    head, rest = path[0], path[1:]
    if isinstance(data, dict):
        return {k: (_replace(v, rest, value) if k == head else v) for k, v in data.items()}
    assert isinstance(data, list)
    return [(_replace(v, rest, value) if i == head else v) for i, v in enumerate(data)]


@st.composite
def _mutated(draw: st.DrawFn, text: str, as_json: bool) -> str:
    """A text mutation (cut, splice, junk bytes) or a structured one (a value replaced)."""
    if draw(st.booleans()):
        data = json.loads(text) if as_json else __import__("yaml").safe_load(text)
        for _ in range(draw(st.integers(1, 3))):
            path = draw(st.sampled_from(_paths(data)))
            data = _replace(data, path, draw(_JUNK))
        try:
            return json.dumps(data) if as_json else __import__("yaml").safe_dump(data)
        except (ValueError, OverflowError):
            return text
    cut = draw(st.integers(0, len(text)))
    insert = draw(
        st.sampled_from(["", "&a [1, *a]", "*x", "{{{{", "\x00", "!!python/object:os.system", "'"])
        | st.text(max_size=40)
    )
    drop = draw(st.integers(0, 200))
    return text[:cut] + insert + text[cut + drop :]


def _check(load: object, path: Path) -> None:
    try:
        load(path)  # type: ignore[operator]
    except AnchorError as exc:
        assert len(str(exc)) <= LIMIT, str(exc)[:300]


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(text=_mutated(SCENARIO, as_json=False))
def test_mutated_scenarios_raise_only_short_anchor_errors(tmp_path: Path, text: str) -> None:
    path = tmp_path / "fuzz.yaml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    _check(load_scenario, path)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(text=_mutated(SHELL, as_json=True))
def test_mutated_shells_raise_only_short_anchor_errors(tmp_path: Path, text: str) -> None:
    path = tmp_path / "fuzz.json"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    _check(DualEllipsoidShell.from_json, path)
