"""Messages validate against the published Foxglove schemas and our own; the validator is honest."""

import json
from pathlib import Path

import pytest

from ssmr_mj.log.mcap import open_log, schemas
from ssmr_mj.log.mcap.validate import errors

FOXGLOVE = Path(__file__).parents[1] / "data" / "foxglove"
GOLDEN = Path(__file__).parents[1] / "data" / "golden" / "golden.mcap"
PUBLISHED = {
    name: json.loads((FOXGLOVE / f"{name.split('.')[1]}.json").read_text())
    for name in (
        "foxglove.FrameTransforms",
        "foxglove.PoseInFrame",
        "foxglove.SceneUpdate",
        "foxglove.Log",
    )
}


@pytest.fixture(scope="module")
def golden():
    return open_log(GOLDEN)


@pytest.mark.parametrize("spec", schemas.CHANNELS, ids=lambda s: s.topic)
def test_messages_validate(golden, spec):
    messages = [data for _, data in golden.messages(spec.topic)]
    assert messages, f"the golden log has no {spec.topic} message"
    published = PUBLISHED.get(spec.schema_name)
    for data in messages:
        assert errors(data, spec.schema) == []
        if published is not None:
            assert errors(data, published) == [], spec.topic


def test_published_titles_match_the_names_we_use():
    for name, schema in PUBLISHED.items():
        assert schema["title"] == name


def _consistent(ours, theirs, path="$"):
    """Every property we declare exists in the published schema with the same type/required."""
    problems = []
    if "type" in ours and ours.get("type") != theirs.get("type"):
        problems.append(f"{path}: type {ours.get('type')} != {theirs.get('type')}")
    if "required" in theirs or "required" in ours:
        if ours.get("required") != theirs.get("required"):
            problems.append(f"{path}: required differs")
    for name, sub in ours.get("properties", {}).items():
        if name not in theirs.get("properties", {}):
            problems.append(f"{path}.{name}: not in the published schema")
        else:
            problems += _consistent(sub, theirs["properties"][name], f"{path}.{name}")
    if "items" in ours:
        problems += _consistent(ours["items"], theirs["items"], f"{path}[]")
    if "oneOf" in ours:
        assert [o["const"] for o in ours["oneOf"]] == [o["const"] for o in theirs["oneOf"]]
    return problems


@pytest.mark.parametrize("name", sorted(PUBLISHED))
def test_embedded_schema_is_a_faithful_subset(name):
    ours = next(s.schema for s in schemas.CHANNELS if s.schema_name == name)
    assert _consistent(ours, PUBLISHED[name]) == []


def test_validator_rejects_what_it_should():
    pose = PUBLISHED["foxglove.PoseInFrame"]
    good = {
        "timestamp": {"sec": 1, "nsec": 5},
        "frame_id": "world",
        "pose": {
            "position": {"x": 0, "y": 0, "z": 0},
            "orientation": {"x": 0, "y": 0, "z": 0, "w": 1},
        },
    }
    assert errors(good, pose) == []
    bad_nsec = json.loads(json.dumps(good))
    bad_nsec["timestamp"]["nsec"] = 10**9
    assert errors(bad_nsec, pose)
    missing = json.loads(json.dumps(good))
    del missing["pose"]["orientation"]["w"]
    assert errors(missing, pose)
    null_x = json.loads(json.dumps(good))
    null_x["pose"]["position"]["x"] = None
    assert errors(null_x, pose)  # Foxglove's schemas do not allow null
    assert errors(True, {"type": "integer"}) and errors(False, {"const": 0})
    log = PUBLISHED["foxglove.Log"]
    entry = {
        "timestamp": {"sec": 0, "nsec": 0},
        "level": 7,
        "message": "",
        "name": "",
        "file": "",
        "line": 0,
    }
    assert errors(entry, log)  # level is not one of the enum's constants
    with pytest.raises(ValueError, match="unsupported"):
        errors(1, {"pattern": "x"})
