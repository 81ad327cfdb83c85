"""Running one scenario.

Here live the controller registry (names to classes, entry points, ``module:Class`` imports),
the closed-loop runner that steps a plant and a controller and fills the record (``runner``),
and ``scenario_run``, which resolves a scenario, builds its plant and controller, runs and logs
it.
"""
