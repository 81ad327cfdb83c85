"""What a run asks of a controller and how it is scored.

Here live the reference trajectories, the controller interface (``controller``), the per-step
record of a run (``record``: one ``RecordField`` per logged quantity) and the tracking metrics
computed from it (``metrics``).
"""
