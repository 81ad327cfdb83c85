"""tomlio.dumps (tomli-w underneath) round-trips exactly and refuses what TOML cannot hold."""

import math
import tomllib

import pytest

from ssmr_mj.errors import ConfigError
from ssmr_mj.scenario.core import list_library, load_scenario
from ssmr_mj.scenario.tomlio import dumps, to_plain


def test_floats_and_strings_come_back_bit_for_bit():
    floats = [0.1, 1 / 3, 5e-324, 1.7976931348623157e308, -0.0, 2.5e-7, 1e16, 123456789.123456789]
    data = {"floats": floats, "text": 'a "quoted" \\ back\tslash\nline \x01 ünï', "é key": 1}
    back = tomllib.loads(dumps(data))
    assert back == data
    assert [math.copysign(1.0, x) for x in back["floats"]] == [
        math.copysign(1.0, x) for x in floats
    ]
    assert [x.hex() for x in back["floats"]] == [x.hex() for x in floats]


def test_every_library_scenario_writes_back_to_its_own_tables():
    names = [name for name, kind, _ in list_library() if kind == "scenario"]
    assert len(names) >= 19
    for name in names:
        tables = load_scenario(name).to_dict()
        assert tomllib.loads(dumps(tables)) == to_plain(tables), name


def test_none_inside_an_array_is_one_config_error():
    assert dumps({"a": None, "b": 1}) == "b = 1\n"  # None in a table is left out
    with pytest.raises(ConfigError, match="cannot write as TOML") as raised:
        dumps({"a": [1, None]})
    assert "\n" not in str(raised.value)
