"""The scenario library: TOML files read by ``ssmr run --scenario``."""
