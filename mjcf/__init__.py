"""Exported MJCF snapshots of the robot and scenes (built from ``ssmr_mj.robot.params``)."""
