"""``MessageSink``: where a ``RunLogger`` hands each message besides its MCAP file.

A ``RunLogger`` writes every message to its file and then, unchanged, to each of its sinks:
the channels (topic and JSON Schema) as they are registered, the messages as the JSON bytes
the file holds, at the same simulation time. ``ssmr_mj.log.live.LiveServer`` is one (the
Foxglove WebSocket server of ``ssmr run --live``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol


class MessageSink(Protocol):
    """Receives a run log's channels and messages as the ``RunLogger`` writes them."""

    def add_channel(self, topic: str, schema: Mapping[str, Any]) -> None:
        """A channel was registered: ``schema`` is its JSON Schema (its ``title`` the name)."""

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        """A message was written on ``topic`` at simulation time ``t_ns``, ns (JSON bytes)."""
