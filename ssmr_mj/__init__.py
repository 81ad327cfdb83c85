"""ssmr-mj: a MuJoCo testbed for skid-steer robots with timing-belt drives."""

__version__ = "0.1.0"
