"""Run logs.

``mcap`` is the MCAP layer (schemas, writer, reader, integrity, recovery); ``run`` writes a
run's topics, metadata and scene into one log; ``scenario`` attaches the scenario to the log so
that a run can be re-run from it.
"""
