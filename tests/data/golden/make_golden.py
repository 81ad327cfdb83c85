"""Writes ``golden.mcap`` and ``golden.json`` (the records it must decode to).

Run from the repository root after a deliberate change of the log format:
``python tests/data/golden/make_golden.py``. ``tests/log/test_mcaplog_golden.py`` decodes the
stored ``golden.mcap`` with plain ``mcap`` (not our reader) and compares with ``golden.json``,
and checks that writing the same run again gives the same records.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

from ssmr_mj.log.mcap import RunLogger, Transform, run_metadata, to_ns, yaw_quat_wxyz
from ssmr_mj.log.mcap.writer import ENVIRONMENT_KEYS
from ssmr_mj.plants.observation import Observation

HERE = Path(__file__).resolve().parent
VOLATILE = frozenset(ENVIRONMENT_KEYS) | {"wall_end_utc"}
"""Metadata keys that differ between machines and runs: written as ``<volatile>``."""


def write_golden(path: Path) -> None:
    """Writes the golden run: three control steps of every topic, one NaN, one state."""
    metadata = run_metadata(seed=7, controller="golden", gains={"k_p": 2.5}, plant="none")
    attachments = {"robot.xml": "<mujoco model='golden'/>", "blob.bin": b"\x00\x01\x02"}
    with RunLogger(path, metadata=metadata, attachments=attachments) as log:
        xs = np.array([0.0, 0.5, 1.0, 1.5])
        ys = np.array([-0.5, 0.0, 0.5])
        log.log_terrain(0, xs, ys, 0.01 * np.arange(12.0).reshape(3, 4))
        log.log_path(0, np.array([[0.0, 0.0], [0.5, 0.1], [1.0, 0.0]]))
        for k in range(3):
            t_ns = to_ns(0.01 * k)
            position = np.array([0.1 * k, 0.01 * k, 0.12])
            quat = np.array(yaw_quat_wxyz(0.05 * k))
            log.log_transforms(t_ns, [Transform("world", "base_link", position, quat)])
            log.log_pose(t_ns, position, quat)
            log.log_pose(t_ns, position + 0.01, quat, reference=True)
            obs = Observation(
                t_s=0.01 * k,
                pose=np.array([0.1 * k, 0.01 * k, 0.05 * k]),
                body_velocity=np.array([1.0, 0.0, 0.1]),
                wheel_angle_rad=np.array([0.1, 0.2, 0.3, 0.4]) * k,
                wheel_speed_radps=np.full(4, 6.25),
                motor_angle_rad=np.array([1.0, 2.0, 3.0, 4.0]) * k,
                motor_speed_radps=np.full(4, 62.5),
                suspension_deflection_m=np.array([0.001, -0.002, 0.003, -0.004]),
                imu_gyro_radps=np.array([0.0, 0.0, 0.1]),
                imu_accel_mps2=np.array([0.0, 0.0, 9.81]),
                imu_quat=quat,
                wheel_normal_load_n=np.array([50.5, 49.5, 51.0, 49.0]),
                motor_torque_nm=np.array([0.1, -0.1, 0.2, -0.2]),
            )
            log.log_observation(t_ns, obs)
            log.log_command(t_ns, np.array([0.1, -0.1, 1 / 3, -0.2]))
            log.log_controller(t_ns, {"s": 0.5 * k, "u_eq_nm": [0.25, -0.25]})
            nan = float("nan") if k == 1 else 0.0
            log.log_tracking(t_ns, {"cross_track_m": 0.01 * k, "heading_rad": nan})
        log.log_state(t_ns, np.array([0.02, 0.1, 1 / 3, -2.5e-7, 1e300]))


def decode(path: Path) -> dict:
    """Returns the file's schemas, channels, messages, metadata and attachments as JSON data."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, f"{path} has no summary"
        schemas = sorted({(s.name, s.encoding) for s in summary.schemas.values()})
        channels = []
        for c in summary.channels.values():
            name = summary.schemas[c.schema_id].name if c.schema_id else ""
            channels.append({"topic": c.topic, "encoding": c.message_encoding, "schema": name})
        messages = [
            {
                "topic": channel.topic,
                "log_time_ns": message.log_time,
                "json": message.data.decode(),
                "data": json.loads(message.data),
            }
            for _, channel, message in reader.iter_messages(log_time_order=False)
        ]
        metadata = {
            m.name: {k: "<volatile>" if k in VOLATILE else v for k, v in m.metadata.items()}
            for m in reader.iter_metadata()
        }
        attachments = {
            a.name: {"media_type": a.media_type, "log_time": a.log_time, "data": a.data.hex()}
            for a in reader.iter_attachments()
        }
    return {
        "schemas": [list(s) for s in schemas],
        "channels": channels,
        "messages": messages,
        "metadata": metadata,
        "attachments": attachments,
    }


def main() -> int:
    """Regenerates the golden pair next to this script."""
    write_golden(HERE / "golden.mcap")
    records = decode(HERE / "golden.mcap")
    (HERE / "golden.json").write_text(json.dumps(records, indent=1) + "\n")
    print(f"wrote {HERE / 'golden.mcap'} and golden.json ({len(records['messages'])} messages)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
