"""Real logs carry Foxglove's published schemas, and every message validates (jsonschema).

Two logged runs, one per plant, each with faults, are read back with plain ``mcap``. Every
``foxglove.*`` channel must store the published schema (``ssmr_mj/log/mcap/foxglove/``, checked
against the provenance table in ``tests/data/foxglove/README.md``); every message of every
channel must validate against the schema its own file stores.
"""

import hashlib
import json
import re
from pathlib import Path

import jsonschema
import pytest
from mcap.reader import make_reader

from ssmr_mj.log.mcap import schemas
from ssmr_mj.log.run import EXTRA_CHANNELS
from ssmr_mj.log.scenario import scenario_logger
from ssmr_mj.run.scenario_run import STATUS_COMPLETED, run_scenario
from ssmr_mj.scenario.core import scenario_from_dict

README = Path(__file__).parents[1] / "data" / "foxglove" / "README.md"
LOGGED_FOXGLOVE = {"foxglove.FrameTransforms", "foxglove.PoseInFrame", "foxglove.SceneUpdate"}
LOGGED_FOXGLOVE |= {"foxglove.Log"}

# Short runs with faults that start and end inside them, so /events has their records.
RUNS = {
    "mujoco": {
        "plant": "mujoco",
        "duration_s": 0.8,
        "trajectory": {"kind": "s"},
        # Rough ground: /terrain draws the heightfield (a TriangleListPrimitive).
        "terrain": {"preset": "iso-b", "x_range_m": [-2.0, 3.0], "y_range_m": [-2.0, 2.0]},
        "controller": {"name": "coordinated_arc"},
        "events": [
            {"kind": "push", "t_s": 0.2, "force_n": [0.0, 50.0], "duration_s": 0.2},
            {"kind": "encoder_noise", "t_s": 0.3, "wheel": "all", "speed_std_radps": 0.5},
            {"kind": "belt_slip", "t_s": 0.4, "wheel": "fr", "stiffness_scale": 0.1,
             "duration_s": 0.2},
        ],
    },
    "reference": {
        "plant": "reference",
        "duration_s": 0.8,
        "trajectory": {"kind": "figure8"},
        "controller": {"name": "dynamic_arc"},
        "events": [
            {"kind": "friction_change", "t_s": 0.2, "friction_mu": 0.3},
            {"kind": "payload_step", "t_s": 0.3, "mass_kg": 5.0},
            {"kind": "encoder_dropout", "t_s": 0.4, "wheel": "rl", "duration_s": 0.2},
        ],
    },
}  # fmt: skip


@pytest.fixture(scope="module", params=sorted(RUNS))
def real_log(request, tmp_path_factory):
    scenario = scenario_from_dict(RUNS[request.param], source=request.param)
    path = tmp_path_factory.mktemp(request.param) / "run.mcap"
    outcome = run_scenario(scenario, logger_factory=scenario_logger(path, plot_every=1))
    assert outcome.status == STATUS_COMPLETED, outcome.reason
    assert len(outcome.events) >= 4, outcome.events  # the faults really happened
    return path


def _strict_json(data: bytes):
    def reject(name):
        raise ValueError(f"invalid JSON constant {name}")

    return json.loads(data, parse_constant=reject)


def test_every_foxglove_channel_is_published_and_every_message_validates(real_log):
    seen: dict[str, int] = {}
    with open(real_log, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        validators = {}
        for channel_id, channel in summary.channels.items():
            schema = summary.schemas[channel.schema_id]
            stored = json.loads(schema.data)
            if schema.name.startswith("foxglove."):
                published = schemas.published_schema(schema.name.removeprefix("foxglove."))
                assert stored == published, f"{channel.topic}: not the published {schema.name}"
            jsonschema.Draft202012Validator.check_schema(stored)
            validators[channel_id] = (schema.name, jsonschema.Draft202012Validator(stored))
        for _, channel, message in reader.iter_messages():
            name, validator = validators[channel.id]
            error = jsonschema.exceptions.best_match(
                validator.iter_errors(_strict_json(message.data))
            )
            assert error is None, f"{channel.topic} ({name}) at {message.log_time} ns: {error}"
            seen[name] = seen.get(name, 0) + 1
    assert LOGGED_FOXGLOVE <= set(seen), seen
    assert seen["foxglove.Log"] >= 5  # start, the event records, the final status


def _readme_table() -> dict[str, tuple[int, str]]:
    rows = re.findall(
        r"^\| `(\w+\.json)` \| (\d+) \| `([0-9a-f]{64})` \|$", README.read_text(), re.M
    )
    return {name: (int(size), digest) for name, size, digest in rows}


def test_vendored_schemas_are_the_published_files():
    table = _readme_table()
    files = {p.name: p.read_bytes() for p in schemas.FOXGLOVE_SCHEMA_DIR.glob("*.json")}
    assert set(files) == set(table) and len(table) >= 4
    for name, data in files.items():
        assert (len(data), hashlib.sha256(data).hexdigest()) == table[name], name
        assert json.loads(data)["title"] == f"foxglove.{name.removesuffix('.json')}"


def test_our_own_schemas_are_valid_json_schema():
    for spec in schemas.CHANNELS:
        jsonschema.Draft202012Validator.check_schema(spec.schema)
    for _, schema, _ in EXTRA_CHANNELS:
        jsonschema.Draft202012Validator.check_schema(schema)


def test_validation_rejects_what_foxglove_would_not_read():
    pose = jsonschema.Draft202012Validator(schemas.POSE_IN_FRAME)
    good = {
        "timestamp": {"sec": 1, "nsec": 5},
        "frame_id": "world",
        "pose": {
            "position": {"x": 0, "y": 0, "z": 0},
            "orientation": {"x": 0, "y": 0, "z": 0, "w": 1},
        },
    }
    assert pose.is_valid(good)
    bad_nsec = json.loads(json.dumps(good))
    bad_nsec["timestamp"]["nsec"] = 10**9
    missing_w = json.loads(json.dumps(good))
    del missing_w["pose"]["orientation"]["w"]
    null_x = json.loads(json.dumps(good))
    null_x["pose"]["position"]["x"] = None  # a NaN written as null: Foxglove's schema says no
    for bad in (bad_nsec, missing_w, null_x):
        assert not pose.is_valid(bad)
    log = jsonschema.Draft202012Validator(schemas.LOG)
    entry = {"timestamp": {"sec": 0, "nsec": 0}, "message": "", "name": "", "file": "", "line": 0}
    assert log.is_valid({**entry, "level": 4}) and not log.is_valid({**entry, "level": 7})
