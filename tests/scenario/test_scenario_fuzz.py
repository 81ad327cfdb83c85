"""Property tests: random and mutated TOML either parses or fails with the one-line error."""

import copy
import math
import tomllib

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ssmr_mj.errors import ConfigError
from ssmr_mj.scenario.core import (
    Scenario,
    library_dir,
    list_library,
    parse_scenario,
    read_toml,
    set_key_path,
)
from ssmr_mj.scenario.tomlio import dumps

SOURCE = "fuzz.toml"
LIBRARY = [name for name, kind, _ in list_library() if kind == "scenario"]
RAWS = {name: read_toml(library_dir() / f"{name}.toml") for name in LIBRARY}
TEXTS = {name: (library_dir() / f"{name}.toml").read_text() for name in LIBRARY}


def _paths(node, prefix=""):
    if isinstance(node, dict):
        for key, value in node.items():
            path = f"{prefix}.{key}" if prefix else key
            yield path
            yield from _paths(value, path)
    elif isinstance(node, list):
        for index, value in enumerate(node):
            yield from _paths(value, f"{prefix}[{index}]")


KNOWN_PATHS = sorted(
    {p for raw in RAWS.values() for p in _paths(raw)}
    | {
        "terrain.kind",
        "terrain.cell_m",
        "terrain.x_range_m",
        "terrain.iso_class",
        "terrain.patches",
        "terrain.bumps",
        "terrain.ramp",
        "robot.payload_mass_kg",
        "robot.payload_offset_m",
        "start.kind",
        "start.x_m",
        "controller.gains",
        "controller.gains.chassis",
        "controller.gains.chassis.preset",
        "controller.gains.belt.vartheta_initial",
        "physics_timestep_s",
        "control_period_s",
        "events",
    }
)
KEYS = sorted(
    {p.split(".")[-1].split("[")[0] for p in KNOWN_PATHS}
    | {
        "duration_s",
        "seed",
        "plant",
        "kind",
        "t_s",
        "wheel",
        "mass_kg",
        "friction_mu",
        "payload_mass_kg",
        "gains",
        "preset",
        "waypoints_m",
        "x_range_m",
        "cell_m",
        "patches",
        "bumps",
    }
)

scalars = st.one_of(
    st.booleans(),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, 1, 2, -1, 0.0, 0.5, 5e-324, 1e-300, 1e300, 20.0, 3600.0, 1e-4]),
    st.text(max_size=12),
    st.sampled_from(["s", "figure8", "spline", "mujoco", "reference", "iso", "flat", "fl", "all"]),
)
values = st.recursive(
    scalars,
    lambda children: st.one_of(
        st.lists(children, max_size=4),
        st.dictionaries(st.sampled_from(KEYS) | st.text(max_size=6), children, max_size=4),
    ),
    max_leaves=12,
)


def _check(text):
    try:
        result = parse_scenario(text, source=SOURCE)
    except ConfigError as error:
        message = str(error)
        assert "\n" not in message, message
        assert message.startswith(f"{SOURCE}: "), message
        assert len(message) < 2000
        return None
    assert isinstance(result, Scenario)
    # Whatever parses also writes back and reads to the same scenario.
    assert parse_scenario(result.to_toml(), source="again") == result
    return result


FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FUZZ
@given(st.dictionaries(st.sampled_from(KEYS) | st.text(max_size=8), values, max_size=6))
def test_random_tables_parse_or_fail_in_one_line(raw):
    _check(dumps(raw))


@FUZZ
@given(
    name=st.sampled_from(LIBRARY),
    edits=st.lists(
        st.tuples(st.sampled_from(["set", "delete", "add"]), st.sampled_from(KNOWN_PATHS), values),
        min_size=1,
        max_size=3,
    ),
)
def test_mutated_library_files_parse_or_fail_in_one_line(name, edits):
    raw = copy.deepcopy(RAWS[name])
    for action, path, value in edits:
        try:
            if action == "set":
                set_key_path(raw, path, value)
            elif action == "add":
                set_key_path(raw, f"{path}_extra", value)
            else:
                parent, _, leaf = path.rpartition(".")
                node = raw
                for part in parent.split(".") if parent else []:
                    node = node[part]
                node.pop(leaf, None)
        except (ConfigError, KeyError, TypeError, IndexError, AttributeError):
            continue  # the edit does not fit this file's shape: skip it
    _check(dumps(raw))


@FUZZ
@given(
    name=st.sampled_from(LIBRARY),
    cuts=st.lists(
        st.tuples(st.integers(0, 2000), st.integers(0, 5), st.text(max_size=5)),
        min_size=1,
        max_size=3,
    ),
)
def test_mutated_text_parses_or_fails_in_one_line(name, cuts):
    text = TEXTS[name]
    for position, length, insert in cuts:
        position %= len(text) + 1
        text = text[:position] + insert + text[position + length :]
    _check(text)


toml_keys = st.text(min_size=0, max_size=8)
toml_scalars = st.one_of(
    st.booleans(),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=False),
    st.text(max_size=10),
)
toml_values = st.recursive(
    toml_scalars,
    lambda children: st.one_of(
        st.lists(children, max_size=3), st.dictionaries(toml_keys, children, max_size=3)
    ),
    max_leaves=10,
)


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(toml_keys, toml_values, max_size=5))
def test_toml_writer_round_trips(data):
    text = dumps(data)
    back = tomllib.loads(text)
    assert back == data
    for value in _leaves(back):
        if isinstance(value, float):
            assert not math.isnan(value)


def _leaves(node):
    if isinstance(node, dict):
        for value in node.values():
            yield from _leaves(value)
    elif isinstance(node, list):
        for value in node:
            yield from _leaves(value)
    else:
        yield node
