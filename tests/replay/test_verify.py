"""`ssmr replay --verify` re-runs the logged scenario with the logged commands, bit for bit."""

import base64
import dataclasses
import json

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from ssmr_mj.cli import main
from ssmr_mj.errors import ConfigError, PhysicsError
from ssmr_mj.plants import mujoco as sim
from ssmr_mj.replay import load_run, verify_run
from ssmr_mj.scenario.core import list_library, load_scenario
from ssmr_mj.task.record import SLICES

SCENARIOS = [name for name, kind, _ in list_library() if kind == "scenario"]
COMMAND_COLUMN = next(w.start for f, w in SLICES if f.name == "motor_torque_cmd_nm")
"""The /replay row's column of the front-left motor's command."""


def _short_sets(name, duration_s=0.6):
    """--set values that shorten a library scenario and move its events inside the run."""
    sets = [f"duration_s={duration_s}"]
    for i, event in enumerate(load_scenario(name).events):
        sets.append(f"events[{i}].t_s=0.2")
        if any(f.name == "duration_s" for f in dataclasses.fields(event)):
            sets.append(f"events[{i}].duration_s=0.2")  # ends inside the run too
    return sets


def _run(capsys, folder, name, sets, *extra):
    argv = ["run", "--scenario", name, "--json", "--out", str(folder), *extra]
    rc = main([*argv, *[a for s in sets for a in ("--set", s)]])
    printed = json.loads(capsys.readouterr().out)
    return rc, printed


def _verify(capsys, log):
    rc = main(["replay", str(log), "--verify"])
    captured = capsys.readouterr()
    return rc, captured.out + captured.err


def _copy_log(src, dst, *, command_at_ns=None, delta=0.0, attachments=None, drop=()):
    """Copies an MCAP log, adding ``delta`` N m to the fl command at ``command_at_ns``.

    ``attachments`` (name -> bytes) replaces attachments of those names; ``drop`` leaves
    attachments out (a log as written before scenario logs).
    """
    with open(src, "rb") as f, open(dst, "wb") as out:
        reader = make_reader(f)
        writer = Writer(out, compression=CompressionType.ZSTD)
        writer.start()
        schema_ids, channel_ids = {}, {}
        summary = reader.get_summary()
        for sid, schema in summary.schemas.items():
            schema_ids[sid] = writer.register_schema(schema.name, schema.encoding, schema.data)
        for cid, channel in summary.channels.items():
            channel_ids[cid] = writer.register_channel(
                channel.topic, channel.message_encoding, schema_ids[channel.schema_id]
            )
        for _, channel, message in reader.iter_messages(log_time_order=False):
            data = message.data
            if channel.topic == "/replay" and message.log_time == command_at_ns:
                # the exact command --verify replays is the record row's
                row = np.frombuffer(base64.b64decode(json.loads(data)["f64le_base64"]), "<f8")
                row = row.copy()
                row[COMMAND_COLUMN] += delta
                data = json.dumps({"f64le_base64": base64.b64encode(row.tobytes()).decode()})
                data = data.encode()
            writer.add_message(channel_ids[channel.id], message.log_time, data, message.log_time)
        for record in reader.iter_metadata():
            writer.add_metadata(record.name, dict(record.metadata))
        for a in reader.iter_attachments():
            if a.name in drop:
                continue
            data = (attachments or {}).get(a.name, a.data)
            writer.add_attachment(a.create_time, a.log_time, a.name, a.media_type, data)
        writer.finish()


@pytest.mark.parametrize("name", SCENARIOS)
def test_every_library_scenario_verifies_bit_identical(name, tmp_path, capsys):
    rc, printed = _run(capsys, tmp_path, name, _short_sets(name))
    assert rc == 0 and printed["status"] == "completed"
    rc, text = _verify(capsys, printed["log"])
    assert rc == 0, text
    assert text.startswith(f"bit-identical: scenario {name} (run_id {printed['run_id']})"), text
    assert "60 control periods to t = 0.600 s; 2 logged states" in text  # t = 0 and the end
    assert "note:" not in text  # the rebuilt model equals the logged model.mjb


@pytest.mark.parametrize("name", ["s-push", "s-payload-step", "s-lost-wheel"])
def test_reference_plant_runs_verify_on_the_replay_series(name, tmp_path, capsys):
    rc, printed = _run(capsys, tmp_path, name, [*_short_sets(name), "plant=reference"])
    assert rc == 0
    rc, text = _verify(capsys, printed["log"])
    assert rc == 0, text
    assert "every period's /replay plant values" in text and "logs no state" in text


def test_altered_command_fails_and_names_the_next_period_and_the_state_part(tmp_path, capsys):
    rc, printed = _run(capsys, tmp_path, "s-push", _short_sets("s-push"))
    run = load_run(printed["log"])
    # A command inside the torque limit, so the change is not clipped away.
    inside = np.flatnonzero(np.abs(run.motor_torque_cmd_nm[:, 0]) < 0.2)
    k = int(inside[inside >= 30][0])
    altered = tmp_path / "altered.mcap"
    _copy_log(printed["log"], altered, command_at_ns=round(run.t_s[k] * 1e9), delta=1e-6)
    rc, text = _verify(capsys, altered)
    assert rc == 1, text
    # The command of period k acts over period k: the plant differs from period k + 1 on.
    assert text.startswith(f"DIFFERENT from period {k + 1} (t = {run.t_s[k + 1]:.3f} s)"), text
    assert "the /replay observation differs" in text and "the logged /state differs" in text
    assert "first at qpos[" in text or "first at qvel[" in text
    result = verify_run(altered)
    assert not result.identical and result.first_mismatch_period == k + 1


def test_a_different_event_in_the_rerun_is_found_at_the_period_after_it(
    tmp_path, capsys, monkeypatch
):
    rc, printed = _run(capsys, tmp_path, "s-payload-step", _short_sets("s-payload-step"))
    monkeypatch.setattr(sim.Simulation, "set_payload", lambda self, mass_kg, offset_m=None: None)
    result = verify_run(printed["log"])
    # Applied at the end of period 19 (t = 0.2 s), acting over period 20: seen at period 21.
    assert not result.identical and result.first_mismatch_period == 21


def test_scenario_that_does_not_match_the_logged_run_id_is_refused(tmp_path, capsys):
    rc, printed = _run(capsys, tmp_path, "s-flat", _short_sets("s-flat"))
    text = load_run(printed["log"]).log.attachments()["scenario.toml"]
    text = text.decode() if isinstance(text, bytes) else text
    edited = tmp_path / "edited.mcap"
    _copy_log(
        printed["log"],
        edited,
        attachments={"scenario.toml": text.replace("seed = 0", "seed = 1").encode()},
    )
    rc, text = _verify(capsys, edited)
    assert rc == 2 and text.count("\n") == 1
    assert f"the log says {printed['run_id']}" in text


def test_log_without_a_scenario_is_refused_in_one_line(tmp_path, capsys):
    rc, printed = _run(capsys, tmp_path, "s-flat", ["duration_s=0.3", "plant=reference"])
    _copy_log(printed["log"], tmp_path / "s.mcap", drop=("scenario.toml",))
    with pytest.raises(ConfigError, match="no scenario.toml attachment: the log predates"):
        verify_run(tmp_path / "s.mcap")
    rc, text = _verify(capsys, tmp_path / "s.mcap")
    assert rc == 2 and text.count("\n") == 1


def test_truncated_log_verifies_up_to_its_last_complete_chunk(tmp_path, capsys):
    # --log-rate 1 makes 4 s of log larger than one 512 KiB chunk.
    rc, printed = _run(capsys, tmp_path, "s-flat", ["duration_s=4"], "--log-rate", "1")
    data = open(printed["log"], "rb").read()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 3 // 4])
    rc, text = _verify(capsys, cut)
    assert rc == 0, text
    assert "bit-identical" in text and "no final status" in text
    result = verify_run(cut)
    assert 0 < result.periods < 400 and result.states_checked >= 1


def test_diverged_log_verifies_only_if_the_rerun_diverges_too(tmp_path, capsys, monkeypatch):
    step = sim.Simulation.step

    def diverging_step(self, command):
        obs = step(self, command)
        if self.time_s > 0.305:
            raise PhysicsError(self.time_s, "made to diverge")
        return obs

    monkeypatch.setattr(sim.Simulation, "step", diverging_step)
    rc, printed = _run(capsys, tmp_path, "s-flat", _short_sets("s-flat"))
    assert rc == 1 and printed["status"] == "diverged"
    result = verify_run(printed["log"])
    assert result.identical and result.periods == 31, result.summary()
    monkeypatch.setattr(sim.Simulation, "step", step)
    result = verify_run(printed["log"])
    assert not result.identical and result.first_mismatch_period == 31
    assert "the logged run ended (diverged" in result.detail
