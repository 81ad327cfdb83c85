"""Adapters that expose a plant and a task to other frameworks.

``dm_env`` wraps a plant and a trajectory as a ``dm_env.Environment``.
"""
