"""Names of a run log's attachments, in a module of their own so that readers import them cheaply.

``ssmr replay`` and ``--resume`` read these attachments without importing the writer side
(``ssmr_mj.log.run``, ``ssmr_mj.log.scenario``), which pulls in the plants and MuJoCo.
"""

SETTINGS_ATTACHMENT = "run.json"
"""The run's settings (robot, controller, lookahead...) as JSON (``ssmr_mj.log.run``)."""

SCENARIO_ATTACHMENT = "scenario.toml"
"""The resolved scenario as TOML (``ssmr_mj.log.scenario``): a run can be re-run from its log."""
